// icp_point_to_point (the shared ICP loop, plugins/common, with the closed-form SVD estimate) on the generated scene:
// recovers a small offset, records a non-increasing RMSE per iteration, and fails
// cleanly on degenerate input.
#include <cmath>

#include "reglab/cloud.hpp"
#include "reglab/metrics.hpp"
#include "reglab/synthetic.hpp"
#include "test_support.hpp"

using namespace reglab;

namespace {

std::shared_ptr<Refiner> icp(const std::map<std::string, std::string>& values = {}) {
  const auto& info = *test::registry().require(Kind::Refiner, "icp_point_to_point").info;
  return test::registry().create<Refiner>("icp_point_to_point", info.params.with(values));
}

// A rotation about the vertical axis through the scene's middle, then a translation.
Eigen::Isometry3d offset(double deg, const Eigen::Vector3d& t) {
  const Eigen::Vector3d c(1.0, 1.0, 0.4);
  Eigen::Isometry3d to_c = Eigen::Isometry3d::Identity(), from_c = Eigen::Isometry3d::Identity();
  to_c.translation() = c;
  from_c.translation() = -c;
  Eigen::Isometry3d T = to_c * make_transform(deg, Eigen::Vector3d::UnitZ(), Eigen::Vector3d::Zero()) * from_c;
  T.pretranslate(t);
  return T;
}

Frame scene(double noise = 0, uint64_t seed = 1, double spacing = 0.02) {
  SyntheticSceneOptions o;
  o.spacing = spacing;
  o.noise = noise;
  o.seed = seed;
  return test::frame_of(make_synthetic_scene(o), "scene");
}

}  // namespace

TEST_CASE("icp_point_to_point recovers a 5 degree / 5 cm offset", "[icp_point_to_point]") {
  const bool reciprocal = GENERATE(false, true);
  INFO("use_reciprocal_correspondences " << reciprocal);
  // Independent noise (1 mm) and a different sample spacing on each side: the generated
  // surfaces are sampled on regular grids, and two grids of the same spacing make
  // whole-cell shifts false minima of point-to-point ICP.
  const Frame src = scene(0.001, 1, 0.03);
  const Eigen::Isometry3d T_gt = offset(5, Eigen::Vector3d(0.05, 0, 0));
  const Frame tgt = test::frame_of(transformed(*scene(0.001, 2, 0.023).cloud, T_gt), "moved");
  // Defaults otherwise: max_correspondence_distance 3res (9 cm here), 50 iterations.
  const RefineResult r = icp({{"use_reciprocal_correspondences", reciprocal ? "true" : "false"}})
                             ->refine(src, tgt, Eigen::Isometry3d::Identity());
  INFO("reason: " << r.reason << ", iterations " << r.iterations);
  CHECK(r.converged);
  // Stated tolerances: 0.5 degrees and 5 mm.
  CHECK(rotation_error_deg(r.T_target_source, T_gt) < 0.5);
  CHECK(translation_error_m(r.T_target_source, T_gt) < 0.005);
  CHECK(r.fitness > 0.95);
  CHECK(r.inlier_rmse < 0.01);
  REQUIRE(r.rmse_per_iteration.size() == static_cast<size_t>(r.iterations));
  REQUIRE(r.iterations >= 2);
  // Non-increasing within noise: no step may grow the RMSE by more than 2% (+0.1 mm).
  for (size_t i = 1; i < r.rmse_per_iteration.size(); ++i) {
    INFO("iteration " << i << ": " << r.rmse_per_iteration[i - 1] << " -> " << r.rmse_per_iteration[i]);
    CHECK(r.rmse_per_iteration[i] <= 1.02 * r.rmse_per_iteration[i - 1] + 1e-4);
  }
  CHECK(r.rmse_per_iteration.back() < r.rmse_per_iteration.front());
  for (double e : r.rmse_per_iteration) REQUIRE(std::isfinite(e));
}

TEST_CASE("icp_point_to_point starting from the truth stays there", "[icp_point_to_point]") {
  const Frame src = scene();
  const Eigen::Isometry3d T_gt = offset(40, Eigen::Vector3d(1.5, 0, 0));
  const Frame tgt = test::frame_of(transformed(*src.cloud, T_gt), "moved");
  const RefineResult r = icp()->refine(src, tgt, T_gt);
  CHECK(r.converged);
  CHECK(rotation_error_deg(r.T_target_source, T_gt) < 0.01);
  CHECK(translation_error_m(r.T_target_source, T_gt) < 1e-4);
  CHECK(r.fitness == Approx(1.0).margin(1e-6));
  CHECK(r.inlier_rmse < 1e-4);
}

TEST_CASE("icp_point_to_point fails cleanly on degenerate input", "[icp_point_to_point]") {
  const Frame src = scene();
  SECTION("the target is far away: no correspondences") {
    const Eigen::Isometry3d far = make_transform(0, Eigen::Vector3d::UnitZ(), Eigen::Vector3d(50, 0, 0));
    const Frame tgt = test::frame_of(transformed(*src.cloud, far), "far");
    const RefineResult r = icp()->refine(src, tgt, Eigen::Isometry3d::Identity());
    CHECK_FALSE(r.converged);
    CHECK_THAT(r.reason, Catch::Contains("correspondences"));
    CHECK(r.T_target_source.matrix().allFinite());
    CHECK(r.fitness == 0);
  }
  SECTION("two points") {
    auto c = std::make_shared<Cloud>();
    for (int i = 0; i < 2; ++i) {
      Point p;
      p.x = static_cast<float>(i), p.y = 0, p.z = 1;
      c->push_back(p);
    }
    const RefineResult r = icp()->refine(test::frame_of(c, "two"), src, Eigen::Isometry3d::Identity());
    CHECK_FALSE(r.converged);
    CHECK_FALSE(r.reason.empty());
    CHECK(r.T_target_source.matrix().isApprox(Eigen::Matrix4d::Identity()));
  }
  SECTION("all points on one line") {
    auto c = std::make_shared<Cloud>();
    for (int i = 0; i < 100; ++i) {
      Point p;
      p.x = 0.01f * static_cast<float>(i), p.y = 0, p.z = 1;
      c->push_back(p);
    }
    const Frame line = test::frame_of(c, "line");
    const RefineResult r = icp({{"max_correspondence_distance", "0.1"}})->refine(line, line, Eigen::Isometry3d::Identity());
    // A line leaves the rotation about itself undetermined: whatever the answer, it is finite.
    CHECK(r.T_target_source.matrix().allFinite());
    for (double e : r.rmse_per_iteration) CHECK(std::isfinite(e));
  }
}
