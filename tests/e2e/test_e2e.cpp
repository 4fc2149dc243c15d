// End to end: iss3d + fpfh + ransac + icp_point_to_plane recovers a 40 degree
// rotation about z plus 0.5 m translation on a generated scene and on a real
// Kinect capture (data/pcl-pairwise/capture0001.pcd).
// Tolerances: rotation error < 1 degree, translation error < 1 cm.
#include <filesystem>
#include <fstream>
#include <sstream>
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

// DESIGN 9, free space: two neighbouring simulated Kinect V2 views of the room
// (15 deg apart), refined from the truth and from the truth slid 0.7 m sideways.
// ICP cannot pull the slide back (its pairs reach 3 res = 6 cm) and ends 0.72 m
// off with a fitness of 0.61, which the geometry checks accepted (verdict ok
// before the free-space check); the slide puts 19 % of the source's points in
// the room the target camera saw empty, so the verdict is failed. From the
// truth, under 1 % lands there and the verdict stays ok.
TEST_CASE("free space: a pose slid along the room's wall is failed, the true one is ok") {
  const std::string dir = test::temp_dir("e2e_free_space");
  // the first two poses of `reglab simulate --views 24` (a pan in place, 15 deg a view)
  test::write_file(dir + "/poses.txt",
                   "0 0.1 -0.2 1.4 0.541675220 -0.541675220 0.454519478 -0.454519478\n"
                   "1 0.1 -0.2 1.4 -0.607743918 0.466338310 -0.391304304 0.509957697\n");
  const auto sim = test::run_cli({"-q", "simulate", "--trajectory", "poses", "--poses", dir + "/poses.txt", "-o",
                                  dir + "/sim"});
  INFO(sim.err);
  REQUIRE(sim.exit_code == 0);
  test::write_file(dir + "/refine.yaml", R"(reglab: 1
name: refine-only
preprocess:
  - range_crop: {min: 0.3, max: 4.5}
  - voxel_grid: {leaf: 2cm}
  - normals: {radius: 3res}
refiner: {icp_point_to_plane: {max_correspondence_distance: 3res, max_iterations: 30}}
)");
  const auto pose = [](const std::string& tum) {
    std::istringstream in(tum);
    double t, x, y, z, qx, qy, qz, qw;
    in >> t >> x >> y >> z >> qx >> qy >> qz >> qw;
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = Eigen::Quaterniond(qw, qx, qy, qz).normalized().toRotationMatrix();
    T.translation() = Eigen::Vector3d(x, y, z);
    return T;
  };
  const Eigen::Isometry3d truth =
      pose("0 0.1 -0.2 1.4 0.541675220 -0.541675220 0.454519478 -0.454519478").inverse() *
      pose("1 0.1 -0.2 1.4 -0.607743918 0.466338310 -0.391304304 0.509957697");
  const Eigen::Isometry3d slid = Eigen::Translation3d(0.7, 0, 0) * truth;
  std::ofstream(dir + "/truth.txt") << truth.matrix() << "\n";
  std::ofstream(dir + "/slid.txt") << slid.matrix() << "\n";
  const auto run = [&](const std::string& init) {
    const auto r = test::run_cli({"run", dir + "/refine.yaml", "--source", dir + "/sim/cloud/000001.pcd", "--target",
                                  dir + "/sim/cloud/000000.pcd", "--init", dir + "/" + init, "--truth",
                                  dir + "/truth.txt", "--json"});
    INFO(r.err);
    return std::make_pair(r.exit_code, nlohmann::json::parse(r.out));
  };
  const auto [right_code, right] = run("truth.txt");
  CHECK(right_code == 0);
  CHECK(right["verdict"] == "ok");
  CHECK(right["translation_error_m"].get<double>() < 0.01);
  CHECK(right["free_space_violation"].get<double>() < 0.01);
  const auto [wrong_code, wrong] = run("slid.txt");
  CHECK(wrong_code == 1);
  CHECK(wrong["verdict"] == "failed");
  CHECK(wrong["translation_error_m"].get<double>() > 0.5);  // ICP stayed on the slide
  CHECK(wrong["fitness"].get<double>() > 0.5);              // and the overlap looks good
  CHECK(wrong["free_space_violation"].get<double>() > 0.1);
  CHECK(wrong["reason"].get<std::string>().find("saw empty space there") != std::string::npos);
}
