// Generalized ICP (plugins/refiners/gicp): recovers known motions between
// neighbouring simulated views and consecutive real captures, identical clouds
// give the identity, the thread count changes nothing, bad parameters are
// InputErrors with the file's line and column.
#include <limits>

#include "beyond_support.hpp"

using namespace reglab;

TEST_CASE("gicp recovers the motion between neighbouring simulated views", "[gicp][partial]") {
  // 24 views: 15 degrees apart, about 75 % overlap; 12: 30 degrees, about 50 %; 8: 45 degrees, about 30 %
  const int views = GENERATE(24, 12, 8);
  // covariances from the views' normals (auto, the default) and from 20 neighbours
  const std::string from = GENERATE(as<std::string>(), "auto", "neighbours");
  const test::ViewPair& pair = test::kinect2_pair(views);
  const Eigen::Isometry3d start = test::near(pair.T_target_source, 0.5, Eigen::Vector3d(0.01, -0.01, 0.005));
  // the paper refiners' tolerances (test_icp.cpp), the RMSE falling
  test::check_recovers(test::refiner("gicp", {{"covariance_from", from}})->refine(pair.source, pair.target, start),
                       pair, views, "gicp, covariance_from " + from);
}

TEST_CASE("gicp: points without a normal take their covariance from their neighbours", "[gicp][covariance]") {
  // auto on frames without normals is neighbours, to the bit (the degeneracy
  // check off: it would estimate the target's normals)
  const test::ViewPair& p = test::kinect2_pair(12);
  auto bare = [](const Frame& f) {
    auto c = std::make_shared<Cloud>(*f.cloud);
    for (auto& q : *c) q.normal_x = q.normal_y = q.normal_z = std::numeric_limits<float>::quiet_NaN();
    Frame out = f;
    out.cloud = c;
    return out;
  };
  const Frame s = bare(p.source), t = bare(p.target);
  const Eigen::Isometry3d start = test::near(p.T_target_source, 0.5, Eigen::Vector3d(0.01, -0.01, 0.005));
  auto run = [&](const char* from) {
    return test::refiner("gicp", {{"covariance_from", from}, {"degeneracy_threshold", "0"}})->refine(s, t, start);
  };
  const RefineResult a = run("auto"), b = run("neighbours");
  REQUIRE(a.iterations > 2);
  CHECK(a.T_target_source.matrix() == b.T_target_source.matrix());
  CHECK(a.rmse_per_iteration == b.rmse_per_iteration);
  // and the normals are what auto reads: with them the answer differs (in the
  // last bits at least: another neighbourhood), and is as right
  const RefineResult n = test::refiner("gicp", {{"degeneracy_threshold", "0"}})->refine(p.source, p.target, start);
  CHECK(n.T_target_source.matrix() != a.T_target_source.matrix());
  CHECK(translation_error_m(n.T_target_source, p.T_target_source) < 0.005);
}

TEST_CASE("gicp from farther away: 3 degrees and 3.7 cm off on 15-degree neighbours", "[gicp][partial]") {
  const test::ViewPair& pair = test::kinect2_pair(24);
  const Eigen::Isometry3d start = test::near(pair.T_target_source, 3, Eigen::Vector3d(0.03, -0.02, 0.01));
  // 0.1 degrees and 5 mm
  test::check_recovers(test::refiner("gicp")->refine(pair.source, pair.target, start), pair, 24, "gicp from 3 degrees",
                       test::ViewTolerance().rmse_not_compared());
}

TEST_CASE("gicp on identical clouds from the identity returns the identity to rounding (1e-9)", "[gicp][identity]") {
  const Frame& f = test::kinect2_pair(24).source;
  const RefineResult r = test::refiner("gicp")->refine(f, f, Eigen::Isometry3d::Identity());
  INFO("iterations " << r.iterations << ", reason '" << r.reason << "'");
  CHECK(r.converged);
  CHECK((r.T_target_source.matrix() - Eigen::Matrix4d::Identity()).cwiseAbs().maxCoeff() <= 1e-9);
  CHECK(r.fitness == 1.0);
}

TEST_CASE("gicp: 1 and 2 threads give bit-identical results", "[gicp][determinism]") {
  const std::string kernel = GENERATE(as<std::string>(), "none", "huber");
  const test::ViewPair& p = test::kinect2_pair(12);
  const Eigen::Isometry3d start = test::near(p.T_target_source, 3, Eigen::Vector3d(0.03, -0.02, 0.01));
  auto run = [&](const char* threads) {
    return test::refiner("gicp", {{"robust_kernel", kernel}, {"threads", threads}})->refine(p.source, p.target, start);
  };
  const RefineResult a = run("1"), b = run("2");
  INFO("robust_kernel " << kernel << ": " << a.iterations << " iterations");
  REQUIRE(a.iterations > 2);
  CHECK(a.iterations == b.iterations);
  CHECK(a.rmse_per_iteration == b.rmse_per_iteration);
  CHECK(a.T_target_source.matrix() == b.T_target_source.matrix());
  CHECK(a.information == b.information);
  CHECK(a.fitness == b.fitness);
}

TEST_CASE("gicp: bad parameters are InputErrors, in a pipeline with file:line:column", "[gicp][params]") {
  const auto& table = test::registry().require(Kind::Refiner, "gicp").info->params;
  CHECK_THROWS_AS(table.with({{"covariance_neighbours", "2"}}), InputError);
  CHECK_THROWS_AS(table.with({{"covariance_neighbours", "many"}}), InputError);
  CHECK_THROWS_AS(table.with({{"covariance_epsilon", "0"}}), InputError);
  CHECK_THROWS_AS(table.with({{"covariance_neighbors", "20"}}), InputError);
  // the shared table is there, with its kernels
  CHECK_NOTHROW(table.with({{"robust_kernel", "tukey"}, {"kernel_scale", "2res"}}));
  CHECK_THROWS_AS(table.with({{"robust_kernel", "bisquare"}}), InputError);
  const auto r = test::validate_refiner("gicp", "gicp: {covariance_neighbours: 2}");
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Catch::Contains("p.yaml:3:33"));
  CHECK_THAT(r.err, Catch::Contains("out of range"));
  const auto typo = test::validate_refiner("gicp_typo", "gicp: {covariance_neighbors: 20}");
  CHECK(typo.exit_code == 2);
  CHECK_THAT(typo.err, Catch::Contains("did you mean 'covariance_neighbours'"));
}
