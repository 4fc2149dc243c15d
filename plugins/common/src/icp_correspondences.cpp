#include "reglab/support/icp_correspondences.hpp"

#include <spdlog/spdlog.h>

#include <cmath>

#include "reglab/cloud.hpp"
#include "reglab/support/support.hpp"

namespace reglab::support {

namespace {

using Vec3 = Eigen::Vector3d;

// Target: with normals when the estimator or the normal test needs them (only
// points with finite normals then), otherwise every finite point; normals for
// the degeneracy check come along when the frame has them, else are estimated.
Cloud::Ptr target_cloud(const Frame& target, bool normals, const IcpOptions& o, const std::string& plugin) {
  if (normals) return surface_with_normals(target, plugin);
  Cloud::Ptr tgt = remove_non_finite(*target.cloud);
  if (o.degeneracy_threshold > 0 && !has_normals(*tgt) && tgt->size() >= 3) {
    spdlog::debug("{}: target '{}' has no normals: estimating them (radius 3res) for the degeneracy check", plugin,
                  target.id);
    estimate_normals(*tgt, 3 * cloud_resolution(target), 0, std::max(1, o.threads));
  }
  return tgt;
}

std::string too_few_points(const Frame& target, const IcpClouds& c, const IcpEstimator& estimator) {
  const long need = estimator.min_pairs();
  if (static_cast<long>(c.target->size()) < need && estimator.needs_target_normals() &&
      static_cast<long>(count_finite(*target.cloud)) >= need)
    return "degenerate geometry: only " + std::to_string(c.target->size()) + " of " +
           std::to_string(count_finite(*target.cloud)) +
           " target points have a finite normal (points on a line or scattered points have no tangent plane)";
  if (static_cast<long>(c.target->size()) < need || static_cast<long>(c.source->size()) < need)
    return "fewer than " + std::to_string(need) + " usable points (source " + std::to_string(c.source->size()) +
           ", target " + std::to_string(c.target->size()) +
           (estimator.needs_target_normals() ? "; target points need finite normals)" : ")");
  return {};
}

}  // namespace

IcpClouds icp_clouds(const Frame& source, const Frame& target, const IcpEstimator& estimator, const IcpOptions& o,
                     const std::string& plugin, std::string& reason) {
  const bool normal_test = o.max_normal_angle > 0;
  const bool target_normals = estimator.needs_target_normals() || normal_test;
  const bool source_normals = normal_test || estimator.needs_source_normals();
  IcpClouds c;
  c.target = target_cloud(target, target_normals, o, plugin);
  // The source selected as the target is: when only target points with a normal
  // take part, so do only source points with one. Otherwise a source point whose
  // own copy in the target was left out pairs with a neighbour of that copy, and
  // ICP on identical clouds from the identity moved 3e-6 (issue 16).
  if (target_normals && (source_normals || has_normals(*source.cloud)))
    c.source = surface_with_normals(source, plugin);
  else
    c.source = source_normals ? remove_non_finite(*with_normals(source, plugin)) : remove_non_finite(*source.cloud);
  reason = too_few_points(target, c, estimator);
  if (!reason.empty()) return c;
  for (const auto& q : *c.target) c.reference += q.getVector3fMap().cast<double>();
  c.reference /= static_cast<double>(c.target->size());
  return c;
}

CorrespondenceSearch::CorrespondenceSearch(const IcpClouds& clouds, const IcpOptions& o)
    : clouds_(clouds), o_(o), tree_(*clouds.target) {}

void CorrespondenceSearch::nearest(const Eigen::Isometry3d& T, Correspondences& c) const {
  const Cloud& src = *clouds_.source;
  const long n = static_cast<long>(src.size());
  const int threads = std::max(1, o_.threads);
  const Eigen::Matrix3d R = T.linear();
  const Vec3 t = T.translation();
  c.moved.resize(src.size());
#pragma omp parallel for num_threads(threads) schedule(static)
  for (long i = 0; i < n; ++i)
    c.moved[static_cast<size_t>(i)] = (R * src[static_cast<size_t>(i)].getVector3fMap().cast<double>() + t).cast<float>();
  // bounded: far-off points (partial overlap) cost as little as the rest
  const double max_d = o_.max_correspondence_distance;
  // tracked from the last searches: the estimate moves little between
  // iterations, so most points keep their partner without a search (the same answer)
  tree_.nearest_tracked(c.moved, c.track, c.target, c.d2, threads, static_cast<float>(max_d));
  const auto max_d2 = static_cast<float>(max_d * max_d);
  for (size_t i = 0; i < c.target.size(); ++i)
    if (c.target[i] >= 0 && c.d2[i] > max_d2) c.target[i] = -1;
}

void CorrespondenceSearch::pair_up(const Eigen::Isometry3d& T, Correspondences& c) const {
  nearest(T, c);
  if (o_.reciprocal) reject_non_reciprocal(c);
  if (o_.max_normal_angle > 0) reject_normals(T, c);
}

void CorrespondenceSearch::reject_non_reciprocal(Correspondences& c) const {
  const NearestNeighbours source_tree(c.moved);
  std::vector<long> paired;
  std::vector<Eigen::Vector3f> matched;
  for (size_t i = 0; i < c.target.size(); ++i)
    if (c.target[i] >= 0) {
      paired.push_back(static_cast<long>(i));
      matched.push_back((*clouds_.target)[static_cast<size_t>(c.target[i])].getVector3fMap());
    }
  std::vector<int> back;
  std::vector<float> back_d2;
  source_tree.nearest(matched, back, back_d2, std::max(1, o_.threads));
  for (size_t m = 0; m < paired.size(); ++m)
    if (back[m] != paired[m]) c.target[static_cast<size_t>(paired[m])] = -1;
}

void CorrespondenceSearch::reject_normals(const Eigen::Isometry3d& T, Correspondences& c) const {
  const Eigen::Matrix3d R = T.linear();
  const double min_cos = std::cos(o_.max_normal_angle);
  const long n = static_cast<long>(c.target.size());
  const Cloud& src = *clouds_.source;
  const Cloud& tgt = *clouds_.target;
#pragma omp parallel for num_threads(std::max(1, o_.threads)) schedule(static)
  for (long i = 0; i < n; ++i) {
    const auto k = static_cast<size_t>(i);
    if (c.target[k] < 0) continue;
    const Vec3 ns = R * src[k].getNormalVector3fMap().cast<double>();
    const Vec3 nt = tgt[static_cast<size_t>(c.target[k])].getNormalVector3fMap().cast<double>();
    if (!(ns.dot(nt) >= min_cos * ns.norm() * nt.norm())) c.target[k] = -1;
  }
}

}  // namespace reglab::support
