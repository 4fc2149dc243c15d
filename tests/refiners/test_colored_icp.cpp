// Coloured ICP (plugins/refiners/colored_icp): recovers known motions between
// neighbouring simulated views (their surfaces are coloured), beats
// point-to-plane on a textured flat wall sliding sideways (geometry cannot see
// the slide, the colour can, and the degeneracy check says so), refuses clouds
// without colour, gives the same result for any thread count, and bad
// parameters are InputErrors with the file's line and column.
#include "beyond_support.hpp"

using namespace reglab;

TEST_CASE("colored_icp recovers the motion between neighbouring simulated views", "[colored_icp][partial]") {
  const int views = GENERATE(24, 12, 8);
  const std::string scales = GENERATE(as<std::string>(), "1", "3");
  const test::ViewPair& pair = test::kinect2_pair(views);
  const Eigen::Isometry3d start = test::near(pair.T_target_source, 0.5, Eigen::Vector3d(0.01, -0.01, 0.005));
  const RefineResult r = test::refiner("colored_icp", {{"scales", scales}})->refine(pair.source, pair.target, start);
  // the paper refiners' tolerances (test_icp.cpp), but 1 cm at 30 % overlap
  // (measured 5.5 mm, point-to-plane 2.8 mm: the simulated room's colours are
  // flat per surface, so the photometric term pulls at colour edges, where the
  // linear model of the target's colour fails, and a third of the pairs sit near
  // the overlap's border); the RMSE is not compared (the coarse scales' come first)
  test::check_recovers(r, pair, views, "colored_icp, scales " + scales,
                       test::ViewTolerance().rte_at_30(0.01).rmse_not_compared());
}

TEST_CASE("colored_icp: no colour gradient from fewer than three neighbours", "[colored_icp][gradient]") {
  // Open3D's rule: a target point's colour gradient needs four points within
  // twice max_correspondence_distance, itself counted. Two neighbours fit a
  // gradient exactly, and a point at a depth edge with two neighbours a few
  // millimetres off in another colour got one of 500-1600 per metre that
  // outweighed the rest of the photometric term: on bench/beyond_refiners.py's
  // room views 1 -> 0 coloured ICP ended 23 mm off where Open3D's ended 0.7 mm
  // off (with the rule: 0.66 mm, both). Here: the textured wall and 30 isolated
  // triangles 15 cm in front of it, 3 mm a side, black, white and grey corners
  // (a two-neighbour gradient of about 330 per metre); the wall with them
  // registered onto itself. The photometric rows of the information matrix are
  // the gradients' (add_constraint_rows): the triangles must add only their
  // geometric unit rows (one per pair and axis), not (1 - lambda) / lambda |d|^2
  // per pair (about 3500 each).
  const Cloud::Ptr wall = test::textured_wall(2.0, 1.5, 0, 0, 1);
  auto with_triangles = std::make_shared<Cloud>(*wall);
  int corners = 0;
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j < 5; ++j)
      for (int c = 0; c < 3; ++c) {
        Point p;
        p.x = static_cast<float>(0.15 + 0.3 * i + (c == 1 ? 0.003 : 0.0));
        p.y = static_cast<float>(0.15 + 0.3 * j + (c == 2 ? 0.003 : 0.0));
        p.z = 1.85f;
        p.normal_x = 0, p.normal_y = 0, p.normal_z = -1;
        p.r = p.g = p.b = static_cast<uint8_t>(c == 0 ? 0 : c == 1 ? 255 : 128);
        with_triangles->push_back(p);
        ++corners;
      }
  with_triangles->width = static_cast<uint32_t>(with_triangles->size());
  const auto icp = test::refiner("colored_icp", {{"scales", "1"}, {"max_correspondence_distance", "2cm"}});
  const Frame a = test::frame_of(wall, "wall"), b = test::frame_of(with_triangles, "wall and triangles");
  const RefineResult plain = icp->refine(a, a, Eigen::Isometry3d::Identity());
  const RefineResult both = icp->refine(b, b, Eigen::Isometry3d::Identity());
  INFO("information (tx, ty): wall " << plain.information(3, 3) << ", " << plain.information(4, 4)
                                     << "; with the triangles " << both.information(3, 3) << ", "
                                     << both.information(4, 4) << "; pairs " << plain.correspondences << " and "
                                     << both.correspondences);
  REQUIRE(both.correspondences == plain.correspondences + static_cast<size_t>(corners));
  // in-plane translation: the triangles' geometric unit rows and nothing more
  // (tolerance 1 per corner; the gradients of two neighbours would add ~1e5)
  CHECK(both.information(3, 3) < plain.information(3, 3) + 2.0 * corners);
  CHECK(both.information(4, 4) < plain.information(4, 4) + 2.0 * corners);
  CHECK(both.information(3, 3) >= plain.information(3, 3) + 0.5 * corners);
}

TEST_CASE("colored_icp coarse to fine from 3 degrees and 3.7 cm off", "[colored_icp][partial]") {
  const test::ViewPair& pair = test::kinect2_pair(24);
  const Eigen::Isometry3d start = test::near(pair.T_target_source, 3, Eigen::Vector3d(0.03, -0.02, 0.01));
  // 0.1 degrees and 5 mm
  test::check_recovers(test::refiner("colored_icp")->refine(pair.source, pair.target, start), pair, 24,
                       "colored_icp from 3 degrees", test::ViewTolerance().rmse_not_compared());
}

TEST_CASE("colored_icp beats point-to-plane on a textured flat wall sliding sideways", "[colored_icp][wall]") {
  // 2 x 1.5 m of wall, the source slid 4 cm and -3 cm within it (less than a
  // quarter of the texture's periods, 40 and 30 cm): point-to-plane pairs see a
  // plane on a plane and cannot tell where along it; the photometric term can
  const Eigen::Vector3d slide(0.04, -0.03, 0);
  const Frame target = test::frame_of(test::textured_wall(2.0, 1.5, 0, 0, 1), "wall");
  const Frame source = test::frame_of(test::textured_wall(1.8, 1.3, slide.x(), slide.y(), 2), "wall slid");
  Eigen::Isometry3d truth = Eigen::Isometry3d::Identity();
  truth.translation() = slide;
  const RefineResult colour = test::refiner("colored_icp")->refine(source, target, Eigen::Isometry3d::Identity());
  const RefineResult plane = test::refiner("icp_point_to_plane")->refine(source, target, Eigen::Isometry3d::Identity());
  const double e_colour = translation_error_m(colour.T_target_source, truth);
  const double e_plane = translation_error_m(plane.T_target_source, truth);
  INFO("translation error: colored_icp " << e_colour << " m (" << colour.iterations << " iterations, degeneracy ratio "
                                         << colour.degeneracy_ratio << ", reason '" << colour.reason
                                         << "'), point-to-plane " << e_plane << " m (degeneracy ratio "
                                         << plane.degeneracy_ratio << ", reason '" << plane.reason << "')");
  // point-to-plane stays where it started along the wall (5 cm off) and says
  // the slide is not constrained; coloured ICP recovers it to 2 mm
  CHECK(e_plane > 0.045);
  CHECK(e_colour < 0.002);
  CHECK(e_plane - e_colour > 0.04);
  CHECK_FALSE(plane.converged);
  CHECK(plane.degenerate);
  // the verdict (DESIGN 9): point-to-plane's result stands with the slide named
  // as hardly constrained (weak), coloured ICP's is ok
  CHECK(plane.verdict == Verdict::weak);
  CHECK(plane.weak_motions >= 1);
  CHECK_THAT(plane.weakest_motion_words, Catch::StartsWith("translation along"));
  // the photometric rows are in the information matrix and the degeneracy check:
  // the textured wall is not degenerate for coloured ICP
  CHECK(colour.converged);
  CHECK(colour.verdict == Verdict::ok);
  CHECK_FALSE(colour.degenerate);
  CHECK(colour.degeneracy_ratio > 1e-2);
  // Open3D's point information already holds a unit row per axis and pair; the
  // photometric rows add a tenth at least along the slide (measured: a fifth)
  CHECK(colour.information(3, 3) > 1.1 * plane.information(3, 3));
  CHECK(colour.information(4, 4) > 1.1 * plane.information(4, 4));
}

TEST_CASE("reglab run on the textured wall: ok with colored_icp, weak with point-to-plane", "[colored_icp][wall][cli]") {
  // the same wall pair as above, through the CLI: the verdict a user's script
  // sees (JSON verdict and exit code; --strict makes weak exit 1)
  const std::string dir = test::temp_dir("colored_icp_wall_cli");
  save_cloud(dir + "/target.pcd", *test::textured_wall(2.0, 1.5, 0, 0, 1));
  save_cloud(dir + "/source.pcd", *test::textured_wall(1.8, 1.3, 0.04, -0.03, 2));
  auto run = [&](const std::string& refiner, bool strict) {
    test::write_file(dir + "/" + refiner + ".yaml", "reglab: 1\nrefiner: {" + refiner + ": {}}\n");
    std::vector<std::string> args = {"run", dir + "/" + refiner + ".yaml", "--source", dir + "/source.pcd",
                                     "--target", dir + "/target.pcd", "--json"};
    if (strict) args.push_back("--strict");
    return test::run_cli(args);
  };
  for (const bool strict : {false, true}) {
    const auto colour = run("colored_icp", strict), plane = run("icp_point_to_plane", strict);
    INFO("strict " << strict << "\ncolored_icp: exit " << colour.exit_code << "\n" << colour.out << colour.err
                   << "\nicp_point_to_plane: exit " << plane.exit_code << "\n" << plane.out << plane.err);
    REQUIRE(colour.exit_code == 0);
    REQUIRE(plane.exit_code == (strict ? 1 : 0));
    const auto c = nlohmann::json::parse(colour.out), p = nlohmann::json::parse(plane.out);
    CHECK(c["verdict"] == "ok");
    CHECK(c["converged"] == true);
    CHECK_FALSE(c.contains("weak_motion"));
    CHECK(p["verdict"] == "weak");
    CHECK(p["converged"] == false);
    REQUIRE(p.contains("weak_motion"));
    CHECK_THAT(p["weak_motion"]["words"].get<std::string>(), Catch::StartsWith("translation along"));
    CHECK_THAT(plane.err, Catch::Contains("weak"));
    // the slide recovered by colour, left at the start by geometry (as above)
    Eigen::Vector3d t;
    for (int i = 0; i < 3; ++i) t[i] = c["T_target_source"][i][3].get<double>();
    CHECK((t - Eigen::Vector3d(0.04, -0.03, 0)).norm() < 0.002);
  }
}

TEST_CASE("colored_icp refuses clouds without colour with an InputError naming the fix", "[colored_icp]") {
  const test::ViewPair& pair = test::kinect2_pair(24);
  const Frame grey = test::without_colour(pair.source);
  const auto refiner = test::refiner("colored_icp");
  REQUIRE_THROWS_AS(refiner->refine(grey, pair.target, pair.T_target_source), InputError);
  try {
    refiner->refine(pair.source, test::without_colour(pair.target), pair.T_target_source);
    FAIL("no InputError");
  } catch (const InputError& e) {
    CHECK_THAT(e.message(), Catch::Contains("has no colour"));
    CHECK_THAT(e.fix(), Catch::Contains("icp_point_to_plane"));
  }
}

TEST_CASE("colored_icp: 1 and 2 threads give bit-identical results", "[colored_icp][determinism]") {
  const std::string kernel = GENERATE(as<std::string>(), "none", "huber");
  const test::ViewPair& p = test::kinect2_pair(12);
  const Eigen::Isometry3d start = test::near(p.T_target_source, 3, Eigen::Vector3d(0.03, -0.02, 0.01));
  auto run = [&](const char* threads) {
    return test::refiner("colored_icp", {{"robust_kernel", kernel}, {"threads", threads}})
        ->refine(p.source, p.target, start);
  };
  const RefineResult a = run("1"), b = run("2");
  INFO("robust_kernel " << kernel << ": " << a.iterations << " iterations");
  REQUIRE(a.iterations > 2);
  CHECK(a.iterations == b.iterations);
  CHECK(a.rmse_per_iteration == b.rmse_per_iteration);
  CHECK(a.T_target_source.matrix() == b.T_target_source.matrix());
  CHECK(a.information == b.information);
  CHECK(a.degeneracy_ratio == b.degeneracy_ratio);
}

TEST_CASE("colored_icp: the stall test ends a cycling estimate early, at the same pose", "[colored_icp][stall]") {
  // The photometric term makes the estimate cycle between poses of one RMSE (to
  // 1e-6), so neither the step nor the RMSE test ends a scale: measured on
  // bench/beyond_refiners.py's 16 coloured pairs, 1358 iterations at 3 scales
  // without the stall test, 326 with it (stall_iterations 3), mean RTE 1.73 and
  // 1.72 mm. Here: the 45-degree simulated neighbours from 3 degrees off.
  const test::ViewPair& p = test::kinect2_pair(8);
  const Eigen::Isometry3d start = test::near(p.T_target_source, 3, Eigen::Vector3d(0.03, -0.02, 0.01));
  auto run = [&](const char* stall) {
    return test::refiner("colored_icp", {{"stall_iterations", stall}})->refine(p.source, p.target, start);
  };
  const RefineResult off = run("0"), on = run("3");
  const Eigen::Isometry3d d = off.T_target_source.inverse() * on.T_target_source;
  const double angle_deg = Eigen::AngleAxisd(d.linear()).angle() * 180 / M_PI;
  INFO("iterations without the stall test " << off.iterations << ", with it " << on.iterations << "; the poses "
                                            << angle_deg << " deg and " << 1e3 * d.translation().norm() << " mm apart");
  CHECK(on.iterations < off.iterations);
  // the two stop within the cycle: the same pose to 0.01 degrees and 0.1 mm
  CHECK(angle_deg < 0.01);
  CHECK(d.translation().norm() < 1e-4);
  CHECK(on.verdict == off.verdict);
}

TEST_CASE("colored_icp: bad parameters are InputErrors, in a pipeline with file:line:column", "[colored_icp][params]") {
  const auto& table = test::registry().require(Kind::Refiner, "colored_icp").info->params;
  CHECK_THROWS_AS(table.with({{"lambda_geometric", "1.5"}}), InputError);
  CHECK_THROWS_AS(table.with({{"lambda_geometric", "0"}}), InputError);
  CHECK_THROWS_AS(table.with({{"scales", "0"}}), InputError);
  CHECK_THROWS_AS(table.with({{"gradient_neighbours", "2"}}), InputError);
  CHECK_THROWS_AS(table.with({{"lambda", "0.9"}}), InputError);
  CHECK_NOTHROW(table.with({{"robust_kernel", "cauchy"}, {"kernel_scale", "1cm"}}));
  const auto r = test::validate_refiner("colored_icp", "colored_icp: {scales: 9}");
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Catch::Contains("p.yaml:3:25"));
  CHECK_THAT(r.err, Catch::Contains("out of range"));
}

TEST_CASE("the shipped pipelines with gicp and colored_icp validate", "[colored_icp][gicp][pipelines]") {
  const std::vector<std::pair<std::string, std::string>> files = {{"../pipelines/beyond/gicp.yaml", "gicp"},
                                                                  {"../pipelines/beyond/colored_icp.yaml", "colored_icp"},
                                                                  {"../pipelines/sequence/colour.yaml", "colored_icp"}};
  for (const auto& [file, refiner] : files) {
    const auto r = test::run_cli({"validate", test::data_file(file)});
    INFO(file << ": " << r.err);
    CHECK(r.exit_code == 0);
    CHECK_THAT(r.out, Catch::Contains("refiner: " + refiner));
  }
}
