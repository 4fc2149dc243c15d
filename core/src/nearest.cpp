#include "reglab/nearest.hpp"
#include "reglab/threads.hpp"

#include <flann/flann.hpp>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <map>
#include <mutex>
#include <utility>

#include "reglab/cloud.hpp"

#ifdef _OPENMP
#include <omp.h>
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
    std::sort(order.begin(), order.end());
    for (auto& v : coord_) v.resize(n);
    index_.resize(n);
    size_t cells = 0;
    for (size_t i = 0; i < n; ++i) cells += i == 0 || order[i].first != order[i - 1].first;
    capacity_ = 16;
    while (capacity_ < 2 * cells) capacity_ *= 2;
    slots_.assign(capacity_, Slot{});
    for (size_t i = 0; i < n;) {
      size_t j = i;
      for (; j < n && order[j].first == order[i].first; ++j) {
        const auto p = static_cast<size_t>(order[j].second);
        for (size_t a = 0; a < 3; ++a) coord_[a][j] = xyz[3 * p + a];
        index_[j] = order[j].second;
      }
      Slot& slot = slots_[find(order[i].first)];
      slot = {order[i].first, static_cast<int>(i), static_cast<int>(j)};
      i = j;
    }
    return true;
  }

  // For every finite query, emit(i, found): the points within sqrt(r2) of query i
  // as (squared distance, packed index), sorted. Queries are grouped by cell, so
  // the cells around one are looked up once for all the queries in it; the three
  // cells of a row along x are contiguous in the point arrays, so a query scans
  // at most nine runs of points.
  template <class Emit>
  void batch(const std::vector<Eigen::Vector3f>& queries, float r2, int threads, Emit&& emit) const {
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
    std::sort(order.begin(), order.end());
    std::vector<size_t> groups;  // where each cell's queries start in `order`
    for (size_t i = 0; i < order.size(); ++i)
      if (i == 0 || order[i].first != order[i - 1].first) groups.push_back(i);
    groups.push_back(order.size());
    const long ngroups = static_cast<long>(groups.size()) - 1;
    (void)threads;
#pragma omp parallel num_threads(threads)
    {
      std::vector<std::pair<int, int>> runs;
      std::vector<std::pair<float, int>> found;
#pragma omp for schedule(dynamic, 16)
      for (long g = 0; g < ngroups; ++g) {
        const uint64_t key = order[groups[static_cast<size_t>(g)]].first;
        const auto x = static_cast<int64_t>(key & (kSpan - 1)), y = static_cast<int64_t>((key >> kBits) & (kSpan - 1)),
                   z = static_cast<int64_t>(key >> (2 * kBits));
        runs.clear();
        for (int64_t dz = -1; dz <= 1; ++dz)
          for (int64_t dy = -1; dy <= 1; ++dy)
            for (int64_t dx = -1; dx <= 1; ++dx) {
              const Slot& slot = slots_[find(pack(x + dx, y + dy, z + dz))];
              if (slot.begin < 0) continue;
              if (!runs.empty() && runs.back().second == slot.begin)
                runs.back().second = slot.end;  // the next cell along x: one run
              else
                runs.emplace_back(slot.begin, slot.end);
            }
        const float *px = coord_[0].data(), *py = coord_[1].data(), *pz = coord_[2].data();
        for (size_t m = groups[static_cast<size_t>(g)]; m < groups[static_cast<size_t>(g) + 1]; ++m) {
          const int i = order[m].second;
          const float* q = queries[static_cast<size_t>(i)].data();
          found.clear();
          for (const auto& [b, e] : runs)
            for (int j = b; j < e; ++j) {
              const float ex = q[0] - px[j], ey = q[1] - py[j], ez = q[2] - pz[j];
              const float d2 = (ex * ex + ey * ey) + ez * ez;
              if (d2 < r2) found.emplace_back(d2, index_[static_cast<size_t>(j)]);
            }
          std::sort(found.begin(), found.end());
          emit(static_cast<size_t>(i), found);
        }
      }
    }
  }

 private:
  struct Slot {
    uint64_t key = ~uint64_t{0};
    int begin = -1, end = -1;
  };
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
  // The slot of `key`: where it is, or the empty slot where it would go (linear probing).
  size_t find(uint64_t key) const {
    size_t h = static_cast<size_t>((key * 0x9E3779B97F4A7C15ull) >> 20) & (capacity_ - 1);
    while (slots_[h].begin >= 0 && slots_[h].key != key) h = (h + 1) & (capacity_ - 1);
    return h;
  }

  double cell_ = 0;
  std::array<double, 3> origin_{};
  std::array<std::vector<float>, 3> coord_;  // the points, cell by cell
  std::vector<int> index_;                   // their packed indices
  std::vector<Slot> slots_;
  size_t capacity_ = 0;
};

}  // namespace radius_grid

using radius_grid::RadiusGrid;

struct NearestNeighbours::Impl {
  std::vector<float> xyz;       // packed finite points
  std::vector<int> original;    // packed index -> cloud index
  // the k-d tree, built on first use (a radius search alone never needs it)
  mutable std::once_flag index_built;
  mutable std::unique_ptr<flann::Index<flann::L2_Simple<float>>> index;
  // radius grids, one per squared radius asked for (nullptr: the grid does not fit)
  mutable std::mutex grids_mutex;
  mutable std::map<float, std::shared_ptr<const RadiusGrid>> grids;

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
                                                           std::vector<std::vector<float>>* sq_distances) const {
  std::vector<std::vector<int>> out(queries.size());
  if (sq_distances) sq_distances->assign(queries.size(), {});
  if (impl_->original.empty() || queries.empty() || (k <= 0 && !(radius > 0))) return out;
  const auto r2 = static_cast<float>(radius * radius);  // as PCL rounds it
  if (k <= 0) {
    if (const auto grid = impl_->grid(static_cast<float>(radius))) {
      grid->batch(queries, r2, threads > 0 ? threads : thread_budget(),
                  [&](size_t i, const std::vector<std::pair<float, int>>& found) {
                    auto& list = out[i];
                    list.resize(found.size());
                    for (size_t m = 0; m < found.size(); ++m)
                      list[m] = impl_->original[static_cast<size_t>(found[m].second)];
                    if (sq_distances) {
                      auto& d = (*sq_distances)[i];
                      d.resize(found.size());
                      for (size_t m = 0; m < found.size(); ++m) d[m] = found[m].first;
                    }
                  });
      return out;
    }
  }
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

void NearestNeighbours::nearest(const std::vector<Eigen::Vector3f>& queries, std::vector<int>& index,
                                std::vector<float>& sq_distance, int threads, float max_distance) const {
  // The k-d tree, not the radius grid: once the tree holds a near point it prunes
  // the rest, where a grid query scans its 27 cells whole (tried: ICP's refine
  // stage took 1.2-1.45x as long).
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

}  // namespace reglab
