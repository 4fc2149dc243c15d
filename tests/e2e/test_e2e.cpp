// End to end: iss3d + fpfh + ransac + icp_point_to_plane recovers a 40 degree
// rotation about z plus 0.5 m translation on a generated scene and on a real
// Kinect capture (data/pcl-pairwise/capture0001.pcd).
// Tolerances: rotation error < 1 degree, translation error < 1 cm.
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "reglab/cloud.hpp"
#include "reglab/metrics.hpp"
#include "reglab/engine/pipeline.hpp"
#include "reglab/synthetic.hpp"
#include "test_support.hpp"

using namespace reglab;

namespace {
const std::string kPipeline = std::string(REGLAB_SOURCE_DIR) + "/pipelines/iss3d-fpfh-ransac-icp_plane.yaml";
const Eigen::Isometry3d kTruth = make_transform(40, Eigen::Vector3d::UnitZ(), {0.5, 0, 0});

void expect_recovered(const Eigen::Isometry3d& T) {
  const double rre = rotation_error_deg(T, kTruth), rte = translation_error_m(T, kTruth);
  INFO("rotation error " << rre << " deg, translation error " << rte << " m");
  CHECK(rre < 1.0);
  CHECK(rte < 0.01);
}
}  // namespace

TEST_CASE("generated scene: 40 deg about z + 0.5 m is recovered") {
  Registry registry = test::registry();
  const Pipeline pipeline(load_pipeline(kPipeline, registry), registry);
  auto scene = make_synthetic_scene({0.01, 0.001, 7});
  // the target is the scene seen after the motion: T_target_source = kTruth
  const Frame source = test::frame_of(scene, "scene");
  const Frame target = test::frame_of(transformed(*scene, kTruth), "moved");
  const PairResult r = pipeline.run(source, target);
  INFO(r.reason);
  CHECK(r.converged);
  CHECK(r.fitness > 0.8);
  CHECK(r.source_keypoints > 20);
  expect_recovered(r.T_target_source);
}

TEST_CASE("capture0001 through the CLI: 40 deg about z + 0.5 m is recovered") {
  const std::string data = test::data_file("pcl-pairwise/capture0001.pcd");
  const std::string dir = test::temp_dir("e2e_capture");
  save_cloud(dir + "/moved.pcd", *transformed(*load_cloud(data), kTruth));
  std::ofstream(dir + "/truth.txt") << kTruth.matrix() << "\n";
  const auto r = test::run_cli(
      {"run", kPipeline, "--source", data, "--target", dir + "/moved.pcd", "--truth", dir + "/truth.txt", "--json"});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  const auto j = nlohmann::json::parse(r.out);
  CHECK(j["converged"] == true);
  CHECK(j["rotation_error_deg"].get<double>() < 1.0);
  CHECK(j["translation_error_m"].get<double>() < 0.01);
  Eigen::Matrix4d m;
  for (int i = 0; i < 4; ++i)
    for (int k = 0; k < 4; ++k) m(i, k) = j["T_target_source"][i][k];
  expect_recovered(Eigen::Isometry3d(m));
}

TEST_CASE("the same seed gives the same result") {
  Registry registry = test::registry();
  const Pipeline pipeline(load_pipeline(kPipeline, registry), registry);
  auto scene = make_synthetic_scene({0.02, 0.001, 3});
  const Frame source = test::frame_of(scene, "scene");
  const Frame target = test::frame_of(transformed(*scene, make_transform(20, Eigen::Vector3d::UnitY(), {0.1, 0.2, 0})));
  const PairResult a = pipeline.run(source, target), b = pipeline.run(source, target);
  REQUIRE(a.align);
  REQUIRE(b.align);
  CHECK(a.align->T_target_source.matrix() == b.align->T_target_source.matrix());
  CHECK(a.T_target_source.matrix().isApprox(b.T_target_source.matrix(), 1e-9));
}
