// The one ICP loop through both refiner plugins (issue 8.3, issue 10): partial
// overlap (neighbouring simulated Kinect V2 views with the simulator's ground
// truth; consecutive real captures), the shared parameter table, the Open3D
// information matrix, and the credibility checks (fitness floor, degeneracy).
#include <cmath>
#include <random>

#include "reglab/metrics.hpp"
#include "reglab/support/icp.hpp"
#include "views.hpp"

using namespace reglab;

namespace {

const std::vector<std::string> kRefiners = {"icp_point_to_point", "icp_point_to_plane"};

// The points of a cloud ICP uses: every finite one for point-to-point; for
// point-to-plane, on both sides, only those with a finite normal (issue 16: the
// source is selected as the target is).
bool used(const std::string& refiner, const Point& p) {
  return is_finite(p) && (refiner == "icp_point_to_point" || p.getNormalVector3fMap().allFinite());
}

size_t count_used(const std::string& refiner, const Cloud& c) {
  size_t n = 0;
  for (const auto& p : c) n += used(refiner, p) ? 1 : 0;
  return n;
}

}  // namespace

TEST_CASE("both ICPs declare one parameter table", "[icp]") {
  const auto& a = test::registry().require(Kind::Refiner, "icp_point_to_point").info->params.specs();
  const auto& b = test::registry().require(Kind::Refiner, "icp_point_to_plane").info->params.specs();
  REQUIRE(a.size() == b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    CHECK(a[i].name == b[i].name);
    CHECK(a[i].doc == b[i].doc);
    CHECK(a[i].default_str() == b[i].default_str());
  }
}

TEST_CASE("ICP refines neighbouring simulated Kinect V2 views (partial overlap)", "[icp][partial]") {
  const std::string name = GENERATE(from_range(kRefiners));
  // 24 views: 15 degrees apart, about 75 % overlap; 12 views: 30 degrees, about
  // 50 %; 8 views: 45 degrees, about 30 %
  const int views = GENERATE(24, 12, 8);
  const test::ViewPair& pair = test::kinect2_pair(views);
  // start 0.5 degrees and 1.5 cm off the truth, as after a coarse alignment
  // (0.5 degrees move points 3 m away by 2.6 cm: within 3res = 5.7 cm at 2 cm voxels)
  const Eigen::Isometry3d start = test::near(pair.T_target_source, 0.5, Eigen::Vector3d(0.01, -0.01, 0.005));
  const RefineResult r = test::refiner(name)->refine(pair.source, pair.target, start);
  // Stated tolerances (views.hpp's defaults): 0.1 degrees (0.3 at 30 % overlap,
  // where point-to-point stops at max_iterations 0.24 degrees off and
  // point-to-plane 0.11 off) and 5 mm (a quarter of the voxel size), the RMSE falling.
  REQUIRE(r.rmse_per_iteration.size() == static_cast<size_t>(r.iterations));
  test::check_recovers(r, pair, views, name);
  CHECK(r.fitness > 0.2);  // the min_fitness default; converged implies it
  CHECK(r.correspondences == static_cast<size_t>(std::lround(r.fitness * static_cast<double>(count_used(name, *pair.source.cloud)))));
}

TEST_CASE("ICP with robust kernels, reciprocal pairs and the normal test on neighbouring views", "[icp][partial]") {
  const std::string name = GENERATE(from_range(kRefiners));
  const std::map<std::string, std::string> option = GENERATE(
      std::map<std::string, std::string>{{"robust_kernel", "huber"}},
      std::map<std::string, std::string>{{"robust_kernel", "tukey"}, {"kernel_scale", "2res"}},
      std::map<std::string, std::string>{{"use_reciprocal_correspondences", "true"}},
      std::map<std::string, std::string>{{"max_normal_angle", "30deg"}});
  const test::ViewPair& pair = test::kinect2_pair(24);
  const Eigen::Isometry3d start = test::near(pair.T_target_source, 0.5, Eigen::Vector3d(0.01, -0.01, 0.005));
  const RefineResult r = test::refiner(name, option)->refine(pair.source, pair.target, start);
  // 0.1 degrees and 5 mm
  test::check_recovers(r, pair, 24, name + " " + option.begin()->first, test::ViewTolerance().rmse_not_compared());
}

TEST_CASE("ICP on consecutive real captures: both estimators agree", "[icp][partial][real]") {
  Frame src = test::capture(1), tgt = test::capture(2);
  src.resolution = tgt.resolution = pair_resolution(src.resolution, tgt.resolution);
  std::vector<RefineResult> results;
  for (const auto& name : kRefiners) {
    // about 11 cm apart: point-to-point needs ~160 iterations from identity (its
    // steps shrink as the pairs slide), point-to-plane ~35
    results.push_back(test::refiner(name, {{"max_iterations", "300"}})->refine(src, tgt, Eigen::Isometry3d::Identity()));
    const RefineResult& r = results.back();
    INFO(name << ": fitness " << r.fitness << ", inlier rmse " << r.inlier_rmse << ", iterations " << r.iterations
              << ", reason '" << r.reason << "', T\n" << r.T_target_source.matrix());
    CHECK(r.converged);
    CHECK(r.fitness > 0.5);
  }
  const double rre = rotation_error_deg(results[0].T_target_source, results[1].T_target_source);
  const double rte = translation_error_m(results[0].T_target_source, results[1].T_target_source);
  INFO("point-to-point vs point-to-plane: " << rre << " deg, " << rte << " m");
  // measured: 0.1 deg and 2.5 mm apart (a third of the 7.6 mm resolution)
  CHECK(rre < 0.25);
  CHECK(rte < 0.005);
  CHECK(results[0].T_target_source.translation().norm() > 0.05);  // it did move
}

TEST_CASE("ICP information matrix follows Open3D's convention", "[icp]") {
  const std::string name = GENERATE(from_range(kRefiners));
  const test::ViewPair& pair = test::kinect2_pair(24);
  const RefineResult r = test::refiner(name)->refine(pair.source, pair.target, pair.T_target_source);
  REQUIRE(r.correspondences > 1000);
  // Recomputed here from the definition: the final pairs by distance at the final T,
  // J = [-[q]x | I] for each target point q, information = sum J^T J.
  const double max_d = 3 * pair.source.resolution;
  // point-to-plane pairs only points that have a normal
  Cloud surface;
  for (const auto& q : *pair.target.cloud)
    if (used(name, q)) surface.push_back(q);
  const NearestNeighbours tree(surface);
  std::vector<Eigen::Vector3f> moved;
  for (const auto& p : *pair.source.cloud)
    if (used(name, p)) moved.push_back((r.T_target_source.cast<float>() * p.getVector3fMap()));
  std::vector<int> idx;
  std::vector<float> d2;
  tree.nearest(moved, idx, d2, 1);
  Eigen::Matrix<double, 6, 6> info = Eigen::Matrix<double, 6, 6>::Zero();
  size_t pairs = 0;
  for (size_t i = 0; i < moved.size(); ++i) {
    if (idx[i] < 0 || d2[i] > max_d * max_d) continue;
    const Eigen::Vector3d q = surface[static_cast<size_t>(idx[i])].getVector3fMap().cast<double>();
    Eigen::Matrix<double, 3, 6> J;
    J.leftCols<3>() << 0, q.z(), -q.y(), -q.z(), 0, q.x(), q.y(), -q.x(), 0;
    J.rightCols<3>().setIdentity();
    info += J.transpose() * J;
    ++pairs;
  }
  // a pair or two may flip at the distance boundary between float roundings
  CHECK(std::abs(static_cast<double>(r.correspondences) - static_cast<double>(pairs)) <= 2);
  CHECK((r.information - info).norm() <= 1e-3 * info.norm());
  CHECK(r.information.isApprox(r.information.transpose(), 1e-12));
  CHECK(r.information(3, 3) == Approx(static_cast<double>(r.correspondences)));
}

TEST_CASE("ICP criteria: transformation_epsilon means one thing for both estimators", "[icp]") {
  const std::string name = GENERATE(from_range(kRefiners));
  const test::ViewPair& pair = test::kinect2_pair(24);
  // A step below 1e-2 m^2 (10 cm) and 1e-2 rad^2 (5.7 deg) stops at once; relative_rmse off.
  const RefineResult loose = test::refiner(name, {{"transformation_epsilon", "1e-2"}, {"relative_rmse", "0"}})
                                 ->refine(pair.source, pair.target, pair.T_target_source);
  CHECK(loose.converged);
  CHECK(loose.iterations == 1);
  // Never met (0): runs to max_iterations, which fails only with fail_after_max_iterations.
  const RefineResult strict = test::refiner(name, {{"transformation_epsilon", "0"}, {"relative_rmse", "0"},
                                                   {"max_iterations", "7"}, {"fail_after_max_iterations", "true"}})
                                  ->refine(pair.source, pair.target, pair.T_target_source);
  CHECK(strict.iterations == 7);
  CHECK_FALSE(strict.converged);
  CHECK(strict.verdict == Verdict::failed);
  CHECK_THAT(strict.reason, Catch::Contains("max_iterations"));
}

TEST_CASE("ICP credibility: a plane slid within itself is degenerate, not converged", "[icp][credibility]") {
  const std::string name = GENERATE(from_range(kRefiners));
  // 1 m x 1 m plane on a 1 cm grid; the target is the same plane shifted 4 cm along x
  // (less than half a... the pairs still find the plane everywhere)
  auto src = test::grid_plane(1.0, 0.01, 1.0);
  auto tgt = test::grid_plane(1.0, 0.01, 1.0, 0.04);
  const RefineResult r = test::refiner(name, {{"max_correspondence_distance", "0.03"}})
                             ->refine(test::frame_of(src, "plane"), test::frame_of(tgt, "slid"), Eigen::Isometry3d::Identity());
  INFO("reason: " << r.reason << ", fitness " << r.fitness);
  CHECK_FALSE(r.converged);
  CHECK_THAT(r.reason, Catch::StartsWith("degenerate"));
  CHECK(r.T_target_source.matrix().allFinite());
  // ICP hardly moves along the plane (nothing pulls it; point-to-point's edge
  // pairs drag it < 1 mm): the 4 cm offset stays, and the reason says how far it moved
  CHECK(std::abs(r.T_target_source.translation().x()) < 1e-3);
  CHECK_THAT(r.reason, Catch::Contains("along it from the initial estimate"));
  // the same, structured, for callers with a prior for that motion (a sequence):
  // the free motions of a plane z = 1 are x, y and the rotation about z; the one
  // reported lies in that space (no rx, ry or tz component beyond 1e-6)
  CHECK(r.degenerate);
  CHECK(r.degeneracy_ratio >= 0);
  CHECK(r.degeneracy_ratio < 1e-2);
  CHECK(r.weakest_motion.norm() == Approx(1).margin(1e-9));
  CHECK(std::abs(r.weakest_motion[0]) < 1e-6);
  CHECK(std::abs(r.weakest_motion[1]) < 1e-6);
  CHECK(std::abs(r.weakest_motion[5]) < 1e-6);
  CHECK(r.moved_along_weakest_m < 1e-3);
  // weak, the weakest of three free motions (two slides and the turn) named, and counted
  CHECK(r.verdict == Verdict::weak);
  CHECK(r.weak_motions == 3);
  CHECK_FALSE(r.weakest_motion_words.empty());
  CHECK_THAT(r.reason, Catch::Contains("3 motions are below the threshold: the pairs fix 3 of the six well"));
}

TEST_CASE("ICP verdict: a floor and a wall slid along their common line are weak, the slide named", "[icp][verdict]") {
  const std::string name = GENERATE(from_range(kRefiners));
  // the source is the corner 2 cm back along y: nothing in the pairs pulls it there
  const Frame src = test::frame_of(test::floor_and_wall(-0.02, 1, false), "corner"),
              tgt = test::frame_of(test::floor_and_wall(0, 2, false), "target");
  const RefineResult r = test::refiner(name, {{"max_correspondence_distance", "0.03"}})
                             ->refine(src, tgt, Eigen::Isometry3d::Identity());
  INFO(name << ": " << r.reason << ", fitness " << r.fitness);
  CHECK(r.verdict == Verdict::weak);
  CHECK(verdict_of(r) == Verdict::weak);
  CHECK_FALSE(r.converged);
  CHECK(r.degenerate);
  CHECK(r.weak_motions == 1);
  CHECK(r.fitness > 0.9);  // otherwise credible: the source lies on the target
  CHECK_THAT(r.weakest_motion_words, Catch::StartsWith("translation along ("));
  // the named motion is the slide along y: a unit twist (0, 0, 0, 0, +-1, 0) within 1e-2
  CHECK(std::abs(std::abs(r.weakest_motion[4]) - 1) < 1e-2);
  CHECK(r.weakest_motion.head<3>().norm() < 1e-2);
  // the five other motions are the data's: no rotation, no x or z offset
  CHECK(rotation_error_deg(r.T_target_source, Eigen::Isometry3d::Identity()) < 0.1);
  CHECK(std::abs(r.T_target_source.translation().x()) < 1e-3);
  CHECK(std::abs(r.T_target_source.translation().z()) < 1e-3);
  // along the slide only the edges pull (point-to-point's edge pairs: 9 mm of
  // the 2 cm, measured; point-to-plane's none): the result says how far it moved
  CHECK(std::abs(r.T_target_source.translation().y()) < 0.02);
  CHECK(r.moved_along_weakest_m == Approx(std::abs(r.T_target_source.translation().y())).margin(1e-4));
  CHECK_THAT(r.reason, Catch::StartsWith("degenerate geometry") && Catch::Contains(r.weakest_motion_words));
}

TEST_CASE("ICP verdict: a weak result below the fitness floor fails, with both reasons", "[icp][verdict]") {
  const std::string name = GENERATE(from_range(kRefiners));
  // 5 cm back: the source's last 2 cm along y have no target point within 3 cm
  // (fitness 0.98; point-to-point's edge pairs pull it 2 cm closer: 0.997)
  const Frame src = test::frame_of(test::floor_and_wall(-0.05, 1, false), "corner"),
              tgt = test::frame_of(test::floor_and_wall(0, 2, false), "target");
  const RefineResult r = test::refiner(name, {{"max_correspondence_distance", "0.03"}, {"min_fitness", "0.999"}})
                             ->refine(src, tgt, Eigen::Isometry3d::Identity());
  INFO(name << ": " << r.reason << ", fitness " << r.fitness);
  REQUIRE(r.fitness < 0.999);
  CHECK(r.degenerate);
  CHECK(r.verdict == Verdict::failed);
  CHECK_FALSE(r.converged);
  CHECK_THAT(r.reason, Catch::StartsWith("fitness") && Catch::Contains("degenerate geometry"));
}


TEST_CASE("ICP credibility: the degeneracy probe keeps a weakly but truly constrained slide", "[icp][credibility]") {
  const std::string name = GENERATE(from_range(kRefiners));
  // the source is the target 1 cm back along y; the ridge alone pulls it there
  const Frame src = test::frame_of(test::corner_with_ridge(-0.01, 1), "corner"),
              tgt = test::frame_of(test::corner_with_ridge(0, 2), "target");
  const std::map<std::string, std::string> base = {{"max_correspondence_distance", "0.03"}, {"transformation_epsilon", "1e-12"},
                                                   {"relative_rmse", "0"}, {"max_iterations", "200"}};
  auto with = [&](const char* probe) {
    auto p = base;
    p["degeneracy_probe"] = probe;
    return test::refiner(name, p)->refine(src, tgt, Eigen::Isometry3d::Identity());
  };
  const RefineResult off = with("0");
  INFO(name << " without the probe: " << off.reason);
  REQUIRE(off.degeneracy_ratio < 1e-2);  // the case is real: the ratio alone flags it
  CHECK(off.degenerate);
  CHECK_FALSE(off.converged);
  CHECK(off.verdict == Verdict::weak);  // one motion, the slide, below the threshold
  const RefineResult probed = with("0.015");
  INFO(name << " with a 1.5 cm probe: " << probed.reason << "; restarts ended " << probed.degeneracy_probe_m << " m away");
  CHECK(probed.converged);
  CHECK(probed.verdict == Verdict::ok);
  CHECK_FALSE(probed.degenerate);
  CHECK(probed.degeneracy_probe_m < 0.005);  // a third of the probe
  CHECK(probed.degeneracy_ratio == off.degeneracy_ratio);
  // and it is right: 1 cm along y within 1 mm
  CHECK(std::abs(probed.T_target_source.translation().y() - 0.01) < 1e-3);
  // without the ridge the probe does not come back: still degenerate (the plane test above)
}

TEST_CASE("ICP credibility: well-conditioned pairs report their ratio and are not degenerate", "[icp][credibility]") {
  const std::string name = GENERATE(from_range(kRefiners));
  const test::ViewPair& pair = test::kinect2_pair(24);
  const RefineResult r = test::refiner(name)->refine(pair.source, pair.target, pair.T_target_source);
  CHECK(r.converged);
  CHECK(r.verdict == Verdict::ok);
  CHECK_FALSE(r.degenerate);
  CHECK(r.degeneracy_ratio >= 1e-2);  // the default threshold
  CHECK(r.weakest_motion.isZero());
  // off: not checked, -1
  const RefineResult off = test::refiner(name, {{"degeneracy_threshold", "0"}})
                               ->refine(pair.source, pair.target, pair.T_target_source);
  CHECK(off.degeneracy_ratio == -1);
  CHECK_FALSE(off.degenerate);
}

TEST_CASE("degeneracy: the weakest twist of a cylinder on a floor is the turn about its axis, hand-computed",
          "[icp][credibility]") {
  // a cylinder of radius 0.5 about the vertical line x = 5, y = 0 (normals radial)
  // standing on the floor z = 0 (normal z): the floor fixes tz, rx, ry, the cylinder
  // tx, ty; only the turn about the cylinder's axis is free. As a twist about the
  // origin that is w = (0, 0, 1) with t = -w x c = -(0, 0, 1) x (5, 0, 0) = (0, -5, 0),
  // normalised by sqrt(1 + 25).
  std::vector<Eigen::Vector3d> q, n;
  for (int i = 0; i < 72; ++i) {
    const double a = 2 * M_PI * i / 72.0;
    for (int j = 1; j <= 10; ++j) {
      q.emplace_back(5 + 0.5 * std::cos(a), 0.5 * std::sin(a), 0.1 * j), n.emplace_back(std::cos(a), std::sin(a), 0);
      q.emplace_back(5 + 0.05 * j * std::cos(a), 0.05 * j * std::sin(a), 0), n.emplace_back(0, 0, 1);
    }
  }
  const support::Degeneracy d = support::degeneracy(q, n);
  CHECK(d.ratio < 1e-12);
  CHECK_THAT(d.weakest, Catch::StartsWith("rotation about"));
  Eigen::Matrix<double, 6, 1> expected;
  expected << 0, 0, 1, 0, -5, 0;
  expected.normalize();
  const Eigen::Matrix<double, 6, 1> twist = support::weakest_twist(d);
  // the sign of an eigenvector is arbitrary
  CHECK(std::min((twist - expected).norm(), (twist + expected).norm()) < 1e-9);
  // a point on the axis does not move under it: w x c + t = 0
  CHECK((twist.head<3>().cross(Eigen::Vector3d(5, 0, 0.3)) + twist.tail<3>()).norm() < 1e-9);
}

TEST_CASE("degeneracy: the weakest motion of a floor and a wall is the slide along both, hand-computed",
          "[icp][credibility]") {
  // floor z = 0 (normal z) and wall x = 0 (normal x), both spanning y in [0, 1]:
  // no pair constrains a translation along y; every rotation moves one of them
  std::vector<Eigen::Vector3d> q, n;
  for (int i = 0; i < 10; ++i)
    for (int j = 0; j < 10; ++j) {
      q.emplace_back(0.1 * i + 0.05, 0.1 * j, 0), n.emplace_back(0, 0, 1);
      q.emplace_back(0, 0.1 * j, 0.1 * i + 0.05), n.emplace_back(1, 0, 0);
    }
  const support::Degeneracy d = support::degeneracy(q, n);
  CHECK(d.pairs == 200);
  CHECK(d.ratio < 1e-12);
  CHECK_THAT(d.weakest, Catch::StartsWith("translation along"));
  CHECK(std::abs(d.weakest_motion.tail<3>().y()) == Approx(1.0).margin(1e-9));
  Eigen::Isometry3d along = Eigen::Isometry3d::Identity(), across = Eigen::Isometry3d::Identity();
  along.translation() = Eigen::Vector3d(0, 0.05, 0);   // 5 cm along the slide
  across.translation() = Eigen::Vector3d(0.03, 0, 0);  // into the wall: constrained
  CHECK(support::displacement_along_weakest(d, Eigen::Isometry3d::Identity(), along) == Approx(0.05).margin(1e-9));
  CHECK(support::displacement_along_weakest(d, Eigen::Isometry3d::Identity(), across) == Approx(0).margin(1e-9));
  // from any start: only the relative motion counts
  const Eigen::Isometry3d start = make_transform(20, Eigen::Vector3d::UnitZ(), Eigen::Vector3d(1, 2, 3));
  CHECK(support::displacement_along_weakest(d, start, along * start) == Approx(0.05).margin(1e-9));
}

TEST_CASE("degeneracy: photometric rows on a textured plane raise the ratio, never lower it, hand-computed",
          "[icp][credibility]") {
  // the plane z = 0 on a symmetric 21 x 21 grid over [-1, 1]^2, normals z. With
  // c = 0 and L^2 = mean(x^2 + y^2), sum x^2 = sum y^2 = N L^2 / 2, so the
  // geometric rows [(q / L) x n; n] give H = diag(N/2, N/2, 0, 0, 0, N) over
  // (rx, ry, rz, tx, ty, tz): the slides and the turn in the plane are free.
  // Photometric rows g = (s, 0, 0) and (0, s, 0) at every point add
  // [0, 0, -y s / L, s, 0, 0] and [0, 0, x s / L, 0, s, 0]: s^2 N on rz, tx, ty.
  // With s = 10 the joint eigenvalues are N/2, N/2, N, 100 N (x3): over the joint
  // largest the ratio would be 0.005 (below the default threshold 0.01, as if the
  // texture made the plane weaker); over the geometric largest N it is 0.5.
  std::vector<Eigen::Vector3d> q, n, row_q, row_g;
  const double s = 10;
  for (int i = -10; i <= 10; ++i)
    for (int j = -10; j <= 10; ++j) {
      q.emplace_back(0.1 * i, 0.1 * j, 0), n.emplace_back(0, 0, 1);
      row_q.push_back(q.back()), row_g.emplace_back(s, 0, 0);
      row_q.push_back(q.back()), row_g.emplace_back(0, s, 0);
    }
  const support::Degeneracy plain = support::degeneracy(q, n);
  CHECK(plain.ratio < 1e-12);
  CHECK(plain.motions_below(0.01) == 3);
  const support::Degeneracy textured = support::degeneracy(q, n, row_q, row_g);
  CHECK(textured.ratio == Approx(0.5).margin(1e-9));
  CHECK(textured.ratios[2] == Approx(1.0).margin(1e-9));  // N / N
  CHECK(textured.ratios[5] == 1.0);                        // 100 N / N, at most 1
  CHECK(textured.motions_below(0.01) == 0);
  CHECK(textured.further_rows == row_q.size());
  CHECK(plain.further_rows == 0);
}

TEST_CASE("ICP credibility: a line against a shifted line is degenerate, not converged", "[icp][credibility]") {
  const std::string name = GENERATE(from_range(kRefiners));
  auto line = [](double shift) {
    auto c = std::make_shared<Cloud>();
    for (int i = 0; i < 200; ++i) {
      Point p;
      p.x = static_cast<float>(0.005 * i + shift), p.y = 0, p.z = 1;
      c->push_back(p);
    }
    c->width = static_cast<uint32_t>(c->size());
    c->height = 1;
    return c;
  };
  const RefineResult r = test::refiner(name, {{"max_correspondence_distance", "0.05"}})
                             ->refine(test::frame_of(line(0), "line"), test::frame_of(line(0.1), "shifted"),
                                      Eigen::Isometry3d::Identity());
  INFO("reason: " << r.reason);
  CHECK_FALSE(r.converged);
  CHECK_THAT(r.reason, Catch::StartsWith("degenerate"));
  CHECK(r.verdict == Verdict::failed);  // no tangent planes: no motion to name
  CHECK(r.T_target_source.matrix().allFinite());
}

TEST_CASE("ICP credibility: a refine-only start 180 degrees off ends not converged", "[icp][credibility]") {
  const std::string name = GENERATE(from_range(kRefiners));
  const test::ViewPair& pair = test::kinect2_pair(24);
  // turned half a turn about the vertical (camera y) axis through the view's middle
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  size_t n = 0;
  for (const auto& p : *pair.source.cloud)
    if (is_finite(p)) centre += p.getVector3fMap().cast<double>(), ++n;
  centre /= static_cast<double>(n);
  Eigen::Isometry3d turn = Eigen::Isometry3d::Identity();
  turn.translate(centre);
  turn.rotate(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitY()));
  turn.translate(-centre);
  const Eigen::Isometry3d start = pair.T_target_source * turn;
  const RefineResult r = test::refiner(name)->refine(pair.source, pair.target, start);
  const double rre = rotation_error_deg(r.T_target_source, pair.T_target_source);
  INFO("rre " << rre << " deg, fitness " << r.fitness << ", reason '" << r.reason << "'");
  REQUIRE(rre > 90);  // local refinement cannot undo half a turn
  CHECK_FALSE(r.converged);
  CHECK(r.verdict == Verdict::failed);  // a wrong answer is never ok, and this one is not weak either
  CHECK_FALSE(r.reason.empty());
}
