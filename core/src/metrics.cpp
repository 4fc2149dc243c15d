#include "reglab/metrics.hpp"


#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>

#include "reglab/cloud.hpp"
#include "reglab/nearest.hpp"
#include "reglab/errors.hpp"

namespace reglab {

double rotation_error_deg(const Eigen::Isometry3d& T_est, const Eigen::Isometry3d& T_gt) {
  const Eigen::Matrix3d dR = T_gt.linear().transpose() * T_est.linear();
  // atan2 of the sine (from the skew part) and the cosine (from the trace): exact
  // for small angles, where acos(trace) loses half the digits and turns float-level
  // rounding into hundredths of a degree.
  const Eigen::Vector3d axis(dR(2, 1) - dR(1, 2), dR(0, 2) - dR(2, 0), dR(1, 0) - dR(0, 1));
  return std::atan2(0.5 * axis.norm(), (dR.trace() - 1.0) / 2.0) * 180.0 / M_PI;
}

double translation_error_m(const Eigen::Isometry3d& T_est, const Eigen::Isometry3d& T_gt) {
  return (T_est.translation() - T_gt.translation()).norm();
}

bool registration_success(const Eigen::Isometry3d& T_est, const Eigen::Isometry3d& T_gt, double max_rre_deg,
                          double max_rte_m) {
  return rotation_error_deg(T_est, T_gt) < max_rre_deg && translation_error_m(T_est, T_gt) < max_rte_m;
}

Fit evaluate_fit(const Cloud& source, const Cloud& target, const Eigen::Isometry3d& T, double max_distance) {
  Fit fit;
  const NearestNeighbours tree(target);
  if (tree.size() == 0) return fit;
  const Eigen::Matrix3f R = T.linear().cast<float>();
  const Eigen::Vector3f t = T.translation().cast<float>();
  std::vector<Eigen::Vector3f> queries;
  queries.reserve(source.size());
  for (const auto& p : source)
    if (is_finite(p)) queries.push_back(R * p.getVector3fMap() + t);
  std::vector<int> idx;
  std::vector<float> d2;
  tree.nearest(queries, idx, d2, 0, static_cast<float>(max_distance));
  const double max_d2 = max_distance * max_distance;
  double sum = 0;
  for (size_t i = 0; i < queries.size(); ++i)
    if (idx[i] >= 0 && d2[i] <= max_d2) {
      ++fit.inliers;
      sum += d2[i];
    }
  fit.fitness = queries.empty() ? 0 : static_cast<double>(fit.inliers) / static_cast<double>(queries.size());
  fit.inlier_rmse = fit.inliers ? std::sqrt(sum / static_cast<double>(fit.inliers)) : 0;
  return fit;
}

// ---- Ground-truth metrics ------------------------------------------------------

Misalignment misalignment(const Cloud& source, const Eigen::Isometry3d& T_est, const Eigen::Isometry3d& T_gt) {
  Misalignment m;
  // e_i = ||(T_est - T_gt) p_i||: one affine map per point, accumulated in double.
  const Eigen::Matrix3d dR = T_est.linear() - T_gt.linear();
  const Eigen::Vector3d dt = T_est.translation() - T_gt.translation();
  double sum = 0;
  size_t n = 0;
  for (const Point& p : source) {
    if (!is_finite(p)) continue;
    sum += (dR * p.getVector3fMap().cast<double>() + dt).squaredNorm();
    ++n;
  }
  if (n == 0) return m;
  m.points = n;
  m.mse = sum / static_cast<double>(n);
  m.rmse = std::sqrt(m.mse);
  return m;
}

double misalignment_rmse(const Cloud& source, const Eigen::Isometry3d& T_est, const Eigen::Isometry3d& T_gt) {
  return misalignment(source, T_est, T_gt).rmse;
}

double misalignment_mse(const Cloud& source, const Eigen::Isometry3d& T_est, const Eigen::Isometry3d& T_gt) {
  return misalignment(source, T_est, T_gt).mse;
}

SuccessRate correspondence_success(const std::vector<Correspondence>& correspondences,
                                   const std::vector<Eigen::Vector3f>& source_positions,
                                   const std::vector<Eigen::Vector3f>& target_positions,
                                   const Eigen::Isometry3d& T_gt, double tau) {
  SuccessRate s;
  s.total = correspondences.size();
  for (const Correspondence& c : correspondences) {
    if (c.source < 0 || static_cast<size_t>(c.source) >= source_positions.size() || c.target < 0 ||
        static_cast<size_t>(c.target) >= target_positions.size())
      throw InputError("correspondence (" + std::to_string(c.source) + ", " + std::to_string(c.target) +
                           ") is outside the key points (" + std::to_string(source_positions.size()) + " source, " +
                           std::to_string(target_positions.size()) + " target)",
                       "pass the key points the correspondences were computed from");
    const Eigen::Vector3d p = T_gt * source_positions[static_cast<size_t>(c.source)].cast<double>();
    if ((p - target_positions[static_cast<size_t>(c.target)].cast<double>()).norm() <= tau) ++s.correct;
  }
  s.rate = s.total ? static_cast<double>(s.correct) / static_cast<double>(s.total) : 0;
  return s;
}

double correspondence_success_rate(const std::vector<Correspondence>& correspondences, const Keypoints& source,
                                   const Keypoints& target, const Eigen::Isometry3d& T_gt, double tau) {
  return correspondence_success(correspondences, source.positions, target.positions, T_gt, tau).rate;
}

namespace {

// For each source key point inside the overlap (all of them without a restriction),
// the distance from T_gt k to the nearest target key point (infinity when there is none).
std::vector<double> nearest_target_distances(const std::vector<Eigen::Vector3f>& source_keypoints,
                                             const std::vector<Eigen::Vector3f>& target_keypoints,
                                             const Eigen::Isometry3d& T_gt, const OverlapRestriction& overlap) {
  // Non-finite source key points count as not repeatable (and are outside any overlap).
  std::vector<Eigen::Vector3f> moved;
  std::vector<bool> finite;
  for (const auto& k : source_keypoints) {
    finite.push_back(k.allFinite());
    moved.push_back(finite.back() ? Eigen::Vector3f((T_gt * k.cast<double>()).cast<float>()) : Eigen::Vector3f::Zero());
  }
  std::vector<int> idx, overlap_idx;
  std::vector<float> d2, overlap_d2;
  NearestNeighbours(target_keypoints).nearest(moved, idx, d2);
  if (overlap.target)
    NearestNeighbours(*overlap.target).nearest(moved, overlap_idx, overlap_d2, 0, static_cast<float>(overlap.distance));
  const float max_overlap_d2 = static_cast<float>(overlap.distance * overlap.distance);
  std::vector<double> out;
  out.reserve(source_keypoints.size());
  for (size_t i = 0; i < moved.size(); ++i) {
    if (overlap.target && (!finite[i] || overlap_idx[i] < 0 || overlap_d2[i] > max_overlap_d2)) continue;
    out.push_back(finite[i] && idx[i] >= 0 ? std::sqrt(static_cast<double>(d2[i]))
                                           : std::numeric_limits<double>::infinity());
  }
  return out;
}

Repeatability count_within(const std::vector<double>& distances, double eps) {
  Repeatability r;
  r.considered = distances.size();
  for (double d : distances)
    if (d <= eps) ++r.repeatable;
  r.value = r.considered ? static_cast<double>(r.repeatable) / static_cast<double>(r.considered) : 0;
  return r;
}

}  // namespace

Repeatability repeatability(const std::vector<Eigen::Vector3f>& source_keypoints,
                            const std::vector<Eigen::Vector3f>& target_keypoints, const Eigen::Isometry3d& T_gt,
                            double eps, const OverlapRestriction& overlap) {
  return count_within(nearest_target_distances(source_keypoints, target_keypoints, T_gt, overlap), eps);
}

double repeatability(const Keypoints& source, const Keypoints& target, const Eigen::Isometry3d& T_gt, double eps,
                     const OverlapRestriction& overlap) {
  return repeatability(source.positions, target.positions, T_gt, eps, overlap).value;
}

std::vector<std::pair<double, double>> repeatability_curve(const std::vector<Eigen::Vector3f>& source_keypoints,
                                                           const std::vector<Eigen::Vector3f>& target_keypoints,
                                                           const Eigen::Isometry3d& T_gt, double max_eps, int steps,
                                                           const OverlapRestriction& overlap) {
  if (steps < 1) throw InputError("repeatability_curve: steps must be at least 1", "use e.g. steps = 30");
  const auto distances = nearest_target_distances(source_keypoints, target_keypoints, T_gt, overlap);
  std::vector<std::pair<double, double>> curve;
  curve.reserve(static_cast<size_t>(steps) + 1);
  for (int i = 0; i <= steps; ++i) {
    const double eps = max_eps * i / steps;
    curve.emplace_back(eps, count_within(distances, eps).value);
  }
  return curve;
}

double registration_recall(const std::vector<PosePair>& pairs, double max_rre_deg, double max_rte_m) {
  if (pairs.empty()) return 0;
  size_t ok = 0;
  for (const PosePair& p : pairs)
    if (registration_success(p.T_est, p.T_gt, max_rre_deg, max_rte_m)) ++ok;
  return static_cast<double>(ok) / static_cast<double>(pairs.size());
}

}  // namespace reglab
