// The sequence engine's geometric parts, each directly: the voxel model, the
// keyframe set (frustum, overlap, nearness, merging) and loop closure's candidate
// selection, checks and closing rule.
#include <limits>

#include "reglab/errors.hpp"
#include "reglab/engine/sequence/keyframes.hpp"
#include "reglab/engine/sequence/loop_closure.hpp"
#include "reglab/engine/sequence/voxel_model.hpp"
#include "reglab/synthetic.hpp"
#include "test_support.hpp"

using namespace reglab;
using Catch::Matchers::Contains;

namespace {
const Eigen::Vector3d kZ = Eigen::Vector3d::UnitZ(), kY = Eigen::Vector3d::UnitY();

Point point(float x, float y, float z, uint8_t grey = 0, Eigen::Vector3f n = Eigen::Vector3f::Constant(std::nanf(""))) {
  Point p;
  p.x = x;
  p.y = y;
  p.z = z;
  p.r = p.g = p.b = grey;
  p.getNormalVector3fMap() = n;
  return p;
}

// a 1 x 1 m wall of points 2 m ahead of the camera (z), every 5 cm
Cloud::Ptr wall() {
  auto c = std::make_shared<Cloud>();
  for (int i = 0; i <= 20; ++i)
    for (int j = 0; j <= 20; ++j) c->push_back(point(-0.5f + 0.05f * i, -0.5f + 0.05f * j, 2.0f));
  return c;
}

Keyframe keyframe_at(size_t view, const Eigen::Isometry3d& pose) {
  Keyframe kf;
  kf.view = view;
  kf.odometry = pose;
  kf.prepared.frame.cloud = wall();
  kf.frustum = frustum_of(*kf.prepared.frame.cloud);
  return kf;
}
}  // namespace

TEST_CASE("the voxel model keeps the mean position, colour and normal per voxel, sorted by position") {
  VoxelModel m(0.1);
  Cloud c;
  c.push_back(point(0.01f, 0.01f, 0.01f, 10, Eigen::Vector3f(0, 0, 1)));
  c.push_back(point(0.03f, 0.05f, 0.07f, 20));  // same voxel, no normal
  c.push_back(point(-0.05f, 0.0f, 0.0f, 100, Eigen::Vector3f(1, 0, 0)));  // the voxel below x = 0
  c.push_back(point(std::nanf(""), 0, 0, 255));  // dropped
  m.add(c, Eigen::Isometry3d::Identity());
  REQUIRE(m.size() == 2);
  const Cloud::Ptr out = m.cloud();
  REQUIRE(out->size() == 2);
  CHECK(out->points[0].x == Approx(-0.05));  // sorted by x first
  const Point& mean = out->points[1];
  CHECK(mean.x == Approx(0.02));
  CHECK(mean.y == Approx(0.03));
  CHECK(mean.z == Approx(0.04));
  CHECK(mean.r == 15);
  CHECK(mean.normal_z == Approx(1));  // the one finite normal
  // moved by T, and cropped to a box
  VoxelModel moved(0.1);
  moved.add(c, make_transform(0, kZ, {1, 0, 0}));
  CHECK(moved.cloud()->points[0].x == Approx(0.95));
  CHECK(moved.cloud(Eigen::Vector3f(0.99f, -1, -1), Eigen::Vector3f(2, 1, 1))->size() == 1);
  // a voxel without any finite normal has a NaN normal
  VoxelModel bare(0.1);
  Cloud one;
  one.push_back(point(0, 0, 0));
  bare.add(one, Eigen::Isometry3d::Identity());
  CHECK(std::isnan(bare.cloud()->points[0].normal_x));
  CHECK_THROWS_AS(voxel_merge(c, 0), InputError);
  CHECK(voxel_merge(c, 0.1)->size() == 2);
}

TEST_CASE("a frustum holds the tangent ranges and depth of a view's points, and overlap counts a keyframe's points inside it") {
  const Cloud::Ptr w = wall();
  const Frustum f = frustum_of(*w);
  CHECK(f.tx0 == Approx(-0.25));
  CHECK(f.tx1 == Approx(0.25));
  CHECK(f.zmax == Approx(2));
  CHECK(f.contains({0, 0, 1}));
  CHECK_FALSE(f.contains({0, 0, 2.1f}));   // beyond the farthest point
  CHECK_FALSE(f.contains({0.4f, 0, 1}));   // outside the x range
  CHECK_FALSE(f.contains({0, 0, -1}));     // behind
  const Eigen::Isometry3d I = Eigen::Isometry3d::Identity();
  CHECK(overlap(*w, I, f, I) == Approx(1));
  CHECK(overlap(*w, I, f, make_transform(180, kY, {0, 0, 0})) == 0);  // turned around
  // shifted 52 cm sideways: 10 of the 21 columns stay inside
  CHECK(overlap(*w, make_transform(0, kZ, {0.52, 0, 0}), f, I) == Approx(10.0 / 21).margin(1e-9));
  CHECK(overlap(Cloud(), I, f, I) == 0);
}

TEST_CASE("a view is near the keyframe set within both 15 degrees and 30 cm of a keyframe, and merging empties the set") {
  KeyframeSet set(15, 0.3);
  CHECK_FALSE(set.near(Eigen::Isometry3d::Identity()));
  set.add(keyframe_at(0, Eigen::Isometry3d::Identity()));
  CHECK(set.near(make_transform(14, kZ, {0.29, 0, 0})));
  CHECK_FALSE(set.near(make_transform(16, kZ, {0, 0, 0})));
  CHECK_FALSE(set.near(make_transform(0, kZ, {0.31, 0, 0})));
  set.add(keyframe_at(2, make_transform(90, kZ, {0, 0, 0})));
  CHECK(set.near(make_transform(80, kZ, {0, 0, 0})));
  // merged at the final poses (view 1 is not a keyframe), one voxel per wall point
  const std::vector<Eigen::Isometry3d> poses{Eigen::Isometry3d::Identity(), Eigen::Isometry3d::Identity(),
                                             make_transform(0, kZ, {0, 0, 10})};
  const Cloud::Ptr model = set.merge(poses, 0.01);
  CHECK(model->size() == 2 * 21 * 21);
  CHECK(set.empty());
}

TEST_CASE("loop candidates are the oldest overlapping keyframes at least 4 views back, at most 2") {
  SequenceOptions o;  // loop_min_separation 4, loop_min_overlap 0.3, loop_max_candidates 2
  KeyframeSet set(15, 0.3);
  const Eigen::Isometry3d I = Eigen::Isometry3d::Identity();
  set.add(keyframe_at(0, make_transform(180, kY, {0, 0, 0})));  // faces away: no overlap
  set.add(keyframe_at(1, I));
  set.add(keyframe_at(2, I));
  set.add(keyframe_at(3, I));
  set.add(keyframe_at(6, I));  // too recent for view 8
  const Frustum f = frustum_of(*wall());
  const auto c = loop_candidates(set, 8, f, I, o);
  REQUIRE(c.size() == 2);
  CHECK(c[0].first == 1);  // positions in the set, the oldest first
  CHECK(c[1].first == 2);
  CHECK(c[0].second == Approx(1));
  o.loop_max_candidates = 5;
  CHECK(loop_candidates(set, 8, f, I, o).size() == 3);
  o.loop_min_separation = 8;
  CHECK(loop_candidates(set, 8, f, I, o).empty());
}

TEST_CASE("a loop registration passes fitness, RMSE and agreement with odometry, else says which failed") {
  SequenceOptions o;  // loop_min_fitness 0.4, loop_max_rmse_res 1.5, 20 degrees, 0.5 m
  const double res = 0.01;
  const Eigen::Isometry3d predicted = make_transform(30, kZ, {1, 0, 0});
  PairResult r;
  r.T_target_source = predicted * make_transform(5, kZ, {0.1, 0, 0});
  r.converged = true;
  r.fitness = 0.5;
  r.inlier_rmse = 0.012;
  std::string why;
  CHECK(loop_passes(r, predicted, o, res, why));
  CHECK(why.empty());
  auto fails = [&](PairResult x, const std::string& expected) {
    std::string w;
    CHECK_FALSE(loop_passes(x, predicted, o, res, w));
    CHECK_THAT(w, Contains(expected));
  };
  PairResult x = r;
  x.converged = false;
  x.reason = "no inliers";
  fails(x, "registration failed: no inliers");
  x = r;
  x.fitness = 0.39;
  fails(x, "fitness 0.390000 < 0.400000");
  x = r;
  x.inlier_rmse = 0.016;  // > 1.5 x 1 cm
  fails(x, "inlier RMSE 0.016000 m > 0.015000 m");
  x = r;
  x.T_target_source = predicted * make_transform(21, kZ, {0, 0, 0});
  fails(x, "disagrees with odometry by 21.0");
  x = r;
  x.T_target_source = predicted * make_transform(0, kZ, {0.51, 0, 0});
  fails(x, "disagrees with odometry by 0.51");
}

TEST_CASE("the last view still needs keyframe 0 as a candidate unless an edge or a candidate joins them") {
  SequenceResult r;
  r.views.resize(10);
  CHECK(needs_closing_candidate(r, 9));
  LoopCandidate c;
  c.target = 0;
  c.source = 8;  // another view
  r.loop_candidates.push_back(c);
  CHECK(needs_closing_candidate(r, 9));
  r.loop_candidates.back().source = 9;  // tried (whether accepted or not)
  CHECK_FALSE(needs_closing_candidate(r, 9));
  r.loop_candidates.clear();
  PoseGraphEdge e;
  e.target = 0;
  e.source = 9;
  r.edges.push_back(e);  // an odometry edge does not count
  CHECK(needs_closing_candidate(r, 9));
  r.edges.back().kind = EdgeKind::Loop;
  CHECK_FALSE(needs_closing_candidate(r, 9));
}
