#include "reglab/nearest.hpp"
#include "reglab/threads.hpp"

#include <flann/flann.hpp>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <map>
#include <mutex>
#include <utility>

#include "reglab/cloud.hpp"

#ifdef _OPENMP
#include <omp.h>
#endif
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace reglab {

namespace radius_grid {

// Fixed-radius neighbours from a uniform grid (cells a hair wider than the
// radius, so every neighbour lies in one of the 27 cells around the query's).
// The result is FLANN's exactly: the same squared distance arithmetic as
// flann::L2_Simple (query minus point per axis, (dx^2 + dy^2) + dz^2), the same
// strict test against the squared radius, sorted by (squared distance, index).
// The k-d tree spends most of a radius query descending and backtracking; here
// a query reads 27 cells of points stored contiguously.
class RadiusGrid {
 public:
  static constexpr int kBits = 21;                       // per axis in a cell key
  static constexpr int64_t kSpan = int64_t{1} << kBits;  // cells per axis at most

  // False when the cells would not fit the key (a radius tiny against the extent).
  bool build(const std::vector<float>& xyz, float radius) {
    const size_t n = xyz.size() / 3;
    if (n == 0 || !(radius > 0)) return false;
    cell_ = static_cast<double>(radius) * 1.0001;  // a neighbour is at most one cell away whatever the rounding
    for (size_t a = 0; a < 3; ++a) {
      float lo = xyz[a], hi = lo;
      for (size_t i = 0; i < n; ++i) lo = std::min(lo, xyz[3 * i + a]), hi = std::max(hi, xyz[3 * i + a]);
      origin_[a] = lo;
      if (!((static_cast<double>(hi) - lo) / cell_ < static_cast<double>(kSpan / 2))) return false;
    }
    std::vector<std::pair<uint64_t, int>> order(n);
    for (size_t i = 0; i < n; ++i) order[i] = {key_of(&xyz[3 * i]), static_cast<int>(i)};
    sort_by_cell(order);
    for (auto& v : coord_) v.resize(n);
    index_.resize(n);
    cell_key_.clear();
    cell_begin_.clear();
    for (size_t j = 0; j < n; ++j) {
      const auto p = static_cast<size_t>(order[j].second);
      for (size_t a = 0; a < 3; ++a) coord_[a][j] = xyz[3 * p + a];
      index_[j] = order[j].second;
      if (j == 0 || order[j].first != order[j - 1].first) {
        cell_key_.push_back(order[j].first);
        cell_begin_.push_back(static_cast<int>(j));
      }
    }
    cell_begin_.push_back(static_cast<int>(n));
    return true;
  }

  // For every finite query with a neighbour, emit(i, neighbourhood): the points
  // within sqrt(r2) of query i (their indices through `original`), sorted by
  // (squared distance, index) (in scan order with `sorted` false). Queries are
  // grouped by cell and the groups taken in key order (z, then y, then x cell);
  // the three cells of a row along x are contiguous in the point arrays, so a
  // group reads nine runs of points, one per row (y + dy, z + dz). The first and
  // last cell of each row's run only move forward from one group to the next (the
  // keys they are looked for at increase with the group's), so they are found by
  // nine pairs of cursors walking the sorted cell keys, where a hash table's 27
  // random lookups per group missed the cache (a fifth of the batch's time).
  template <class Emit>
  void batch(const std::vector<Eigen::Vector3f>& queries, float r2, int threads, bool sorted,
             const std::vector<int>& original, Emit&& emit) const {
    std::vector<std::pair<uint64_t, int>> order;
    order.reserve(queries.size());
    for (size_t i = 0; i < queries.size(); ++i) {
      if (!queries[i].allFinite()) continue;  // FLANN's NaN distances pass no test
      int64_t c[3];
      bool inside = true;
      for (size_t a = 0; a < 3; ++a)
        c[a] = cell_of(queries[i][static_cast<long>(a)], a), inside &= c[a] >= 1 && c[a] < kSpan - 1;
      if (inside) order.emplace_back(pack(c[0], c[1], c[2]), static_cast<int>(i));  // else nothing is near
    }
    sort_by_cell(order);
    // the queries in group order, contiguous (read in the scan's inner loop)
    std::vector<float> qxyz(3 * order.size());
    for (size_t m = 0; m < order.size(); ++m)
      std::memcpy(&qxyz[3 * m], queries[static_cast<size_t>(order[m].second)].data(), 3 * sizeof(float));
    std::vector<size_t> groups;  // where each cell's queries start in `order`
    for (size_t i = 0; i < order.size(); ++i)
      if (i == 0 || order[i].first != order[i - 1].first) groups.push_back(i);
    groups.push_back(order.size());
    const long ngroups = static_cast<long>(groups.size()) - 1;
    constexpr long kChunk = 64;  // groups per task: the cursors start with a binary search per task
    const long nchunks = (ngroups + kChunk - 1) / kChunk;
    const uint64_t* ck = cell_key_.data();
    const size_t ncells = cell_key_.size();
    (void)threads;
#pragma omp parallel num_threads(threads)
    {
      std::vector<std::pair<int, int>> runs;
      std::vector<uint64_t> keys;
      std::vector<int32_t> split;  // rank_sort's scratch
      std::vector<int> index;
      std::vector<float> d2s;
      size_t lo[9], hi[9];  // per row: the first cell at or after x - 1, the first after x + 1
#pragma omp for schedule(dynamic, 1)
      for (long chunk = 0; chunk < nchunks; ++chunk) {
        const long g0 = chunk * kChunk, g1 = std::min(ngroups, g0 + kChunk);
        for (long g = g0; g < g1; ++g) {
          const uint64_t key = order[groups[static_cast<size_t>(g)]].first;
          const auto x = static_cast<int64_t>(key & (kSpan - 1)),
                     y = static_cast<int64_t>((key >> kBits) & (kSpan - 1)), z = static_cast<int64_t>(key >> (2 * kBits));
          runs.clear();
          int row = 0;
          for (int64_t dz = -1; dz <= 1; ++dz)
            for (int64_t dy = -1; dy <= 1; ++dy, ++row) {
              const uint64_t first = pack(x - 1, y + dy, z + dz), last = pack(x + 1, y + dy, z + dz);
              size_t& l = lo[row];
              size_t& h = hi[row];
              if (g == g0) {
                l = static_cast<size_t>(std::lower_bound(ck, ck + ncells, first) - ck);
                h = static_cast<size_t>(std::upper_bound(ck + l, ck + ncells, last) - ck);
              } else {
                while (l < ncells && ck[l] < first) ++l;
                if (h < l) h = l;
                while (h < ncells && ck[h] <= last) ++h;
              }
              if (h > l) runs.emplace_back(cell_begin_[l], cell_begin_[h]);
            }
          size_t candidates = 0;
          for (const auto& [b, e] : runs) candidates += static_cast<size_t>(e - b);
          const float *px = coord_[0].data(), *py = coord_[1].data(), *pz = coord_[2].data();
          keys.resize(candidates);
          for (size_t m = groups[static_cast<size_t>(g)]; m < groups[static_cast<size_t>(g) + 1]; ++m) {
            const float* q = &qxyz[3 * m];
            // every candidate written, the count advanced only for those within the
            // radius: no branch to mispredict on the test (a third of the candidates
            // pass), the same keys in the same order
            size_t n = 0;
            for (const auto& [b, e] : runs)
              for (int j = b; j < e; ++j) {
                const float ex = q[0] - px[j], ey = q[1] - py[j], ez = q[2] - pz[j];
                const float d2 = (ex * ex + ey * ey) + ez * ez;
                keys[n] = pair_key(d2, index_[static_cast<size_t>(j)]);
                n += d2 < r2;
              }
            if (n == 0) continue;
            index.resize(n);
            d2s.resize(n);
            if (sorted && n <= kRankSortMax) {
              rank_sort(keys.data(), n, split, original, index.data(), d2s.data());
            } else {
              if (sorted) std::sort(keys.begin(), keys.begin() + static_cast<std::ptrdiff_t>(n));
              for (size_t k = 0; k < n; ++k) {
                index[k] = original[static_cast<size_t>(index_of(keys[k]))];
                d2s[k] = distance_of(keys[k]);
              }
            }
            emit(static_cast<size_t>(order[m].second), Neighbourhood{index.data(), d2s.data(), n});
          }
        }
      }
    }
  }

  // (cell key, index) pairs in increasing order, as std::sort orders them, for
  // pairs whose indices increase (as they are made): a stable radix sort on the
  // key's three fields, x first, each less its smallest value, in digits of at
  // most 11 bits, as many as the field's range needs (one per field on a small
  // scene). A few passes over the pairs, where std::sort's comparisons were a
  // tenth of a small frame's normals (issue 20).
  static void sort_by_cell(std::vector<std::pair<uint64_t, int>>& order) {
    if (order.size() < 64) {
      std::sort(order.begin(), order.end());
      return;
    }
    constexpr int kDigit = 11;
    std::vector<std::pair<uint64_t, int>> scratch(order.size());
    std::vector<uint32_t> count(size_t{1} << kDigit);
    for (int field = 0; field < 3; ++field) {
      const auto value = [field](uint64_t key) { return (key >> (field * kBits)) & (kSpan - 1); };
      uint64_t lo = value(order.front().first), hi = lo;
      for (const auto& o : order) lo = std::min(lo, value(o.first)), hi = std::max(hi, value(o.first));
      for (int shift = 0; (hi - lo) >> shift != 0; shift += kDigit) {
        const size_t digits = size_t{1} << kDigit;
        const auto digit = [&](uint64_t key) { return static_cast<size_t>(((value(key) - lo) >> shift) & (digits - 1)); };
        std::fill(count.begin(), count.end(), 0u);
        for (const auto& o : order) ++count[digit(o.first)];
        uint32_t at = 0;
        for (size_t d = 0; d < digits; ++d) std::swap(at, count[d]), at += count[d];
        for (const auto& o : order) scratch[count[digit(o.first)]++] = o;
        order.swap(scratch);
      }
    }
  }

  // Up to this many neighbours are sorted by rank (n^2 comparisons in vector
  // lanes, no branch), more by std::sort, whose branches were 4 % of a room
  // pair's registration. Against std::sort for all, 1 thread, median of 9
  // alternating runs on a room pair: the default's preprocess (the normals'
  // lists) 0.215 -> 0.184 s; paper-best's preprocess 0.223 -> 0.187 s and its
  // SHOT describe 0.096 -> 0.070 s. 128 did better than 48 and 64.
  static constexpr size_t kRankSortMax = 128;

  // The n distinct keys in increasing order, written out as (original index,
  // squared distance): each key's place is the number of keys below it. The
  // keys are compared as their two halves, the distance's bits (a float >= 0,
  // so below 2^31) then the index (below 2^31), as 32-bit integers, so the
  // loop vectorizes at the baseline instruction set; that is the 64-bit order.
  static void rank_sort(const uint64_t* keys, size_t n, std::vector<int32_t>& split, const std::vector<int>& original,
                        int* index, float* d2) {
    split.resize(2 * n);
    int32_t* dist = split.data();
    int32_t* id = split.data() + n;
    for (size_t k = 0; k < n; ++k)
      dist[k] = static_cast<int32_t>(keys[k] >> 32), id[k] = index_of(keys[k]);
    for (size_t k = 0; k < n; ++k) {
      const int32_t dk = dist[k], ik = id[k];
      int32_t place = 0;
      for (size_t j = 0; j < n; ++j) place += (dist[j] < dk) | ((dist[j] == dk) & (id[j] < ik));
      index[place] = original[static_cast<size_t>(ik)];
      d2[place] = distance_of(keys[k]);
    }
  }

  // (squared distance, index) as one integer, the distance's bits above the
  // index's: for distances >= 0 (+0 included, -0 impossible: a sum of squares)
  // the integers sort as the pairs do, and faster
  static uint64_t pair_key(float d2, int index) {
    uint32_t bits;
    std::memcpy(&bits, &d2, sizeof bits);
    return uint64_t{bits} << 32 | static_cast<uint32_t>(index);
  }
  static int index_of(uint64_t key) { return static_cast<int>(key & 0xffffffffu); }
  static float distance_of(uint64_t key) {
    const auto bits = static_cast<uint32_t>(key >> 32);
    float d2;
    std::memcpy(&d2, &bits, sizeof d2);
    return d2;
  }

 private:
  // In double: the float difference to the origin could round a neighbour two cells
  // away on a wide scan. Far-off queries clamp to cells no point is in.
  int64_t cell_of(float v, size_t a) const {
    const double f = std::floor((static_cast<double>(v) - origin_[a]) / cell_) + static_cast<double>(kSpan / 4);
    return f < -1 ? -2 : f > static_cast<double>(kSpan + 1) ? kSpan + 2 : static_cast<int64_t>(f);
  }
  static uint64_t pack(int64_t x, int64_t y, int64_t z) {
    return static_cast<uint64_t>(x) | (static_cast<uint64_t>(y) << kBits) | (static_cast<uint64_t>(z) << (2 * kBits));
  }
  uint64_t key_of(const float* p) const { return pack(cell_of(p[0], 0), cell_of(p[1], 1), cell_of(p[2], 2)); }

  double cell_ = 0;
  std::array<double, 3> origin_{};
  std::array<std::vector<float>, 3> coord_;  // the points, cell by cell
  std::vector<int> index_;                   // their packed indices
  std::vector<uint64_t> cell_key_;           // the occupied cells' keys, ascending
  std::vector<int> cell_begin_;              // where each cell's points start (and the end)
};

}  // namespace radius_grid

using radius_grid::RadiusGrid;

namespace nearest_tree {

// The exact nearest neighbour for many queries: a k-d tree over the points
// (sliding-midpoint splits of the widest axis, leaves of at most kLeaf points stored
// contiguously per axis), searched nearer side first with the squared distance
// to the far cell as the bound (nanoflann's incremental cell distance). The
// result is the lexicographic least (squared distance, index) among the points
// strictly within the bound, so it does not depend on the tree nor on a hint:
// a hint (an earlier answer, ICP's last iteration's pair) only starts the search
// with a small bound, and prunes most of the tree at once. The squared distance
// is flann::L2_Simple's arithmetic ((dx^2 + dy^2) + dz^2 in float) and the cell
// distance is summed in the same order from per-axis terms no larger than a
// point's, so a cell is never pruned that holds a point as near as the best.
class KdTree {
 public:
  static constexpr int kLeaf = 32;

  void build(const std::vector<float>& xyz) {
    const auto n = static_cast<int>(xyz.size() / 3);
    // the points and their indices side by side, partitioned in place: each
    // split reads and moves contiguous entries (issue 20: a median selection of
    // indices into xyz was 70 % of a build). The answers do not depend on the
    // tree (see above), so they are those of the median-split tree before.
    std::vector<Entry> entries(static_cast<size_t>(n));
    for (size_t i = 0; i < entries.size(); ++i)
      entries[i] = {{xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]}, static_cast<int>(i)};
    nodes_.clear();
    nodes_.reserve(static_cast<size_t>(2 * n / kLeaf + 2));
    boxes_.clear();
    boxes_.reserve(nodes_.capacity());
    if (n > 0) build_node(entries, 0, n);
    for (auto& v : coord_) v.resize(static_cast<size_t>(n));
    index_.resize(static_cast<size_t>(n));
    for (size_t j = 0; j < entries.size(); ++j) {
      for (size_t a = 0; a < 3; ++a) coord_[a][j] = entries[j].v[a];
      index_[j] = entries[j].index;
    }
  }

  // The best (squared distance, packed index) for q: index -1 and `bound2` when
  // no point is strictly within sqrt(bound2); `hint` >= 0 a packed index to start from.
  std::pair<float, int> nearest(const float* q, float bound2, int hint, const std::vector<float>& xyz) const {
    Best best{bound2, -1};
    if (hint >= 0) {
      const float* p = &xyz[3 * static_cast<size_t>(hint)];
      best.offer(distance2(q, p[0], p[1], p[2]), hint);
    }
    if (!nodes_.empty()) {
      float axis[3] = {0, 0, 0};
      search(0, q, axis, best);
    }
    return {best.d2, best.index};
  }

  // The kTrack least (squared distance, packed index) for q strictly within
  // sqrt(bound2), in that order (fewer when fewer are); `start`: packed indices
  // offered first (an earlier answer), which bound the search closely.
  static constexpr int kTrack = 4;
  struct Least {
    std::array<float, kTrack> d2;
    std::array<int, kTrack> index;
    int size = 0;
  };
  Least nearest_k(const float* q, float bound2, const int* start, int starts, const std::vector<float>& xyz) const {
    BestK best(bound2);
    for (int s = 0; s < starts; ++s)
      if (start[s] >= 0) best.offer(distance2_to(q, start[s], xyz), start[s]);
    if (!nodes_.empty()) {
      float axis[3] = {0, 0, 0};
      search(0, q, axis, best);
    }
    return best.least;
  }

  // Whether a point lies strictly within sqrt(bound2) of q: the search stops
  // at the first (what nearest() finding one says, without finding the nearest).
  bool any_within(const float* q, float bound2) const {
    Any any{bound2};
    if (!nodes_.empty()) {
      float axis[3] = {0, 0, 0};
      search(0, q, axis, any);
    }
    return any.found;
  }

  // q's squared distance to packed point p, as the search computes it
  static float distance2_to(const float* q, int p, const std::vector<float>& xyz) {
    const float* x = &xyz[3 * static_cast<size_t>(p)];
    return distance2(q, x[0], x[1], x[2]);
  }

 private:
  struct Node {
    int dim;  // -1: a leaf of points [a, b); else children a (<= split) and b (>= split)
    float split;
    int a, b;
  };
  struct Best {
    float d2;
    int index;
    void offer(float e, int i) {
      if (e < d2 || (e == d2 && index >= 0 && i < index)) d2 = e, index = i;
    }
    // whether a cell at squared distance e may hold a point offer() would take
    bool reaches(float e) const { return e < d2 || (e == d2 && index >= 0); }
    bool beats(float e, int i) const { return e < d2 || (e == d2 && index >= 0 && i < index); }
    // what a squared distance must be at most for offer() to take it
    float bound() const { return d2; }
  };
  // One point strictly within the bound, any: once found, no cell is entered
  // and no point offered (the bound falls to minus infinity).
  struct Any {
    float d2;
    bool found = false;
    void offer(float e, int) { found |= e < d2; }
    bool reaches(float e) const { return !found && e < d2; }
    float bound() const { return found ? -std::numeric_limits<float>::infinity() : d2; }
  };
  // The kTrack least, in (squared distance, index) order: an insertion into a
  // short sorted list; a point already in it is not taken twice.
  struct BestK {
    Least least;
    Best last;  // the kTrack-th, or the bound while fewer are held
    explicit BestK(float bound2) : last{bound2, -1} {}
    void offer(float e, int i) {
      if (!last.beats(e, i)) return;
      int m = least.size;
      for (int j = 0; j < least.size; ++j)
        if (least.index[static_cast<size_t>(j)] == i) return;
      if (m == kTrack) --m;  // the last one leaves
      while (m > 0 && Best{least.d2[static_cast<size_t>(m - 1)], least.index[static_cast<size_t>(m - 1)]}.beats(e, i)) {
        least.d2[static_cast<size_t>(m)] = least.d2[static_cast<size_t>(m - 1)];
        least.index[static_cast<size_t>(m)] = least.index[static_cast<size_t>(m - 1)];
        --m;
      }
      least.d2[static_cast<size_t>(m)] = e, least.index[static_cast<size_t>(m)] = i;
      least.size = std::min(least.size + 1, kTrack);
      if (least.size == kTrack) last = {least.d2[kTrack - 1], least.index[kTrack - 1]};
    }
    bool reaches(float e) const { return last.reaches(e); }
    float bound() const { return last.d2; }
  };

#if defined(__SSE2__)
  // distance2 of q (qx, qy, qz: each coordinate in four lanes) to four
  // consecutive points, lane by lane: the same arithmetic (no fused
  // multiply-add at the baseline), so the same bits
  static __m128 distance2_4(__m128 qx, __m128 qy, __m128 qz, const float* x, const float* y, const float* z) {
    const __m128 ex = _mm_sub_ps(qx, _mm_loadu_ps(x));
    const __m128 ey = _mm_sub_ps(qy, _mm_loadu_ps(y));
    const __m128 ez = _mm_sub_ps(qz, _mm_loadu_ps(z));
    return _mm_add_ps(_mm_add_ps(_mm_mul_ps(ex, ex), _mm_mul_ps(ey, ey)), _mm_mul_ps(ez, ez));
  }
#endif
  static float distance2(const float* q, float x, float y, float z) {
    const float ex = q[0] - x, ey = q[1] - y, ez = q[2] - z;
    return (ex * ex + ey * ey) + ez * ez;
  }

  struct Entry {
    float v[3];
    int index;
  };

  int build_node(std::vector<Entry>& e, int begin, int end) {
    const int id = static_cast<int>(nodes_.size());
    nodes_.push_back({-1, 0.0f, begin, end});
    float lo[3], hi[3];
    for (size_t a = 0; a < 3; ++a) lo[a] = hi[a] = e[static_cast<size_t>(begin)].v[a];
    for (int j = begin; j < end; ++j)
      for (size_t a = 0; a < 3; ++a) {
        const float v = e[static_cast<size_t>(j)].v[a];
        lo[a] = std::min(lo[a], v), hi[a] = std::max(hi[a], v);
      }
    boxes_.push_back({{lo[0], lo[1], lo[2]}, {hi[0], hi[1], hi[2]}});
    if (end - begin <= kLeaf) return id;
    int dim = 0;
    for (int a = 1; a < 3; ++a)
      if (hi[a] - lo[a] > hi[dim] - lo[dim]) dim = a;
    if (!(hi[dim] > lo[dim])) return id;  // every point at one position: one leaf
    // the sliding midpoint: the middle of the cell's widest extent, moved to the
    // nearest point when every point lies on one side of it. One partition per
    // level (a median selection was 2-3 passes with as many mispredicted
    // branches: 70 % of a build); nanoflann's and CGAL's default rule.
    const auto d = static_cast<size_t>(dim);
    const auto first = e.begin() + begin, last = e.begin() + end;
    float split = 0.5f * (lo[d] + hi[d]);
    if (!(split > lo[d] && split < hi[d])) split = lo[d];  // adjacent floats
    auto cut = std::partition(first, last, [d, split](const Entry& x) { return x.v[d] < split; });
    if (cut == first) {  // none below: the lowest value alone leaves (hi > lo keeps the rest)
      split = lo[d];
      cut = std::partition(first, last, [d, split](const Entry& x) { return x.v[d] <= split; });
    }
    const int mid = static_cast<int>(cut - e.begin());
    const int left = build_node(e, begin, mid);
    const int right = build_node(e, mid, end);
    nodes_[static_cast<size_t>(id)] = {dim, split, left, right};
    return id;
  }

  // axis[a]: the squared distance from q to the cell along axis a (0 inside it)
  template <class B>
  void search(int id, const float* q, float* axis, B& best) const {
    const Node& node = nodes_[static_cast<size_t>(id)];
    if (node.dim < 0) {
      const float *px = coord_[0].data(), *py = coord_[1].data(), *pz = coord_[2].data();
      int j = node.a;
#if defined(__SSE2__)
      // four points at a time: distance2's arithmetic lane by lane (no fused
      // multiply-add in the baseline), so the same bits; only the lanes at most
      // the current bound are offered, in order, so the same answer as offering
      // all (offer() takes nothing above the bound). Once the search has a close
      // bound, most points of a leaf are farther (the resolution measure's
      // searches on mOSD learn17 at 2 cm: 0.59 -> 0.50 ms).
      const __m128 qx = _mm_set1_ps(q[0]), qy = _mm_set1_ps(q[1]), qz = _mm_set1_ps(q[2]);
      for (; j + 4 <= node.b; j += 4) {
        const __m128 d = distance2_4(qx, qy, qz, px + j, py + j, pz + j);
        int m = _mm_movemask_ps(_mm_cmple_ps(d, _mm_set1_ps(best.bound())));
        if (m == 0) continue;
        alignas(16) float e[4];
        _mm_store_ps(e, d);
        for (; m != 0; m &= m - 1) {
          const int l = __builtin_ctz(static_cast<unsigned>(m));
          best.offer(e[l], index_[static_cast<size_t>(j + l)]);
        }
      }
#endif
      for (; j < node.b; ++j) best.offer(distance2(q, px[j], py[j], pz[j]), index_[static_cast<size_t>(j)]);
      return;
    }
    const auto d = static_cast<size_t>(node.dim);
    const float diff = q[d] - node.split;
    search(diff < 0 ? node.a : node.b, q, axis, best);
    const float saved = axis[d];
    axis[d] = diff * diff;
    if (best.reaches((axis[0] + axis[1]) + axis[2])) search(diff < 0 ? node.b : node.a, q, axis, best);
    axis[d] = saved;
  }

  std::vector<Node> nodes_;
  std::array<std::vector<float>, 3> coord_;  // the points, leaf by leaf
  std::vector<int> index_;                   // their packed indices

  // The bounding box of each node's points (in node order).
  struct Box {
    float lo[3], hi[3];
  };
  std::vector<Box> boxes_;

  // The squared gap between two boxes, (gx^2 + gy^2) + gz^2 in float: at most
  // distance2 of any point of one and any point of the other (each axis' gap is
  // at most the difference of their coordinates, and float rounding is monotonic).
  static float gap2(const Box& a, const Box& b) {
    float g[3];
    for (size_t k = 0; k < 3; ++k) g[k] = std::max({0.0f, a.lo[k] - b.hi[k], b.lo[k] - a.hi[k]});
    return (g[0] * g[0] + g[1] * g[1]) + g[2] * g[2];
  }

 public:
  // For every point of leaf `leaf` marked in `wanted` (by packed index), the
  // least distance2 to another point, written to out[packed index]. The leaf's
  // marked points are the queries of one walk of the tree: a node is entered
  // only while its box lies nearer the queries' box than the largest of their
  // bounds so far, and its points are met only by the queries whose own bound
  // its box is nearer than. What each query's own search for its second nearest
  // point finds, for a walk per leaf instead of one per point.
  void nearest_other_in_leaf(int leaf, const std::vector<char>& wanted, std::vector<float>& out) const {
    const Node& home = nodes_[static_cast<size_t>(leaf)];
    int at[kLeaf];       // the queries' positions
    float bound[kLeaf];  // their least distance2 to another point so far
    // (kLeaf queries per walk: a leaf of points at one position may hold more)
    for (int j = home.a; j < home.b;) {
      int m = 0;
      for (; j < home.b && m < kLeaf; ++j)
        if (wanted[static_cast<size_t>(index_[static_cast<size_t>(j)])]) at[m] = j, bound[m] = kInf, ++m;
      if (m == 0) continue;
      Box qbox{{kInf, kInf, kInf}, {-kInf, -kInf, -kInf}};
      for (int i = 0; i < m; ++i)
        for (size_t k = 0; k < 3; ++k)
          qbox.lo[k] = std::min(qbox.lo[k], coord_[k][static_cast<size_t>(at[i])]),
          qbox.hi[k] = std::max(qbox.hi[k], coord_[k][static_cast<size_t>(at[i])]);
      float largest = kInf;
      visit_others(0, qbox, at, bound, m, largest);
      for (int i = 0; i < m; ++i) out[static_cast<size_t>(index_[static_cast<size_t>(at[i])])] = bound[i];
    }
  }
  // the leaves, for a caller that walks them
  template <class F>
  void for_each_leaf(F&& f) const {
    for (size_t id = 0; id < nodes_.size(); ++id)
      if (nodes_[id].dim < 0) f(static_cast<int>(id));
  }

 private:
  static constexpr float kInf = std::numeric_limits<float>::infinity();

  void visit_others(int id, const Box& qbox, const int* at, float* bound, int m, float& largest) const {
    if (!(gap2(boxes_[static_cast<size_t>(id)], qbox) < largest)) return;  // nothing nearer than every bound
    const Node& node = nodes_[static_cast<size_t>(id)];
    if (node.dim >= 0) {
      // the nearer child first: its points bring the bounds down before the other is tested
      const bool a_first = gap2(boxes_[static_cast<size_t>(node.a)], qbox) <= gap2(boxes_[static_cast<size_t>(node.b)], qbox);
      visit_others(a_first ? node.a : node.b, qbox, at, bound, m, largest);
      visit_others(a_first ? node.b : node.a, qbox, at, bound, m, largest);
      return;
    }
    const Box& box = boxes_[static_cast<size_t>(id)];
    const float *px = coord_[0].data(), *py = coord_[1].data(), *pz = coord_[2].data();
    for (int i = 0; i < m; ++i) {
      const int self = at[i];
      const float q[3] = {px[self], py[self], pz[self]};
      const Box point{{q[0], q[1], q[2]}, {q[0], q[1], q[2]}};
      if (!(gap2(box, point) < bound[i])) continue;
      float b = bound[i];
      int j = node.a;
#if defined(__SSE2__)
      // four points at a time, distance2's arithmetic lane by lane (the same
      // bits), the query's own lane set to infinity; a minimum has no rounding
      const __m128 qx = _mm_set1_ps(q[0]), qy = _mm_set1_ps(q[1]), qz = _mm_set1_ps(q[2]);
      const __m128i me = _mm_set1_epi32(self), step = _mm_set1_epi32(4);
      const __m128 inf = _mm_set1_ps(kInf);
      __m128i lane = _mm_add_epi32(_mm_set1_epi32(j), _mm_set_epi32(3, 2, 1, 0));
      __m128 least = _mm_set1_ps(b);
      for (; j + 4 <= node.b; j += 4, lane = _mm_add_epi32(lane, step)) {
        const __m128 d = distance2_4(qx, qy, qz, px + j, py + j, pz + j);
        const __m128 own = _mm_castsi128_ps(_mm_cmpeq_epi32(lane, me));
        least = _mm_min_ps(least, _mm_or_ps(_mm_andnot_ps(own, d), _mm_and_ps(own, inf)));
      }
      alignas(16) float l4[4];
      _mm_store_ps(l4, least);
      b = std::min({l4[0], l4[1], l4[2], l4[3]});
#endif
      for (; j < node.b; ++j) {
        const float d = distance2(q, px[j], py[j], pz[j]);
        if (j != self) b = std::min(b, d);
      }
      bound[i] = b;
    }
    largest = *std::max_element(bound, bound + m);
  }
};

}  // namespace nearest_tree

using nearest_tree::KdTree;

// A search's squared bound from its max_distance: infinite unless finite and >= 0.
static float squared_bound(float max_distance) {
  return std::isfinite(max_distance) && max_distance >= 0 ? max_distance * max_distance
                                                         : std::numeric_limits<float>::infinity();
}

struct NearestNeighbours::Impl {
  std::vector<float> xyz;       // packed finite points
  std::vector<int> original;    // packed index -> cloud index
  // the k-d tree, built on first use (a radius search alone never needs it)
  mutable std::once_flag index_built;
  mutable std::unique_ptr<flann::Index<flann::L2_Simple<float>>> index;
  // the nearest-neighbour tree, built on first use
  mutable std::once_flag nearest_built;
  mutable KdTree nearest_tree;
  // radius grids, one per squared radius asked for (nullptr: the grid does not fit)
  mutable std::mutex grids_mutex;
  mutable std::map<float, std::shared_ptr<const RadiusGrid>> grids;

  const KdTree& nearest_index() const {
    std::call_once(nearest_built, [this] { nearest_tree.build(xyz); });
    return nearest_tree;
  }
  // the packed index of the point behind an index into the cloud (-1: not indexed)
  int packed(int i) const {
    if (static_cast<size_t>(i) < original.size() && original[static_cast<size_t>(i)] == i) return i;  // all finite
    const auto it = std::lower_bound(original.begin(), original.end(), i);
    return it != original.end() && *it == i ? static_cast<int>(it - original.begin()) : -1;
  }
  flann::Index<flann::L2_Simple<float>>* tree() const {
    std::call_once(index_built, [this] {
      if (original.empty()) return;
      flann::Matrix<float> data(const_cast<float*>(xyz.data()), original.size(), 3);
      index = std::make_unique<flann::Index<flann::L2_Simple<float>>>(data, flann::KDTreeSingleIndexParams(15));
      index->buildIndex();
    });
    return index.get();
  }
  std::shared_ptr<const RadiusGrid> grid(float radius) const {
    const std::lock_guard<std::mutex> lock(grids_mutex);
    auto& slot = grids[radius];
    if (!slot && grids.size() <= 8) {
      auto g = std::make_shared<RadiusGrid>();
      if (g->build(xyz, radius)) slot = std::move(g);
    }
    return slot;
  }
};

NearestNeighbours::NearestNeighbours(const Cloud& cloud) : impl_(std::make_unique<Impl>()) {
  impl_->xyz.reserve(cloud.size() * 3);
  for (size_t i = 0; i < cloud.size(); ++i)
    if (is_finite(cloud[i])) {
      impl_->xyz.insert(impl_->xyz.end(), {cloud[i].x, cloud[i].y, cloud[i].z});
      impl_->original.push_back(static_cast<int>(i));
    }
}

NearestNeighbours::NearestNeighbours(const std::vector<Eigen::Vector3f>& points) : impl_(std::make_unique<Impl>()) {
  impl_->xyz.reserve(points.size() * 3);
  for (size_t i = 0; i < points.size(); ++i)
    if (points[i].allFinite()) {
      impl_->xyz.insert(impl_->xyz.end(), {points[i].x(), points[i].y(), points[i].z()});
      impl_->original.push_back(static_cast<int>(i));
    }
}

NearestNeighbours::~NearestNeighbours() = default;

size_t NearestNeighbours::size() const { return impl_->original.size(); }

namespace {
flann::SearchParams exact_params(int threads) {
  flann::SearchParams params(-1, 0.0f, true);  // exact, sorted nearest first
#ifdef _OPENMP
  params.cores = threads > 0 ? threads : thread_budget();
#else
  (void)threads;
#endif
  return params;
}
}  // namespace

std::vector<std::vector<int>> NearestNeighbours::neighbours(const std::vector<Eigen::Vector3f>& queries, double radius,
                                                           int k, int threads,
                                                           std::vector<std::vector<float>>* sq_distances,
                                                           bool sorted) const {
  std::vector<std::vector<int>> out(queries.size());
  if (sq_distances) sq_distances->assign(queries.size(), {});
  if (impl_->original.empty() || queries.empty() || (k <= 0 && !(radius > 0))) return out;
  if (k > 0) return flann_neighbours(queries, radius, k, threads, sq_distances);
  visit_neighbours(queries, radius, threads, sorted, [&](size_t i, const Neighbourhood& n) {
    out[i].assign(n.begin(), n.end());
    if (sq_distances) (*sq_distances)[i].assign(n.sq_distance, n.sq_distance + n.n);
  });
  return out;
}

std::vector<std::vector<int>> NearestNeighbours::flann_neighbours(const std::vector<Eigen::Vector3f>& queries,
                                                                 double radius, int k, int threads,
                                                                 std::vector<std::vector<float>>* sq_distances) const {
  std::vector<std::vector<int>> out(queries.size());
  const auto r2 = static_cast<float>(radius * radius);  // as PCL rounds it
  std::vector<float> q(queries.size() * 3);
  for (size_t i = 0; i < queries.size(); ++i) {
    q[3 * i] = queries[i].x();
    q[3 * i + 1] = queries[i].y();
    q[3 * i + 2] = queries[i].z();
  }
  const flann::Matrix<float> qm(q.data(), queries.size(), 3);
  std::vector<std::vector<float>> d2;
  const flann::SearchParams params = exact_params(threads);
  if (k > 0)
    impl_->tree()->knnSearch(qm, out, d2, static_cast<size_t>(std::min<size_t>(static_cast<size_t>(k), size())), params);
  else
    impl_->tree()->radiusSearch(qm, out, d2, r2, params);
  for (auto& list : out)
    for (auto& i : list) i = impl_->original[static_cast<size_t>(i)];
  if (sq_distances) *sq_distances = std::move(d2);
  return out;
}

void NearestNeighbours::visit_neighbours_impl(const std::vector<Eigen::Vector3f>& queries, double radius, int threads,
                                              bool sorted, void* visitor, VisitFn fn) const {
  if (impl_->original.empty() || queries.empty() || !(radius > 0)) return;
  const int nthreads = threads > 0 ? threads : thread_budget();
  if (const auto grid = impl_->grid(static_cast<float>(radius))) {
    grid->batch(queries, static_cast<float>(radius * radius) /* as PCL rounds it */, nthreads, sorted, impl_->original,
                [&](size_t i, const Neighbourhood& n) { fn(visitor, i, n); });
    return;
  }
  // a radius too small for the grid's keys against the extent: FLANN's tree, in
  // blocks that bound the lists' memory
  constexpr size_t kBlock = 16384;
  std::vector<std::vector<float>> d2;
  std::vector<Eigen::Vector3f> block;
  for (size_t start = 0; start < queries.size(); start += kBlock) {
    const size_t len = std::min(kBlock, queries.size() - start);
    block.assign(queries.begin() + static_cast<std::ptrdiff_t>(start),
                 queries.begin() + static_cast<std::ptrdiff_t>(start + len));
    const auto lists = flann_neighbours(block, radius, 0, nthreads, &d2);
#pragma omp parallel for num_threads(nthreads) schedule(dynamic, 256)
    for (long j = 0; j < static_cast<long>(len); ++j) {
      const auto b = static_cast<size_t>(j);
      if (!lists[b].empty()) fn(visitor, start + b, Neighbourhood{lists[b].data(), d2[b].data(), lists[b].size()});
    }
  }
}

void NearestNeighbours::nearest(const std::vector<Eigen::Vector3f>& queries, std::vector<int>& index,
                                std::vector<float>& sq_distance, int threads, float max_distance) const {
  // The k-d tree, not the radius grid: once the tree holds a near point it prunes
  // the rest, where a grid query scans its 27 cells whole (tried when ICP's pairs
  // came from here: its refine stage took 1.2-1.45x as long).
  index.assign(queries.size(), -1);
  sq_distance.assign(queries.size(), std::numeric_limits<float>::infinity());
  if (impl_->original.empty() || queries.empty()) return;
  std::vector<float> q(queries.size() * 3);
  for (size_t i = 0; i < queries.size(); ++i) {
    q[3 * i] = queries[i].x();
    q[3 * i + 1] = queries[i].y();
    q[3 * i + 2] = queries[i].z();
  }
  flann::Matrix<float> qm(q.data(), queries.size(), 3);
  flann::Matrix<int> im(index.data(), queries.size(), 1);
  flann::Matrix<float> dm(sq_distance.data(), queries.size(), 1);
  flann::SearchParams params = exact_params(threads);
  if (std::isfinite(max_distance) && max_distance >= 0) {
    // Bounded: an exact k-d tree search for a query far from every point visits much
    // of the tree before it can prove the nearest; a radius bound prunes that
    // (ICP's far-off points on partial overlap were 10x slower than the rest).
    params.max_neighbors = 1;
    impl_->tree()->radiusSearch(qm, im, dm, max_distance * max_distance, params);
    for (size_t i = 0; i < index.size(); ++i)
      if (index[i] < 0 || static_cast<size_t>(index[i]) >= impl_->original.size()) {
        index[i] = -1;
        sq_distance[i] = std::numeric_limits<float>::infinity();
      }
  } else {
    impl_->tree()->knnSearch(qm, im, dm, 1, params);
  }
  for (auto& i : index)
    if (i >= 0) i = impl_->original[static_cast<size_t>(i)];
}

void NearestNeighbours::nearest_from(const std::vector<int>& hint, const std::vector<Eigen::Vector3f>& queries,
                                     std::vector<int>& index, std::vector<float>& sq_distance, int threads,
                                     float max_distance) const {
  index.assign(queries.size(), -1);
  sq_distance.assign(queries.size(), std::numeric_limits<float>::infinity());
  if (impl_->original.empty() || queries.empty()) return;
  const KdTree& tree = impl_->nearest_index();
  const float bound2 = squared_bound(max_distance);
  const bool hinted = hint.size() == queries.size();
  const long n = static_cast<long>(queries.size());
  const int nthreads = threads > 0 ? threads : thread_budget();
  (void)nthreads;
#pragma omp parallel for num_threads(nthreads) schedule(dynamic, 1024)
  for (long i = 0; i < n; ++i) {
    const auto k = static_cast<size_t>(i);
    if (!queries[k].allFinite()) continue;
    const int h = hinted && hint[k] >= 0 ? impl_->packed(hint[k]) : -1;
    const auto [d2, found] = tree.nearest(queries[k].data(), bound2, h, impl_->xyz);
    if (found < 0) continue;
    index[k] = impl_->original[static_cast<size_t>(found)];
    sq_distance[k] = d2;
  }
}

size_t NearestNeighbours::count_within(const std::vector<Eigen::Vector3f>& queries, float max_distance,
                                       int threads) const {
  if (impl_->original.empty() || queries.empty()) return 0;
  const KdTree& tree = impl_->nearest_index();
  const float bound2 = squared_bound(max_distance);
  const long n = static_cast<long>(queries.size());
  const int nthreads = threads > 0 ? threads : thread_budget();
  (void)nthreads;
  long count = 0;
#pragma omp parallel for num_threads(nthreads) schedule(dynamic, 1024) reduction(+ : count)
  for (long i = 0; i < n; ++i) {
    const auto k = static_cast<size_t>(i);
    count += queries[k].allFinite() && tree.any_within(queries[k].data(), bound2);
  }
  return static_cast<size_t>(count);
}

std::vector<float> NearestNeighbours::nearest_other_sq_distance(const std::vector<int>& points, int threads) const {
  std::vector<float> out(points.size(), std::numeric_limits<float>::infinity());
  const size_t n = impl_->original.size();
  if (n < 2 || points.empty()) return out;
  const KdTree& tree = impl_->nearest_index();
  std::vector<char> wanted(n, 0);
  std::vector<int> packed(points.size());
  for (size_t i = 0; i < points.size(); ++i) {
    packed[i] = impl_->packed(points[i]);
    if (packed[i] >= 0) wanted[static_cast<size_t>(packed[i])] = 1;
  }
  std::vector<int> leaves;
  tree.for_each_leaf([&](int leaf) { leaves.push_back(leaf); });
  std::vector<float> by_packed(n, std::numeric_limits<float>::infinity());
  const int nthreads = threads > 0 ? threads : thread_budget();
  (void)nthreads;
  // each leaf writes its own points' entries
#pragma omp parallel for num_threads(nthreads) schedule(dynamic, 16)
  for (long l = 0; l < static_cast<long>(leaves.size()); ++l)
    tree.nearest_other_in_leaf(leaves[static_cast<size_t>(l)], wanted, by_packed);
  for (size_t i = 0; i < points.size(); ++i)
    if (packed[i] >= 0) out[i] = by_packed[static_cast<size_t>(packed[i])];
  return out;
}

void NearestNeighbours::nearest_tracked(const std::vector<Eigen::Vector3f>& queries, NearestTrack& t,
                                        std::vector<int>& index, std::vector<float>& sq_distance, int threads,
                                        float max_distance) const {
  constexpr int K = KdTree::kTrack;
  const size_t n = queries.size();
  const float bound2 = squared_bound(max_distance);
  const float reach2 = 4 * bound2;
  if (t.at.size() != n || t.per_query != K || !(t.max_distance == max_distance) || t.owner != impl_.get()) {
    t.at.assign(n, Eigen::Vector3f::Zero());
    t.near.assign(n * K, -1);
    t.reach.assign(n, 0.0f);  // 0: not searched yet
    t.per_query = K;
    t.max_distance = max_distance;
    t.owner = impl_.get();
  }
  index.assign(n, -1);
  sq_distance.assign(n, std::numeric_limits<float>::infinity());
  if (impl_->original.empty() || n == 0) return;
  const KdTree& tree = impl_->nearest_index();
  const std::vector<float>& xyz = impl_->xyz;
  const int nthreads = threads > 0 ? threads : thread_budget();
  (void)nthreads;
  // e bounds the relative float rounding of a squared distance (about 6e-7)
  constexpr double e = 1e-5;
  constexpr long kChunk = 1024;  // queries per task, taken in order by one thread
#pragma omp parallel for num_threads(nthreads) schedule(dynamic, kChunk)
  for (long i = 0; i < static_cast<long>(n); ++i) {
    const auto k = static_cast<size_t>(i);
    const Eigen::Vector3f& q = queries[k];
    int* near = &t.near[k * K];
    if (!q.allFinite()) {
      std::fill(near, near + K, -1);
      t.reach[k] = 0;
      continue;
    }
    // The points found near the last search's place `at`: the least of their
    // squared distances at q, (d, j). Every other point was at least sqrt(reach)
    // from `at` there (float; so truly at least sqrt(reach (1 - e))), so at least
    // far = sqrt(reach (1 - e)) - |q - at| from q, and its float squared distance
    // at least far^2 (1 - e): when d is below that, (d, j) is the least of all
    // the points, no search needed.
    float d = std::numeric_limits<float>::infinity();
    int j = -1;
    for (int c = 0; c < K && near[c] >= 0; ++c) {
      const float dc = KdTree::distance2_to(q.data(), near[c], xyz);
      if (j < 0 || dc < d || (dc == d && near[c] < j)) d = dc, j = near[c];
    }
    if (t.reach[k] > 0) {
      const double far = std::sqrt(static_cast<double>(t.reach[k]) * (1 - e)) -
                         (q.cast<double>() - t.at[k].cast<double>()).norm();
      const double others = far > 0 ? far * far * (1 - e) : 0;  // no other point's float squared distance is below
      if (j >= 0 && d < bound2 && static_cast<double>(d) < others) {
        index[k] = impl_->original[static_cast<size_t>(j)], sq_distance[k] = d;
        continue;
      }
      if (!(d < bound2) && others >= static_cast<double>(bound2)) continue;  // nothing within the bound
    }
    // The search reaches twice as far as the bound, so a point with no partner
    // (partial overlap) keeps knowing it has none while it moves less than the
    // bound. A query never searched starts from the points its predecessor found
    // (its task's, already searched: consecutive points of a cloud are mostly
    // neighbours, so these bound the search closely); the answer is the same from
    // any start.
    const int* start = near[0] < 0 && i % kChunk != 0 ? near - K : near;
    const KdTree::Least least = tree.nearest_k(q.data(), reach2, start, K, xyz);
    t.at[k] = q;
    for (int c = 0; c < K; ++c) near[c] = c < least.size ? least.index[static_cast<size_t>(c)] : -1;
    t.reach[k] = least.size == K ? least.d2[K - 1] : reach2;
    if (least.size > 0 && least.d2[0] < bound2)
      index[k] = impl_->original[static_cast<size_t>(least.index[0])], sq_distance[k] = least.d2[0];
  }
}

}  // namespace reglab
