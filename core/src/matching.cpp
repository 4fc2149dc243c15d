#include "reglab/matching.hpp"
#include "reglab/cpu.hpp"
#include "reglab/threads.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <utility>
#include <vector>

#ifdef _OPENMP
#include <omp.h>
#endif

namespace reglab {

namespace {

// Valid columns of a descriptor matrix, packed.
struct Packed {
  Eigen::MatrixXf data;       // dim x m
  std::vector<int> original;  // packed column -> original index
  Eigen::VectorXf sq_norm;
};

Packed pack(const Descriptors& d) {
  Packed p;
  p.original.reserve(static_cast<size_t>(d.size()));
  for (long i = 0; i < d.size(); ++i) {
    const bool valid = (i < static_cast<long>(d.valid.size()) ? d.valid[i] : true) && d.data.col(i).allFinite();
    if (valid) p.original.push_back(static_cast<int>(i));
  }
  p.data.resize(d.dim(), static_cast<long>(p.original.size()));
  for (size_t j = 0; j < p.original.size(); ++j) p.data.col(static_cast<long>(j)) = d.data.col(p.original[j]);
  p.sq_norm = p.data.colwise().squaredNorm().transpose();
  return p;
}

int thread_count(int threads) {
#ifdef _OPENMP
  return threads > 0 ? threads : thread_budget();
#else
  (void)threads;
  return 1;
#endif
}

// The k smallest (distance, index) pairs of one query, in lexicographic order
// whatever the order of the offers: an insertion into a short sorted list (k is
// small: 1-10), with the k-th pair kept apart for the quick rejection of most
// offers. Ties go to the lower index, as std::partial_sort over (distance,
// index) pairs orders them.
class KBest {
 public:
  explicit KBest(int k) : k_(k) { best_.reserve(static_cast<size_t>(k) + 1); }
  int k() const { return k_; }
  void clear() { best_.clear(), worst_ = {std::numeric_limits<float>::infinity(), -1}; }
  bool wants(float d, int j) const {
    return static_cast<int>(best_.size()) < k_ || d < worst_.first || (d == worst_.first && j < worst_.second);
  }
  // what an offer's distance must be at most to enter the list (infinite until
  // it holds k)
  float worst() const { return worst_.first; }
  void offer(float d, int j) {
    const std::pair<float, int> x{d, j};
    if (k_ == 1) {  // wants() said x comes first: it replaces the list
      best_.assign(1, x);
      worst_ = x;
      return;
    }
    auto at = best_.end();
    while (at != best_.begin() && x < *(at - 1)) --at;
    best_.insert(at, x);
    if (static_cast<int>(best_.size()) > k_) best_.pop_back();
    if (static_cast<int>(best_.size()) == k_) worst_ = best_.back();
  }
  const std::vector<std::pair<float, int>>& best() const { return best_; }

 private:
  int k_;
  std::pair<float, int> worst_{std::numeric_limits<float>::infinity(), -1};
  std::vector<std::pair<float, int>> best_;
};

// Exact kNN, the distance matrix never stored, each query meeting only the
// references that could be among its k nearest.
//  - The distances. A group of kLanes queries (held transposed, dimension by
//    dimension, as two vectors of 8 lanes) meets a tile of 1-4 references at a
//    time; their squared distances ((-2 q.r) + |q|^2) + |r|^2 are formed in
//    registers, and the tile goes to the k-best lists only when one of them is
//    at most a list's worst. q.r is a sequential sum over the dimensions, one
//    multiply and one add each (no fused multiply-add), so the bits are the same
//    whatever the vector width (the AVX2 copy below, or the baseline: SSE2 on
//    x86-64) and the thread count.
//  - The window. References and queries are ordered by their projection p on
//    the references' first principal axis u (|u| = 1, so |p(q) - p(r)| <= |q - r|:
//    FPFH's first axis holds about 80 % of its variance). A group starts at the
//    references nearest its queries' projections and widens the window one tile
//    at a time on each side; a side stops when, for each of its queries, the next
//    reference's (p(r) - p(q))^2 exceeds the list's worst distance by more than
//    the float arithmetic's rounding can move a distance (rounding_bound): every
//    reference beyond lies farther in p, so none of them could enter. On a room
//    pair's 12.5 thousand FPFH key points a group meets about a third of them.
//  - Mostly zero references (SHOT, SHOT-colour) are read through their nonzero
//    entries only, which gives the same sums (tile_step_sparse): paper-best's
//    align stage on a room pair (SHOT-colour, 1344 bins, 87 % zeros) went from
//    0.45 to 0.25 s at one thread.
//  - The answer is the k least (distance, index) pairs, which does not depend on
//    the order references are met in: the same as scanning them all.
constexpr long kLanes = 16;
constexpr long kBlock = 256;  // queries per task (kBlock / kLanes groups)
using Lanes = float __attribute__((vector_size(8 * sizeof(float))));  // half a group
using LaneMask = int __attribute__((vector_size(8 * sizeof(int))));
using LaneBits = unsigned long long __attribute__((vector_size(8 * sizeof(int))));

// The bound on |computed - exact| squared distance, over (|q| + |r|)^2: a dot
// product of n terms in float is within n u sum |q_i r_i| of the exact one (u =
// 2^-24), the norms within n u |q|^2 and n u |r|^2, and the two additions within
// 2 u of their magnitudes; 4 (n + 2) 2^-23 is eight times that.
double rounding_bound(long dim) { return 4.0 * static_cast<double>(dim + 2) * 0x1p-23; }

// The "reference" side of a search, in order of projection.
struct Sorted {
  Eigen::MatrixXf data;       // dim x n: column s is packed column id[s] (empty for the queries)
  std::vector<float> norm;    // |r|^2 (the packed sq_norm)
  std::vector<double> proj;   // ascending
  std::vector<int> id;        // sorted position -> packed index
  double max_length = 0;      // the largest |r|
  // Mostly zero references (SHOT: 75 % of its entries are zero on a PCL capture,
  // SHOT-colour 87 % on a room view): column s's nonzero entries, in dimension
  // order, are nz_dim / nz_val [nz_start[s], nz_start[s + 1]); empty when dense.
  std::vector<int> nz_start, nz_dim;
  std::vector<float> nz_val;
  bool sparse() const { return !nz_start.empty(); }
};

// The nonzero entries of r's columns, when at most half of its entries are nonzero
// (a dot product then skips the rest: see tile_step_sparse).
void index_nonzeros(Sorted& r) {
  const long dim = r.data.rows(), n = r.data.cols();
  long nonzero = 0;
  for (long c = 0; c < n; ++c)
    for (long d = 0; d < dim; ++d) nonzero += r.data(d, c) != 0.0f;
  if (n == 0 || 2 * nonzero > dim * n) return;
  r.nz_start.reserve(static_cast<size_t>(n + 1));
  r.nz_dim.reserve(static_cast<size_t>(nonzero));
  r.nz_val.reserve(static_cast<size_t>(nonzero));
  for (long c = 0; c < n; ++c) {
    r.nz_start.push_back(static_cast<int>(r.nz_dim.size()));
    for (long d = 0; d < dim; ++d)
      if (r.data(d, c) != 0.0f) r.nz_dim.push_back(static_cast<int>(d)), r.nz_val.push_back(r.data(d, c));
  }
  r.nz_start.push_back(static_cast<int>(r.nz_dim.size()));
}

// The first principal axis of `p`'s columns, by power iteration over at most
// 256 of them taken at a fixed stride (its exactness does not matter: any unit
// vector gives a valid bound, a good one a narrow window; over every column, the
// axis of 3700 SHOT-colour descriptors cost more than the window saved).
Eigen::VectorXd principal_axis(const Packed& p) {
  const long dim = p.data.rows(), n = p.data.cols();
  const long stride = std::max<long>(1, (n + 255) / 256);
  Eigen::MatrixXd x(dim, (n + stride - 1) / stride);
  for (long c = 0, s = 0; c < n; c += stride, ++s) x.col(s) = p.data.col(c).cast<double>();
  const Eigen::VectorXd mean = x.rowwise().mean();
  x.colwise() -= mean;
  Eigen::VectorXd v = Eigen::VectorXd::Constant(dim, 1.0 / std::sqrt(static_cast<double>(dim)));
  for (int it = 0; it < 8; ++it) {
    const Eigen::VectorXd w = x * (x.transpose() * v);
    const double len = w.norm();
    if (!(len > 0) || !std::isfinite(len)) break;
    v = w / len;
  }
  return v;
}

// `p` in order of projection on u; `columns` false leaves data empty (the queries:
// a block reads their packed columns through id).
Sorted sort_by(const Packed& p, const Eigen::VectorXd& u, bool columns) {
  Sorted s;
  const long n = p.data.cols();
  // (projection, index) pairs sorted side by side: the order of a sort of the
  // indices by projection, ties to the lower index, without a lookup per comparison
  std::vector<std::pair<double, int>> order(static_cast<size_t>(n));
  for (long c = 0; c < n; ++c) order[static_cast<size_t>(c)] = {u.dot(p.data.col(c).cast<double>()), static_cast<int>(c)};
  std::sort(order.begin(), order.end());
  s.id.resize(static_cast<size_t>(n));
  for (long c = 0; c < n; ++c) s.id[static_cast<size_t>(c)] = order[static_cast<size_t>(c)].second;
  if (columns) s.data.resize(p.data.rows(), n);
  s.norm.resize(static_cast<size_t>(n));
  s.proj.resize(static_cast<size_t>(n));
  for (long c = 0; c < n; ++c) {
    const int j = s.id[static_cast<size_t>(c)];
    if (columns) s.data.col(c) = p.data.col(j);
    s.norm[static_cast<size_t>(c)] = p.sq_norm[j];
    s.proj[static_cast<size_t>(c)] = order[static_cast<size_t>(c)].first;
    s.max_length = std::max(s.max_length, std::sqrt(static_cast<double>(p.sq_norm[j])));
  }
  return s;
}

struct Block {
  long len = 0;
  std::vector<int> qid;      // lane i -> packed query index
  std::vector<float> qt;     // group g, dimension d, lane l at (g * dim + d) * kLanes + l (0 beyond len)
  std::vector<float> qnorm;  // group g, lane l at g * kLanes + l
  std::vector<float> worst;  // the same layout: the lists' worst() (-inf beyond len)
  std::vector<double> qproj, slack;  // per lane: the projection, and the rounding slack of its distances
  std::vector<KBest> best;
};


// (by reference: a vector of this width passed by value would change the ABI
// with the instruction set)
REGLAB_ALWAYS_INLINE void load(Lanes& v, const float* p) { std::memcpy(&v, p, sizeof v); }

// Offers a tile's distances (t references from sorted position j) to the group's
// lists and refreshes their thresholds.
void offer_tile(const float (*tile)[kLanes], long t, long j, const Sorted& r, Block& b, long g) {
  const long lanes = std::min(kLanes, b.len - g * kLanes);
  for (long m = 0; m < t; ++m) {
    const int id = r.id[static_cast<size_t>(j + m)];
    for (long l = 0; l < lanes; ++l) {
      KBest& list = b.best[static_cast<size_t>(g * kLanes + l)];
      const float d = tile[m][l];
      if (list.wants(d, id)) list.offer(d, id);
    }
  }
  for (long l = 0; l < lanes; ++l)
    b.worst[static_cast<size_t>(g * kLanes + l)] = b.best[static_cast<size_t>(g * kLanes + l)].worst();
}

// lo, hi: one reference's dot products with the group's two halves, made its
// squared distances ((-2 q.r) + |q|^2) + |r|^2; `beats` gets the lanes where one
// is at most the list's worst. With Swapped the lanes hold the search's
// references and `rn` its query's norm (the mutual check's backward search): the
// same sum in the same order, so the same bits as the forward search's.
template <bool Swapped>
REGLAB_ALWAYS_INLINE void finish(Lanes& lo, Lanes& hi, const Lanes& qn_lo, const Lanes& qn_hi, float rn,
                                 const Lanes& w_lo, const Lanes& w_hi, LaneMask& beats) {
  const Lanes zero = {};
  if constexpr (Swapped) {
    lo = (-2.0f * lo + rn) + qn_lo;
    hi = (-2.0f * hi + rn) + qn_hi;
  } else {
    lo = (-2.0f * lo + qn_lo) + rn;
    hi = (-2.0f * hi + qn_hi) + rn;
  }
  lo = lo > zero ? lo : zero;  // std::max(0, d): rounding can make it negative
  hi = hi > zero ? hi : zero;
  beats |= (lo <= w_lo) | (hi <= w_hi);
}

REGLAB_ALWAYS_INLINE void store(float* to, const Lanes& lo, const Lanes& hi) {
  std::memcpy(to, &lo, sizeof lo);
  std::memcpy(to + 8, &hi, sizeof hi);
}

// The T dot products of the references from sorted position j with group g
// (accumulators a_t, b_t: the group's two halves) made squared distances, and
// offered to the group's lists when one of them is at most a list's worst.
template <long T, bool Swapped>
REGLAB_ALWAYS_INLINE void offer_sums(const Sorted& r, long j, Block& b, long g, Lanes& a0, Lanes& b0, Lanes& a1,
                                     Lanes& b1, Lanes& a2, Lanes& b2, Lanes& a3, Lanes& b3) {
  Lanes qn_lo, qn_hi, w_lo, w_hi;
  load(qn_lo, b.qnorm.data() + g * kLanes);
  load(qn_hi, b.qnorm.data() + g * kLanes + 8);
  load(w_lo, b.worst.data() + g * kLanes);
  load(w_hi, b.worst.data() + g * kLanes + 8);
  const float* rn = r.norm.data() + j;
  LaneMask beats = {};
  finish<Swapped>(a0, b0, qn_lo, qn_hi, rn[0], w_lo, w_hi, beats);
  if constexpr (T > 1) finish<Swapped>(a1, b1, qn_lo, qn_hi, rn[1], w_lo, w_hi, beats);
  if constexpr (T > 2) {
    finish<Swapped>(a2, b2, qn_lo, qn_hi, rn[2], w_lo, w_hi, beats);
    finish<Swapped>(a3, b3, qn_lo, qn_hi, rn[3], w_lo, w_hi, beats);
  }
  const LaneBits bits = reinterpret_cast<LaneBits>(beats);
  if ((bits[0] | bits[1] | bits[2] | bits[3]) == 0) return;
  float tile[T][kLanes];
  store(tile[0], a0, b0);
  if constexpr (T > 1) store(tile[1], a1, b1);
  if constexpr (T > 2) {
    store(tile[2], a2, b2);
    store(tile[3], a3, b3);
  }
  offer_tile(tile, T, j, r, b, g);
}

// T (1, 2 or 4) references from sorted position j against group g, the
// accumulators named (held in registers).
template <long T, bool Swapped>
REGLAB_ALWAYS_INLINE void tile_step(const Sorted& r, long dim, long j, Block& b, long g) {
  static_assert(T == 1 || T == 2 || T == 4, "tile width");
  const float* qt = b.qt.data() + g * dim * kLanes;
  const float* r0 = r.data.data() + j * dim;
  const float* r1 = r0 + (T > 1 ? dim : 0);
  const float* r2 = r0 + (T > 2 ? 2 * dim : 0);
  const float* r3 = r0 + (T > 2 ? 3 * dim : 0);
  Lanes a0 = {}, b0 = {}, a1 = {}, b1 = {}, a2 = {}, b2 = {}, a3 = {}, b3 = {};
  for (long d = 0; d < dim; ++d) {
    Lanes lo, hi;
    load(lo, qt + d * kLanes);
    load(hi, qt + d * kLanes + 8);
    a0 += lo * r0[d];
    b0 += hi * r0[d];
    if constexpr (T > 1) {
      a1 += lo * r1[d];
      b1 += hi * r1[d];
    }
    if constexpr (T > 2) {
      a2 += lo * r2[d];
      b2 += hi * r2[d];
      a3 += lo * r3[d];
      b3 += hi * r3[d];
    }
  }
  offer_sums<T, Swapped>(r, j, b, g, a0, b0, a1, b1, a2, b2, a3, b3);
}

// tile_step over the references' nonzero entries only. The dense sum adds
// q_d r_d for every d in order from +0; a term with r_d = 0 is a zero (q is
// finite), and adding a zero to a sum that is not -0 leaves it unchanged (a sum
// from +0 is never -0 in round-to-nearest), so skipping those terms gives the
// same bits. The T references' sums run side by side over their common length
// (independent chains), then each finishes alone.
template <long T, bool Swapped>
REGLAB_ALWAYS_INLINE void tile_step_sparse(const Sorted& r, long dim, long j, Block& b, long g) {
  static_assert(T == 1 || T == 2 || T == 4, "tile width");
  const float* qt = b.qt.data() + g * dim * kLanes;
  const int* start = r.nz_start.data() + j;
  const int* nd = r.nz_dim.data();
  const float* nv = r.nz_val.data();
  Lanes a0 = {}, b0 = {}, a1 = {}, b1 = {}, a2 = {}, b2 = {}, a3 = {}, b3 = {};
  const auto term = [&](Lanes& lo_sum, Lanes& hi_sum, int k) {
    Lanes lo, hi;
    const float* q = qt + static_cast<long>(nd[k]) * kLanes;
    load(lo, q);
    load(hi, q + 8);
    lo_sum += lo * nv[k];
    hi_sum += hi * nv[k];
  };
  int k0 = start[0], k1 = T > 1 ? start[1] : 0, k2 = T > 2 ? start[2] : 0, k3 = T > 2 ? start[3] : 0;
  const int e0 = start[1], e1 = T > 1 ? start[2] : 0, e2 = T > 2 ? start[3] : 0, e3 = T > 2 ? start[4] : 0;
  int common = e0 - k0;
  if constexpr (T > 1) common = std::min(common, e1 - k1);
  if constexpr (T > 2) common = std::min({common, e2 - k2, e3 - k3});
  for (int t = 0; t < common; ++t) {
    term(a0, b0, k0 + t);
    if constexpr (T > 1) term(a1, b1, k1 + t);
    if constexpr (T > 2) {
      term(a2, b2, k2 + t);
      term(a3, b3, k3 + t);
    }
  }
  for (int k = k0 + common; k < e0; ++k) term(a0, b0, k);
  if constexpr (T > 1)
    for (int k = k1 + common; k < e1; ++k) term(a1, b1, k);
  if constexpr (T > 2) {
    for (int k = k2 + common; k < e2; ++k) term(a2, b2, k);
    for (int k = k3 + common; k < e3; ++k) term(a3, b3, k);
  }
  offer_sums<T, Swapped>(r, j, b, g, a0, b0, a1, b1, a2, b2, a3, b3);
}

// True when no reference at sorted position j or beyond it on its side (Right:
// positions >= j, else <= j) can enter a list of group g: for each of the
// group's queries the gap in projection, squared, exceeds the list's worst plus
// the rounding slack (and the gap has the side's sign).
template <bool Right>
REGLAB_ALWAYS_INLINE bool beyond_reach(const Sorted& r, long j, const Block& b, long g) {
  const long lanes = std::min(kLanes, b.len - g * kLanes);
  const double p = r.proj[static_cast<size_t>(j)];
  for (long l = 0; l < lanes; ++l) {
    const auto i = static_cast<size_t>(g * kLanes + l);
    const double gap = Right ? p - b.qproj[i] : b.qproj[i] - p;
    if (!(gap > 0 && gap * gap > static_cast<double>(b.worst[i]) + b.slack[i])) return false;
  }
  return true;
}

// The references of [from, to) (sorted positions) against group g, Tile at a time.
template <long Tile, bool Swapped>
REGLAB_ALWAYS_INLINE void scan_range(const Sorted& r, long dim, long from, long to, Block& b, long g) {
  long j = from;
  if (r.sparse()) {
    for (; j + Tile <= to; j += Tile) tile_step_sparse<Tile, Swapped>(r, dim, j, b, g);
    for (; j < to; ++j) tile_step_sparse<1, Swapped>(r, dim, j, b, g);
    return;
  }
  for (; j + Tile <= to; j += Tile) tile_step<Tile, Swapped>(r, dim, j, b, g);
  for (; j < to; ++j) tile_step<1, Swapped>(r, dim, j, b, g);
}

// Every group of the block: its window grows from the references whose
// projections are nearest its queries', a tile per side in turn, until both
// sides are beyond reach.
template <long Tile, bool Swapped>
REGLAB_ALWAYS_INLINE void scan_block_as(const Sorted& r, long dim, Block& b) {
  const long nr = r.data.cols();
  const long groups = (b.len + kLanes - 1) / kLanes;
  for (long g = 0; g < groups; ++g) {
    const long lanes = std::min(kLanes, b.len - g * kLanes);
    const double mid = b.qproj[static_cast<size_t>(g * kLanes + (lanes - 1) / 2)];
    long right = std::lower_bound(r.proj.begin(), r.proj.end(), mid) - r.proj.begin();
    long left = right;  // the window is [left, right)
    bool go_right = right < nr, go_left = left > 0;
    while (go_right || go_left) {
      if (go_right) {
        if (beyond_reach<true>(r, right, b, g)) {
          go_right = false;
        } else {
          const long to = std::min(nr, right + Tile);
          scan_range<Tile, Swapped>(r, dim, right, to, b, g);
          right = to;
          go_right = right < nr;
        }
      }
      if (go_left) {
        if (beyond_reach<false>(r, left - 1, b, g)) {
          go_left = false;
        } else {
          const long from = std::max(0L, left - Tile);
          scan_range<Tile, Swapped>(r, dim, from, left, b, g);
          left = from;
          go_left = left > 0;
        }
      }
    }
  }
}

template <long Tile>
REGLAB_ALWAYS_INLINE void scan_block(const Sorted& r, long dim, bool swapped, Block& b) {
  if (swapped)
    scan_block_as<Tile, true>(r, dim, b);
  else
    scan_block_as<Tile, false>(r, dim, b);
}

// Tile: references per step (4 where 16 vector registers of 8 floats hold the
// accumulators, 2 at the baseline's 4 floats); the bits do not depend on it.
void scan_block_baseline(const Sorted& r, long dim, bool swapped, Block& b) { scan_block<2>(r, dim, swapped, b); }

#if defined(__GNUC__) && defined(__x86_64__)
__attribute__((target("avx2"))) void scan_block_avx2(const Sorted& r, long dim, bool swapped, Block& b) {
  scan_block<4>(r, dim, swapped, b);
}
#endif

using Scan = void (*)(const Sorted&, long, bool, Block&);

// The AVX2 copy where the CPU has it (and the test hook allows it), else the baseline.
Scan scan_kernel() {
#if defined(__GNUC__) && defined(__x86_64__)
  if (use_avx2()) return scan_block_avx2;
#endif
  return scan_block_baseline;
}

// The k nearest references (packed indices) of every query, nearest first; ties
// to the lower index. `swapped`: the distances summed as the search with the
// roles the other way round sums them (the mutual check's backward search).
std::vector<std::vector<Correspondence>> knn(const Packed& q, const Packed& r, int k, int threads,
                                             bool swapped = false) {
  const long nq = q.data.cols(), nr = r.data.cols(), dim = q.data.rows();
  std::vector<std::vector<Correspondence>> out(static_cast<size_t>(nq));
  if (nq == 0 || nr == 0 || k <= 0) return out;
  const Eigen::VectorXd u = principal_axis(r);
  Sorted refs = sort_by(r, u, true);
  index_nonzeros(refs);
  const Sorted queries = sort_by(q, u, false);  // groups of queries near in projection share a window
  const double bound = rounding_bound(dim);
  const int nthreads = thread_count(threads);
  const long nblocks = (nq + kBlock - 1) / kBlock;
  const int kk = static_cast<int>(std::min<long>(k, nr));
  const Scan scan = scan_kernel();
#pragma omp parallel num_threads(nthreads)
  {
    // the thread's block buffers, kept from one search to the next (every entry
    // is written for each block before it is read: a small pair's search spent
    // a tenth of its time allocating and zeroing them)
    thread_local Block b;
    b.qid.resize(static_cast<size_t>(kBlock));
    if (b.qt.size() < static_cast<size_t>(kBlock * dim)) b.qt.resize(static_cast<size_t>(kBlock * dim));
    b.qnorm.resize(static_cast<size_t>(kBlock));
    b.worst.resize(static_cast<size_t>(kBlock));
    b.qproj.resize(static_cast<size_t>(kBlock));
    b.slack.resize(static_cast<size_t>(kBlock));
    if (b.best.empty() || b.best.front().k() != kk) b.best.assign(static_cast<size_t>(kBlock), KBest(kk));
#pragma omp for schedule(dynamic)
    for (long blk = 0; blk < nblocks; ++blk) {
      const long start = blk * kBlock;
      b.len = std::min(kBlock, nq - start);
      for (long i = 0; i < kBlock; ++i) {
        const long g = i / kLanes, l = i % kLanes;
        const bool in = i < b.len;
        const auto si = static_cast<size_t>(i);
        const long qcol = in ? queries.id[static_cast<size_t>(start + i)] : 0;  // the packed column
        for (long d = 0; d < dim; ++d)
          b.qt[static_cast<size_t>((g * dim + d) * kLanes + l)] = in ? q.data(d, qcol) : 0.0f;
        b.qnorm[si] = in ? queries.norm[static_cast<size_t>(start + i)] : 0.0f;
        b.worst[si] = in ? std::numeric_limits<float>::infinity() : -std::numeric_limits<float>::infinity();
        b.qid[si] = in ? static_cast<int>(qcol) : -1;
        b.qproj[si] = in ? queries.proj[static_cast<size_t>(start + i)] : 0.0;
        const double reach = in ? std::sqrt(static_cast<double>(b.qnorm[si])) + refs.max_length : 0.0;
        b.slack[si] = bound * reach * reach;  // infinite for an infinite norm: never beyond reach
        b.best[si].clear();
      }
      scan(refs, dim, swapped, b);
      for (long i = 0; i < b.len; ++i) {
        auto& list = out[static_cast<size_t>(b.qid[static_cast<size_t>(i)])];
        const auto& best = b.best[static_cast<size_t>(i)].best();
        list.reserve(best.size());
        for (const auto& [d, j] : best) list.push_back({-1, j, std::sqrt(d)});
      }
    }
  }
  return out;
}

// The columns `cols` of `p`, as a Packed of their own (original: their indices in p).
Packed subset(const Packed& p, const std::vector<int>& cols) {
  Packed s;
  s.original = cols;
  s.data.resize(p.data.rows(), static_cast<long>(cols.size()));
  s.sq_norm.resize(static_cast<long>(cols.size()));
  for (size_t c = 0; c < cols.size(); ++c) {
    s.data.col(static_cast<long>(c)) = p.data.col(cols[c]);
    s.sq_norm[static_cast<long>(c)] = p.sq_norm[cols[c]];
  }
  return s;
}

}  // namespace

std::vector<std::vector<Correspondence>> knn_match(const Descriptors& source, const Descriptors& target, int k,
                                                   int threads) {
  std::vector<std::vector<Correspondence>> out(static_cast<size_t>(source.size()));
  if (source.dim() != target.dim()) return out;
  const Packed s = pack(source), t = pack(target);
  auto packed = knn(s, t, k, threads);
  for (size_t i = 0; i < packed.size(); ++i) {  // each list moved to its source, its indices made the originals
    auto& list = out[static_cast<size_t>(s.original[i])];
    list = std::move(packed[i]);
    for (auto& c : list) c.source = s.original[i], c.target = t.original[static_cast<size_t>(c.target)];
  }
  return out;
}

std::vector<Correspondence> match(const Descriptors& source, const Descriptors& target, const MatchOptions& o) {
  std::vector<Correspondence> result;
  if (source.dim() != target.dim()) return result;
  const Packed s = pack(source), t = pack(target);
  const bool ratio = o.ratio < 1.0f;
  const int k = std::max(o.k, ratio ? 2 : 1);
  auto forward = knn(s, t, k, o.threads);
  // the mutual check: each first candidate's own nearest source, searched the
  // other way round with the forward search's distance bits (ties to the lower
  // source index), for the targets that are some source's first candidate only
  std::vector<int> backward;
  if (o.mutual) {
    std::vector<int> firsts;
    std::vector<char> seen(static_cast<size_t>(t.data.cols()), 0);
    for (const auto& list : forward)
      if (!list.empty() && !seen[static_cast<size_t>(list[0].target)])
        seen[static_cast<size_t>(list[0].target)] = 1, firsts.push_back(list[0].target);
    std::sort(firsts.begin(), firsts.end());
    const auto back = knn(subset(t, firsts), s, 1, o.threads, true);
    backward.assign(static_cast<size_t>(t.data.cols()), -1);
    for (size_t c = 0; c < firsts.size(); ++c)
      if (!back[c].empty()) backward[static_cast<size_t>(firsts[c])] = back[c][0].target;
  }
  for (size_t i = 0; i < forward.size(); ++i) {
    const auto& list = forward[i];
    if (list.empty()) continue;
    if (ratio && list.size() >= 2 && !(list[0].distance < o.ratio * list[1].distance)) continue;
    const int keep = (o.mutual || ratio) ? 1 : std::min<int>(o.k, static_cast<int>(list.size()));
    for (int m = 0; m < keep; ++m) {
      const auto& c = list[static_cast<size_t>(m)];
      if (o.mutual) {
        if (backward[static_cast<size_t>(c.target)] != static_cast<int>(i)) continue;
      }
      result.push_back({s.original[i], t.original[static_cast<size_t>(c.target)], c.distance});
    }
  }
  return result;
}

}  // namespace reglab
