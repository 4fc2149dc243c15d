#include "reglab/nearest.hpp"
#include "reglab/threads.hpp"

#include <flann/flann.hpp>
#include <cmath>
#include <utility>

#include "reglab/cloud.hpp"

#ifdef _OPENMP
#include <omp.h>
#endif

namespace reglab {

struct NearestNeighbours::Impl {
  std::vector<float> xyz;       // packed finite points
  std::vector<int> original;    // packed index -> cloud index
  std::unique_ptr<flann::Index<flann::L2_Simple<float>>> index;
};

NearestNeighbours::NearestNeighbours(const Cloud& cloud) : impl_(std::make_unique<Impl>()) {
  impl_->xyz.reserve(cloud.size() * 3);
  for (size_t i = 0; i < cloud.size(); ++i)
    if (is_finite(cloud[i])) {
      impl_->xyz.insert(impl_->xyz.end(), {cloud[i].x, cloud[i].y, cloud[i].z});
      impl_->original.push_back(static_cast<int>(i));
    }
  build();
}

NearestNeighbours::NearestNeighbours(const std::vector<Eigen::Vector3f>& points) : impl_(std::make_unique<Impl>()) {
  impl_->xyz.reserve(points.size() * 3);
  for (size_t i = 0; i < points.size(); ++i)
    if (points[i].allFinite()) {
      impl_->xyz.insert(impl_->xyz.end(), {points[i].x(), points[i].y(), points[i].z()});
      impl_->original.push_back(static_cast<int>(i));
    }
  build();
}

void NearestNeighbours::build() {
  if (impl_->original.empty()) return;
  flann::Matrix<float> data(impl_->xyz.data(), impl_->original.size(), 3);
  impl_->index = std::make_unique<flann::Index<flann::L2_Simple<float>>>(data, flann::KDTreeSingleIndexParams(15));
  impl_->index->buildIndex();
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
  if (!impl_->index || queries.empty() || (k <= 0 && !(radius > 0))) return out;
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
    impl_->index->knnSearch(qm, out, d2, static_cast<size_t>(std::min<size_t>(static_cast<size_t>(k), size())), params);
  else
    impl_->index->radiusSearch(qm, out, d2, static_cast<float>(radius * radius), params);
  for (auto& list : out)
    for (auto& i : list) i = impl_->original[static_cast<size_t>(i)];
  if (sq_distances) *sq_distances = std::move(d2);
  return out;
}

void NearestNeighbours::nearest(const std::vector<Eigen::Vector3f>& queries, std::vector<int>& index,
                                std::vector<float>& sq_distance, int threads, float max_distance) const {
  index.assign(queries.size(), -1);
  sq_distance.assign(queries.size(), std::numeric_limits<float>::infinity());
  if (!impl_->index || queries.empty()) return;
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
    impl_->index->radiusSearch(qm, im, dm, max_distance * max_distance, params);
    for (size_t i = 0; i < index.size(); ++i)
      if (index[i] < 0 || static_cast<size_t>(index[i]) >= impl_->original.size()) {
        index[i] = -1;
        sq_distance[i] = std::numeric_limits<float>::infinity();
      }
  } else {
    impl_->index->knnSearch(qm, im, dm, 1, params);
  }
  for (auto& i : index)
    if (i >= 0) i = impl_->original[static_cast<size_t>(i)];
}

}  // namespace reglab
