#include "reglab/metrics.hpp"

#include <pcl/kdtree/kdtree_flann.h>

#include <algorithm>
#include <cmath>

#include "reglab/cloud.hpp"

namespace reglab {

double rotation_error_deg(const Eigen::Isometry3d& T_est, const Eigen::Isometry3d& T_gt) {
  const Eigen::Matrix3d dR = T_gt.linear().transpose() * T_est.linear();
  const double c = std::clamp((dR.trace() - 1.0) / 2.0, -1.0, 1.0);
  return std::acos(c) * 180.0 / M_PI;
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
  auto tgt = remove_non_finite(target);
  if (tgt->empty()) return fit;
  pcl::KdTreeFLANN<Point> tree;
  tree.setInputCloud(tgt);
  const Eigen::Matrix3f R = T.linear().cast<float>();
  const Eigen::Vector3f t = T.translation().cast<float>();
  const double max_d2 = max_distance * max_distance;
  size_t finite = 0, inliers = 0;
  double sum = 0;
#pragma omp parallel for reduction(+ : finite, inliers, sum)
  for (long i = 0; i < static_cast<long>(source.size()); ++i) {
    const Point& p = source[static_cast<size_t>(i)];
    if (!is_finite(p)) continue;
    ++finite;
    Point q;
    q.getVector3fMap() = R * p.getVector3fMap() + t;
    std::vector<int> idx(1);
    std::vector<float> d2(1);
    if (tree.nearestKSearch(q, 1, idx, d2) == 1 && d2[0] <= max_d2) {
      ++inliers;
      sum += d2[0];
    }
  }
  fit.inliers = inliers;
  fit.fitness = finite ? static_cast<double>(inliers) / finite : 0;
  fit.inlier_rmse = inliers ? std::sqrt(sum / inliers) : 0;
  return fit;
}

}  // namespace reglab
