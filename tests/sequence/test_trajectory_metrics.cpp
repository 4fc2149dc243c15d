// Trajectory metrics against hand-computed trajectories (TUM ATE / RPE definitions,
// alignment on the first pose, cumulative error of DESIGN 6).
#include <cmath>

#include "reglab/errors.hpp"
#include "reglab/engine/sequence.hpp"
#include "reglab/synthetic.hpp"
#include "test_support.hpp"

using namespace reglab;

namespace {
Eigen::Isometry3d at(double x, double y, double z, double yaw_deg = 0) {
  return make_transform(yaw_deg, Eigen::Vector3d::UnitZ(), {x, y, z});
}
}  // namespace

TEST_CASE("ATE, RPE and drift of a trajectory drifting sideways by 10 cm per step") {
  // ground truth: 1 m steps along x; estimate: each step also 10 cm along y
  const std::vector<Eigen::Isometry3d> gt = {at(0, 0, 0), at(1, 0, 0), at(2, 0, 0), at(3, 0, 0)};
  const std::vector<Eigen::Isometry3d> est = {at(0, 0, 0), at(1, 0.1, 0), at(2, 0.2, 0), at(3, 0.3, 0)};
  const TrajectoryMetrics m = trajectory_metrics(est, gt);
  REQUIRE(m.cumulative_error_m.size() == 4);
  CHECK(m.cumulative_error_m[0] == Approx(0).margin(1e-12));
  CHECK(m.cumulative_error_m[1] == Approx(0.1));
  CHECK(m.cumulative_error_m[2] == Approx(0.2));
  CHECK(m.cumulative_error_m[3] == Approx(0.3));
  CHECK(m.ate_rmse_m == Approx(std::sqrt((0.01 + 0.04 + 0.09) / 4)));  // 0.187083
  CHECK(m.ate_mean_m == Approx(0.15));
  CHECK(m.ate_max_m == Approx(0.3));
  CHECK(m.rpe_translation_rmse_m == Approx(0.1));  // every step is off by (0, 0.1, 0)
  CHECK(m.rpe_rotation_rmse_deg == Approx(0).margin(1e-9));
  CHECK(m.final_drift_m == Approx(0.3));
  // RPE over 2 frames: the pairs (0,2), (1,3) are each off by 0.2 m
  CHECK(trajectory_metrics(est, gt, 2).rpe_translation_rmse_m == Approx(0.2));
}

TEST_CASE("the estimate is aligned on the first pose: a rigidly moved copy has zero error") {
  const std::vector<Eigen::Isometry3d> gt = {at(0, 0, 0), at(1, 0, 0, 30), at(1, 1, 0.5, 60)};
  const Eigen::Isometry3d A = make_transform(40, Eigen::Vector3d(1, 2, 3).normalized(), {5, -2, 1});
  std::vector<Eigen::Isometry3d> est;
  for (const auto& T : gt) est.push_back(A * T);
  const TrajectoryMetrics m = trajectory_metrics(est, gt);
  CHECK(m.ate_rmse_m == Approx(0).margin(1e-9));
  CHECK(m.rpe_translation_rmse_m == Approx(0).margin(1e-9));
  CHECK(m.rpe_rotation_rmse_deg == Approx(0).margin(1e-6));
  CHECK(m.final_rotation_drift_deg == Approx(0).margin(1e-6));
}

TEST_CASE("a pan turning 11 degrees per view instead of 10 accumulates one degree per view") {
  // in place: positions never differ, rotations drift 0, 1, 2, 3 degrees
  std::vector<Eigen::Isometry3d> gt, est;
  for (int k = 0; k < 4; ++k) {
    gt.push_back(at(0.5, 0.5, 1.4, 10.0 * k));
    est.push_back(at(0.5, 0.5, 1.4, 11.0 * k));
  }
  const TrajectoryMetrics m = trajectory_metrics(est, gt);
  CHECK(m.ate_rmse_m == Approx(0).margin(1e-12));
  CHECK(m.rotation_error_deg[2] == Approx(2));
  CHECK(m.final_rotation_drift_deg == Approx(3));
  CHECK(m.rpe_rotation_rmse_deg == Approx(1));
  CHECK(m.rpe_rotation_mean_deg == Approx(1));
  // a camera 1 m in front of the turn centre: the 1-degree relative rotation error
  // moves the next camera by 2 sin(0.5 deg) m, and every step does it again
  std::vector<Eigen::Isometry3d> gt2, est2;
  const Eigen::Isometry3d arm = at(1, 0, 0);
  for (int k = 0; k < 3; ++k) {
    gt2.push_back(at(0, 0, 0, 10.0 * k) * arm);
    est2.push_back(at(0, 0, 0, 11.0 * k) * arm);
  }
  const TrajectoryMetrics m2 = trajectory_metrics(est2, gt2);
  CHECK(m2.cumulative_error_m[1] == Approx(2 * std::sin(0.5 * M_PI / 180)));
  CHECK(m2.cumulative_error_m[2] == Approx(2 * std::sin(1.0 * M_PI / 180)));
  CHECK(m2.rpe_translation_rmse_m == Approx(2 * std::sin(0.5 * M_PI / 180)));
}

TEST_CASE("trajectory metrics refuse mismatched or empty trajectories") {
  const std::vector<Eigen::Isometry3d> two = {at(0, 0, 0), at(1, 0, 0)}, three = {at(0, 0, 0), at(1, 0, 0), at(2, 0, 0)};
  CHECK_THROWS_AS(trajectory_metrics(two, three), InputError);
  CHECK_THROWS_AS(trajectory_metrics({}, {}), InputError);
  CHECK_THROWS_AS(trajectory_metrics(two, two, 0), InputError);
}
