// The ICP strategy interface (issue 19.1): symmetric_icp, a refiner written on
// it, recovers known motions between neighbouring simulated views; every robust
// kernel lowers the error against no kernel with 30 % outlier points; and ICP
// from the identity on identical clouds, and `reglab reconstruct` on two
// identical frames, return the identity to rounding (issue 16, "Also").
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>

#include "reglab/metrics.hpp"
#include "reglab/support/robust_kernel.hpp"
#include "views.hpp"

using namespace reglab;

namespace {

const std::vector<std::string> kAllRefiners = {"icp_point_to_point", "icp_point_to_plane", "symmetric_icp"};

// The source with 30 % more points: copies of random source points moved 5res
// along (1, 1, 1) / sqrt(3), plus up to 0.5res at random on each axis (a ghost
// of the surface, as a moving object or a mixed-pixel fringe leaves, that every
// surface orientation sees: about 2.9res off an axis-aligned wall or floor),
// within the test's max_correspondence_distance of 8res, so they are paired.
Frame with_outliers(const Frame& f, unsigned seed) {
  auto c = std::make_shared<Cloud>(*f.cloud);
  std::mt19937 rng(seed);
  std::uniform_int_distribution<size_t> pick(0, f.cloud->size() - 1);
  std::uniform_real_distribution<float> u(-0.5f, 0.5f);
  const auto res = static_cast<float>(f.resolution);
  const float shift = 5 * res / std::sqrt(3.0f);
  const size_t n = count_finite(*f.cloud);
  for (size_t added = 0; added < 3 * n / 10;) {
    Point p = (*f.cloud)[pick(rng)];
    if (!is_finite(p)) continue;
    p.x += shift + res * u(rng);
    p.y += shift + res * u(rng);
    p.z += shift + res * u(rng);
    c->push_back(p);
    ++added;
  }
  c->width = static_cast<uint32_t>(c->size());
  c->height = 1;
  Frame out = f;
  out.cloud = c;
  return out;
}

double max_abs_from_identity(const Eigen::Isometry3d& T) {
  return (T.matrix() - Eigen::Matrix4d::Identity()).cwiseAbs().maxCoeff();
}

}  // namespace

TEST_CASE("symmetric_icp recovers the motion between neighbouring simulated views", "[icp][symmetric][partial]") {
  // 24 views: 15 degrees apart, about 75 % overlap; 12: 30 degrees, about 50 %; 8: 45 degrees, about 30 %
  const int views = GENERATE(24, 12, 8);
  const test::ViewPair& pair = test::kinect2_pair(views);
  const Eigen::Isometry3d start = test::near(pair.T_target_source, 0.5, Eigen::Vector3d(0.01, -0.01, 0.005));
  const RefineResult r = test::refiner("symmetric_icp")->refine(pair.source, pair.target, start);
  const RefineResult plane = test::refiner("icp_point_to_plane")->refine(pair.source, pair.target, start);
  // the tolerances of the paper refiners' test (test_icp.cpp), the RMSE falling
  test::check_recovers(r, pair, views,
                       "symmetric_icp (point-to-plane: " + std::to_string(plane.iterations) + " iterations)");
}

TEST_CASE("symmetric_icp from farther away: 3 degrees and 3.7 cm off on 15-degree neighbours", "[icp][symmetric][partial]") {
  const test::ViewPair& pair = test::kinect2_pair(24);
  const Eigen::Isometry3d start = test::near(pair.T_target_source, 3, Eigen::Vector3d(0.03, -0.02, 0.01));
  // 0.1 degrees and 5 mm
  test::check_recovers(test::refiner("symmetric_icp")->refine(pair.source, pair.target, start), pair, 24,
                       "symmetric_icp from 3 degrees", test::ViewTolerance().rmse_not_compared());
}

TEST_CASE("every robust kernel lowers the error against no kernel with 30 % outlier points", "[icp][kernel]") {
  const std::string name = GENERATE(from_range(kAllRefiners));
  const test::ViewPair& pair = test::kinect2_pair(24);
  const Frame source = with_outliers(pair.source, 11);
  // 0.2 degrees and 7.5 mm off; kernel_scale 2res: the inliers' residuals at
  // that start (sampling, up to 1res, and the start error, up to 0.5res at 3 m)
  // lie below it, the outliers' above
  const Eigen::Isometry3d start = test::near(pair.T_target_source, 0.2, Eigen::Vector3d(0.005, -0.005, 0.0025));
  auto error = [&](const std::string& kernel) {
    const RefineResult r = test::refiner(name, {{"robust_kernel", kernel},
                                                {"kernel_scale", "2res"},
                                                {"max_correspondence_distance", "8res"}})
                               ->refine(source, pair.target, start);
    return misalignment_rmse(*pair.source.cloud, r.T_target_source, pair.T_target_source);
  };
  const double none = error("none");
  for (const std::string& kernel : support::RobustKernel::names()) {
    if (kernel == "none") continue;
    const double e = error(kernel);
    INFO(name << ": misalignment RMSE " << e << " m with " << kernel << ", " << none << " m without a kernel");
    // stated margin: at least a tenth lower
    CHECK(e < 0.9 * none);
  }
}

TEST_CASE("robust kernels: weights as defined, 1 at zero residual", "[icp][kernel]") {
  const double k = 0.02;
  auto w = [&](const char* name, double r) { return support::RobustKernel(name, k).weight(r); };
  CHECK(w("none", 1.0) == 1.0);
  CHECK(w("huber", 0.01) == 1.0);
  CHECK(w("huber", -0.04) == Approx(0.5));
  CHECK(w("tukey", 0.01) == Approx(0.5625));  // (1 - 1/4)^2
  CHECK(w("tukey", 0.02) == 0.0);
  CHECK(w("cauchy", 0.02) == Approx(0.5));
  CHECK(w("geman_mcclure", 0.02) == Approx(0.25));
  CHECK(w("welsch", 0.02) == Approx(std::exp(-1.0)));
  for (const std::string& name : support::RobustKernel::names()) CHECK(support::RobustKernel(name, k).weight(0) == 1.0);
  CHECK_THROWS_AS(support::RobustKernel("bisquare", k), std::invalid_argument);
}

TEST_CASE("ICP from the identity on identical clouds returns the identity to rounding (1e-9)", "[icp][identity]") {
  const std::string name = GENERATE(from_range(kAllRefiners));
  const bool real = GENERATE(false, true);
  Frame f = real ? test::capture(1) : test::kinect2_pair(24).source;
  const RefineResult r = test::refiner(name)->refine(f, f, Eigen::Isometry3d::Identity());
  const double off = max_abs_from_identity(r.T_target_source);
  INFO(name << (real ? " on capture0001" : " on a simulated view") << ": largest |T - I| entry " << off
            << ", iterations " << r.iterations << ", reason '" << r.reason << "'");
  CHECK(r.converged);
  CHECK(off <= 1e-9);
  CHECK(r.fitness == 1.0);
  CHECK(r.inlier_rmse == 0.0);
}

TEST_CASE("reconstruct: two identical frames give the identity to rounding (1e-9)", "[icp][identity][reconstruct]") {
  const std::string dir = test::temp_dir("reconstruct_identical");
  const std::string frame = test::data_file("pcl-pairwise/capture0001.pcd");
  test::write_file(dir + "/data.yaml", "reglab: 1\ndata:\n  source: {files: {paths: ['" + frame + "', '" + frame + "']}}\n");
  const std::string pipeline = test::data_file("../pipelines/default.yaml");
  const auto r = test::run_cli({"reconstruct", pipeline, "--data", dir + "/data.yaml", "-o", dir + "/out"});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  std::ifstream in(dir + "/out/poses.json");
  const auto views = nlohmann::json::parse(in)["views"];
  REQUIRE(views.size() == 2);
  for (const char* key : {"T_world_frame", "T_world_frame_odometry"}) {
    double off = 0;
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < 4; ++j) off = std::max(off, std::abs(views[1][key][i][j].get<double>() - (i == j ? 1.0 : 0.0)));
    INFO(key << " of view 1: largest |T - I| entry " << off);
    CHECK(off <= 1e-9);
  }
}
