#pragma once
// Metric definitions of DESIGN section 6. Units: degrees and metres.
#include <utility>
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

// ---- Ground-truth metrics of DESIGN section 6 -------------------------------
// Transforms are T_target_source (they map source coordinates into the target frame).

// Misalignment over the finite source points: e_i = ||T_est p_i - T_gt p_i||,
// MSE = mean(e_i^2), RMSE = sqrt(MSE). Both 0 (and points 0) without a finite point.
struct Misalignment {
  double rmse = 0;
  double mse = 0;
  size_t points = 0;
};
Misalignment misalignment(const Cloud& source, const Eigen::Isometry3d& T_est, const Eigen::Isometry3d& T_gt);
double misalignment_rmse(const Cloud& source, const Eigen::Isometry3d& T_est, const Eigen::Isometry3d& T_gt);
double misalignment_mse(const Cloud& source, const Eigen::Isometry3d& T_est, const Eigen::Isometry3d& T_gt);

// Matching success rate: correct / all correspondences, where (i, j) is correct when
// ||T_gt p_i - q_j|| <= tau, p_i the source key point position, q_j the target one.
// 0 when there are no correspondences. An index outside the key points throws InputError.
struct SuccessRate {
  double rate = 0;
  size_t correct = 0, total = 0;
};
SuccessRate correspondence_success(const std::vector<Correspondence>& correspondences,
                                   const std::vector<Eigen::Vector3f>& source_positions,
                                   const std::vector<Eigen::Vector3f>& target_positions,
                                   const Eigen::Isometry3d& T_gt, double tau);
double correspondence_success_rate(const std::vector<Correspondence>& correspondences, const Keypoints& source,
                                   const Keypoints& target, const Eigen::Isometry3d& T_gt, double tau);

// Detector repeatability (Tombari et al. 2013), |RK| / |K| in [0, 1]:
// the fraction of source key points k for which the nearest of T_gt^-1(K_tgt) lies
// within eps (equivalently ||T_gt k - nearest target key point|| <= eps).
// With an overlap restriction, K is only the source key points inside the overlap:
// those whose transformed position T_gt k has a point of `overlap_target` within
// `overlap_distance`. 0 when K is empty.
struct Repeatability {
  double value = 0;
  size_t repeatable = 0;  // |RK|
  size_t considered = 0;  // |K| (after the overlap restriction)
};
struct OverlapRestriction {
  const Cloud* target = nullptr;  // the target frame's cloud; nullptr = no restriction
  double distance = 0;            // metres; typically the voxel leaf or 2 x resolution
};
Repeatability repeatability(const std::vector<Eigen::Vector3f>& source_keypoints,
                            const std::vector<Eigen::Vector3f>& target_keypoints,
                            const Eigen::Isometry3d& T_gt, double eps, const OverlapRestriction& overlap = {});
double repeatability(const Keypoints& source, const Keypoints& target, const Eigen::Isometry3d& T_gt, double eps,
                     const OverlapRestriction& overlap = {});

// Repeatability at eps_i = max_eps * i / steps for i = 0..steps (steps + 1 points,
// the paper's curve is max_eps = 3 cm, steps = 30). Pairs are (eps in metres, value).
std::vector<std::pair<double, double>> repeatability_curve(const std::vector<Eigen::Vector3f>& source_keypoints,
                                                           const std::vector<Eigen::Vector3f>& target_keypoints,
                                                           const Eigen::Isometry3d& T_gt, double max_eps = 0.03,
                                                           int steps = 30, const OverlapRestriction& overlap = {});

// Registration recall (3DMatch protocol): the fraction of (T_est, T_gt) pairs with
// RRE < max_rre_deg and RTE < max_rte_m (registration_success). 0 for no pairs.
struct PosePair {
  Eigen::Isometry3d T_est = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d T_gt = Eigen::Isometry3d::Identity();
};
double registration_recall(const std::vector<PosePair>& pairs, double max_rre_deg = 15, double max_rte_m = 0.3);

}  // namespace reglab
