#pragma once
// Trajectory metrics against ground truth (TUM benchmark definitions): cumulative
// error per view (DESIGN 6), ATE, RPE and the final drift.
#include <Eigen/Geometry>
#include <optional>
#include <vector>

namespace reglab {

// est[k] and gt[k] are T_world_frame of view k. Before comparing, the estimate is
// aligned on the first pose (est'_k = gt_0 est_0^-1 est_k), the standard alignment
// for odometry that starts at a known pose.
struct TrajectoryMetrics {
  std::vector<double> cumulative_error_m;    // ||t(est'_k) - t(gt_k)||, view k relative to view 0 (DESIGN 6)
  std::vector<double> rotation_error_deg;    // angle of R(gt_k)^T R(est'_k) per view
  double ate_rmse_m = 0, ate_mean_m = 0, ate_max_m = 0;  // TUM ATE over the translations
  int rpe_delta = 1;                                     // frames between the compared pairs
  double rpe_translation_rmse_m = 0, rpe_translation_mean_m = 0;
  double rpe_rotation_rmse_deg = 0, rpe_rotation_mean_deg = 0;
  double final_drift_m = 0, final_rotation_drift_deg = 0;  // the last view's errors
};
// Throws InputError when the two lists differ in length or are empty.
TrajectoryMetrics trajectory_metrics(const std::vector<Eigen::Isometry3d>& est,
                                     const std::vector<Eigen::Isometry3d>& gt, int rpe_delta = 1);

struct ViewRecord;  // reglab/engine/sequence/result.hpp

// A sequence's views against their ground truth: the odometry alone and the poses
// after the pose graph. Both empty, with a warning when only some views have a
// ground-truth pose, unless every view has one.
struct SequenceMetrics {
  std::optional<TrajectoryMetrics> odometry, poses;
};
SequenceMetrics sequence_metrics(const std::vector<ViewRecord>& views);

}  // namespace reglab
