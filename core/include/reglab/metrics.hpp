#pragma once
// Metric definitions of DESIGN section 6. Units: degrees and metres.
#include <vector>

#include "reglab/types.hpp"

namespace reglab {

// Angle of R_gt^T R_est, in degrees, in [0, 180].
double rotation_error_deg(const Eigen::Isometry3d& T_est, const Eigen::Isometry3d& T_gt);
// ||t_est - t_gt|| in metres.
double translation_error_m(const Eigen::Isometry3d& T_est, const Eigen::Isometry3d& T_gt);
// 3DMatch protocol: RRE < 15 deg and RTE < 0.3 m.
bool registration_success(const Eigen::Isometry3d& T_est, const Eigen::Isometry3d& T_gt, double max_rre_deg = 15,
                          double max_rte_m = 0.3);

struct Fit {
  double fitness = 0;      // fraction of finite source points with a target point within max_distance
  double inlier_rmse = 0;  // RMSE over those pairs (0 when there are none)
  size_t inliers = 0;
};
// Open3D's evaluate_registration: how well T_target_source puts source on target.
Fit evaluate_fit(const Cloud& source, const Cloud& target, const Eigen::Isometry3d& T_target_source,
                 double max_distance);

}  // namespace reglab
