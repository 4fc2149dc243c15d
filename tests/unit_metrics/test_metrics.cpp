// Metrics of DESIGN section 6 against values computed by hand.
#include <catch2/catch.hpp>
#include <cmath>
#include <limits>

#include "reglab/errors.hpp"
#include "reglab/metrics.hpp"
#include "reglab/synthetic.hpp"

using reglab::Cloud;
using reglab::Point;
using V3 = Eigen::Vector3f;

namespace {

Cloud cloud_of(const std::vector<V3>& pts) {
  Cloud c;
  for (const auto& v : pts) {
    Point p;
    p.getVector3fMap() = v;
    c.push_back(p);
  }
  return c;
}

Eigen::Isometry3d translation(double x, double y, double z) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = Eigen::Vector3d(x, y, z);
  return T;
}

}  // namespace

TEST_CASE("misalignment of a pure translation offset is the offset", "[metrics]") {
  const Cloud src = cloud_of({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}});
  const auto T_gt = reglab::make_transform(30, Eigen::Vector3d::UnitZ(), Eigen::Vector3d(0.5, 0, 0));
  // T_est = translate(0.03, 0.04, 0) * T_gt: every point is off by (0.03, 0.04, 0), 5 cm.
  const Eigen::Isometry3d T_est = translation(0.03, 0.04, 0) * T_gt;
  const auto m = reglab::misalignment(src, T_est, T_gt);
  CHECK(m.points == 4);
  CHECK(m.rmse == Approx(0.05).margin(1e-9));
  CHECK(m.mse == Approx(0.0025).margin(1e-12));
  CHECK(reglab::misalignment_rmse(src, T_gt, T_gt) == Approx(0).margin(1e-12));
}

TEST_CASE("misalignment of a rotation error weighs points by their distance to the axis", "[metrics]") {
  // 90 degrees about z instead of identity: (0,0,0) stays (e = 0), (1,0,0) -> (0,1,0) (e = sqrt 2),
  // (0,1,0) -> (-1,0,0) (e = sqrt 2), (0,0,1) stays (e = 0). MSE = (0 + 2 + 2 + 0) / 4 = 1.
  const Cloud src = cloud_of({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}});
  const auto T_est = reglab::make_transform(90, Eigen::Vector3d::UnitZ(), Eigen::Vector3d::Zero());
  const auto m = reglab::misalignment(src, T_est, Eigen::Isometry3d::Identity());
  CHECK(m.mse == Approx(1.0).epsilon(1e-9));
  CHECK(m.rmse == Approx(1.0).epsilon(1e-9));
  CHECK(reglab::misalignment_mse(src, T_est, Eigen::Isometry3d::Identity()) == Approx(1.0).epsilon(1e-9));
}

TEST_CASE("misalignment skips non-finite points and is 0 without any", "[metrics]") {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  Cloud src = cloud_of({{0, 0, 0}, {nan, nan, nan}, {2, 0, 0}});
  // Offsets: translation (0.1, 0, 0) for both finite points -> RMSE 0.1 over 2 points.
  const auto m = reglab::misalignment(src, translation(0.1, 0, 0), Eigen::Isometry3d::Identity());
  CHECK(m.points == 2);
  CHECK(m.rmse == Approx(0.1).epsilon(1e-6));
  const auto empty = reglab::misalignment(Cloud(), translation(1, 0, 0), Eigen::Isometry3d::Identity());
  CHECK(empty.points == 0);
  CHECK(empty.rmse == 0);
  CHECK(empty.mse == 0);
}

TEST_CASE("correspondence success rate counts pairs within tau after the true transform", "[metrics]") {
  const auto T_gt = translation(1, 0, 0);
  const std::vector<V3> src = {{0, 0, 0}, {0, 1, 0}, {0, 0, 1}, {0, 2, 0}};
  // Targets: T_gt src exactly, plus offsets of 1 cm, 3 cm, 2 cm (exactly tau) on the others.
  const std::vector<V3> tgt = {{1, 0, 0}, {1.01f, 1, 0}, {1, 0, 1.03f}, {1, 2.02f, 0}};
  std::vector<reglab::Correspondence> c = {{0, 0, 0.f}, {1, 1, 0.f}, {2, 2, 0.f}, {3, 3, 0.f}};
  auto s = reglab::correspondence_success(c, src, tgt, T_gt, 0.0201);
  CHECK(s.total == 4);
  CHECK(s.correct == 3);  // 0 cm, 1 cm and 2 cm; 3 cm is wrong
  CHECK(s.rate == Approx(0.75));
  // A wrong pairing: source 0 with target 1 is 1 m + 1 cm away.
  c.push_back({0, 1, 0.f});
  CHECK(reglab::correspondence_success(c, src, tgt, T_gt, 0.0201).rate == Approx(3.0 / 5.0));
  reglab::Keypoints ks, kt;
  ks.positions = src;
  kt.positions = tgt;
  CHECK(reglab::correspondence_success_rate(c, ks, kt, T_gt, 0.0201) == Approx(0.6));
  CHECK(reglab::correspondence_success_rate({}, ks, kt, T_gt, 0.02) == 0);
  c.push_back({0, 7, 0.f});
  CHECK_THROWS_AS(reglab::correspondence_success(c, src, tgt, T_gt, 0.02), reglab::InputError);
}

TEST_CASE("repeatability is |RK| / |K| with the nearest transformed target key point", "[metrics]") {
  // Source key points on the x axis; the target frame is the source moved by +1 m in y,
  // so T_target_source = translate(0, 1, 0). Target key points are the moved source
  // ones with offsets 0, 4 mm, 8 mm, 15 mm, and a spurious one far away.
  const auto T = translation(0, 1, 0);
  const std::vector<V3> src = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}, {3, 0, 0}};
  const std::vector<V3> tgt = {{0, 1, 0}, {1.004f, 1, 0}, {2, 1.008f, 0}, {3, 1, 0.015f}, {10, 10, 10}};
  CHECK(reglab::repeatability(src, tgt, T, 0.001).value == Approx(0.25));
  CHECK(reglab::repeatability(src, tgt, T, 0.005).value == Approx(0.5));
  CHECK(reglab::repeatability(src, tgt, T, 0.01).value == Approx(0.75));
  const auto r = reglab::repeatability(src, tgt, T, 0.02);
  CHECK(r.value == Approx(1.0));
  CHECK(r.repeatable == 4);
  CHECK(r.considered == 4);
  // The wrong transform (identity) leaves every target key point >= 1 m away.
  CHECK(reglab::repeatability(src, tgt, Eigen::Isometry3d::Identity(), 0.02).value == 0);
  CHECK(reglab::repeatability(src, {}, T, 0.02).value == 0);
  CHECK(reglab::repeatability({}, tgt, T, 0.02).considered == 0);
}

TEST_CASE("repeatability restricted to the overlap ignores source key points outside it", "[metrics]") {
  const auto T = translation(0, 1, 0);
  const std::vector<V3> src = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}, {3, 0, 0}};
  // The target camera only saw x <= 1.5: key points at x = 2 and 3 cannot be repeated.
  const std::vector<V3> tgt = {{0, 1, 0}, {1.004f, 1, 0}};
  const Cloud target_cloud = cloud_of({{0, 1, 0}, {0.5f, 1, 0}, {1, 1, 0}, {1.5f, 1, 0}});
  CHECK(reglab::repeatability(src, tgt, T, 0.005).value == Approx(0.5));
  const reglab::OverlapRestriction overlap{&target_cloud, 0.05};
  const auto r = reglab::repeatability(src, tgt, T, 0.005, overlap);
  CHECK(r.considered == 2);
  CHECK(r.repeatable == 2);
  CHECK(r.value == Approx(1.0));
  // At 1 mm only the exact one repeats: 1 of the 2 inside the overlap.
  CHECK(reglab::repeatability(src, tgt, T, 0.001, overlap).value == Approx(0.5));
  reglab::Keypoints ks, kt;
  ks.positions = src;
  kt.positions = tgt;
  CHECK(reglab::repeatability(ks, kt, T, 0.005, overlap) == Approx(1.0));
}

TEST_CASE("repeatability curve steps from 0 to max_eps", "[metrics]") {
  const auto T = translation(0, 1, 0);
  const std::vector<V3> src = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}, {3, 0, 0}};
  const std::vector<V3> tgt = {{0, 1, 0}, {1.004f, 1, 0}, {2, 1.008f, 0}, {3, 1, 0.015f}};
  const auto curve = reglab::repeatability_curve(src, tgt, T, 0.03, 30);
  REQUIRE(curve.size() == 31);
  CHECK(curve.front().first == 0);
  CHECK(curve.back().first == Approx(0.03));
  CHECK(curve[0].second == Approx(0.25));   // eps 0: only the exact match
  CHECK(curve[5].second == Approx(0.5));    // eps 5 mm
  CHECK(curve[10].second == Approx(0.75));  // eps 1 cm
  CHECK(curve[16].second == Approx(1.0));   // eps 1.6 cm
  for (size_t i = 1; i < curve.size(); ++i) CHECK(curve[i].second >= curve[i - 1].second);
  CHECK_THROWS_AS(reglab::repeatability_curve(src, tgt, T, 0.03, 0), reglab::InputError);
}

TEST_CASE("registration recall is the fraction of pairs within 15 degrees and 30 cm", "[metrics]") {
  const auto gt = reglab::make_transform(40, Eigen::Vector3d::UnitZ(), Eigen::Vector3d(0.5, 0, 0));
  std::vector<reglab::PosePair> pairs;
  pairs.push_back({gt, gt});                                                                  // exact
  pairs.push_back({reglab::make_transform(50, Eigen::Vector3d::UnitZ(), Eigen::Vector3d(0.5, 0, 0)), gt});  // 10 deg
  pairs.push_back({reglab::make_transform(60, Eigen::Vector3d::UnitZ(), Eigen::Vector3d(0.5, 0, 0)), gt});  // 20 deg
  pairs.push_back({translation(0, 0.4, 0) * gt, gt});                                       // 40 cm
  CHECK(reglab::rotation_error_deg(pairs[1].T_est, gt) == Approx(10).epsilon(1e-9));
  CHECK(reglab::registration_recall(pairs) == Approx(0.5));
  CHECK(reglab::registration_recall(pairs, 25, 0.5) == Approx(1.0));
  CHECK(reglab::registration_recall({}) == 0);
}
