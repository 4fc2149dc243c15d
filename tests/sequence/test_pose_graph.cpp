// The pose graph: Open3D's information matrix, loop closure removing an injected
// odometry drift, and a wrong loop edge that the robust loss and pruning defuse.
#include <Eigen/Eigenvalues>

#include "reglab/cloud.hpp"
#include "reglab/metrics.hpp"
#include "reglab/engine/sequence.hpp"
#include "reglab/synthetic.hpp"
#include "test_support.hpp"

using namespace reglab;

TEST_CASE("information_from_clouds sums J^T J over the target points of the correspondences") {
  Cloud source, target;
  auto add = [](Cloud& c, float x, float y, float z) {
    Point p;
    p.x = x;
    p.y = y;
    p.z = z;
    c.push_back(p);
  };
  add(target, 1, 2, 3);
  add(target, 10, 0, 0);
  // the source point 1 cm from (1, 2, 3) corresponds; the one 1 m from (10, 0, 0) does not
  add(source, 1.01f, 2, 3);
  add(source, 11, 0, 0);
  size_t pairs = 0;
  const Matrix6d I = information_from_clouds(source, target, Eigen::Isometry3d::Identity(), 0.05, &pairs);
  CHECK(pairs == 1);
  // q = (1, 2, 3): J = [[0, z, -y, 1, 0, 0], [-z, 0, x, 0, 1, 0], [y, -x, 0, 0, 0, 1]]
  CHECK(I(0, 0) == Approx(13));  // y^2 + z^2
  CHECK(I(1, 1) == Approx(10));  // x^2 + z^2
  CHECK(I(2, 2) == Approx(5));   // x^2 + y^2
  CHECK(I(0, 1) == Approx(-2));  // -x y
  CHECK(I(0, 4) == Approx(-3));  // -z
  CHECK(I(1, 3) == Approx(3));   // z
  CHECK(I(2, 3) == Approx(-2));  // -y
  CHECK(I(3, 3) == Approx(1));
  CHECK(I(3, 4) == Approx(0).margin(1e-12));
  CHECK((I - I.transpose()).norm() == Approx(0).margin(1e-9));
  // the transform applies to the source: moved 1 m back along x, the far point matches instead
  const Matrix6d J = information_from_clouds(source, target, make_transform(0, Eigen::Vector3d::UnitZ(), {-1, 0, 0}), 0.05, &pairs);
  CHECK(pairs == 1);
  CHECK(J(1, 1) == Approx(100));  // q = (10, 0, 0)
}

namespace {
// Twelve views of a 360-degree pan on a 50 cm lever arm; odometry measured with a
// systematic error of 1 degree and 2 mm per step.
struct Graph {
  std::vector<Eigen::Isometry3d> truth, poses;
  std::vector<PoseGraphEdge> edges;
};

Graph drifting_pan() {
  Graph g;
  const int n = 12;
  for (int k = 0; k < n; ++k)
    g.truth.push_back(make_transform(30.0 * k, Eigen::Vector3d::UnitZ(), {0, 0, 1.4}) *
                      make_transform(0, Eigen::Vector3d::UnitZ(), {0.5, 0, 0}));
  // a room-sized cloud gives a realistic, well-conditioned information matrix
  // seen 2 m ahead (along x, the direction the pan's views face at yaw 0)
  auto scene = make_synthetic_scene({0.05});
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const auto& p : scene->points) centroid += p.getVector3fMap().cast<double>();
  centroid /= static_cast<double>(scene->size());
  scene = transformed(*scene, make_transform(0, Eigen::Vector3d::UnitZ(), Eigen::Vector3d(2, 0, 0) - centroid));
  size_t pairs = 0;
  const Matrix6d info = information_from_clouds(*scene, *scene, Eigen::Isometry3d::Identity(), 0.01, &pairs);
  REQUIRE(pairs > 100);
  const Eigen::Isometry3d bias = make_transform(1, Eigen::Vector3d(0.2, 0.1, 1).normalized(), {0.002, 0.001, 0});
  g.poses.push_back(g.truth[0]);
  for (int k = 1; k < n; ++k) {
    PoseGraphEdge e;
    e.target = k - 1;
    e.source = k;
    e.T_target_source = g.truth[k - 1].inverse() * g.truth[k] * bias;
    e.information = info;
    g.edges.push_back(e);
    g.poses.push_back(g.poses.back() * e.T_target_source);
  }
  for (auto [t, s] : std::vector<std::pair<int, int>>{{0, 11}, {0, 10}, {1, 11}}) {
    PoseGraphEdge e;
    e.target = t;
    e.source = s;
    e.T_target_source = g.truth[t].inverse() * g.truth[s];
    e.information = info;
    e.kind = EdgeKind::Loop;
    e.robust = true;
    g.edges.push_back(e);
  }
  return g;
}

}  // namespace

TEST_CASE("loop closure removes an injected odometry drift") {
  Graph g = drifting_pan();
  const TrajectoryMetrics before = trajectory_metrics(g.poses, g.truth);
  INFO("odometry: ATE " << before.ate_rmse_m << " m, final rotation drift " << before.final_rotation_drift_deg << " deg");
  REQUIRE(before.final_rotation_drift_deg > 8);  // 11 steps of 1 degree
  REQUIRE(before.ate_rmse_m > 0.015);
  const PoseGraphSummary s = optimise_pose_graph(g.poses, g.edges, {});
  const TrajectoryMetrics after = trajectory_metrics(g.poses, g.truth);
  INFO("pose graph: ATE " << after.ate_rmse_m << " m, final rotation drift " << after.final_rotation_drift_deg
                          << " deg, max rotation error " << *std::max_element(after.rotation_error_deg.begin(), after.rotation_error_deg.end()) << " deg; " << s.report);
  CHECK(s.pruned == 0);
  for (const auto& e : g.edges) CHECK(e.active);
  // 11 degrees of drift become about one: the cycle's 13 edges share the 11-degree
  // inconsistency (about 0.85 degree each, least squares with equal weights). Camera
  // positions are not asserted: the information matrix weighs map (point)
  // displacement, and with a bias this large it buys map consistency with position.
  CHECK(after.final_rotation_drift_deg < 1.5);
  CHECK(after.final_rotation_drift_deg < 0.15 * before.final_rotation_drift_deg);
  CHECK(*std::max_element(after.rotation_error_deg.begin(), after.rotation_error_deg.end()) < 2.0);
  CHECK(after.rpe_rotation_rmse_deg < 1.2);  // the injected per-step error is 1 degree
}

TEST_CASE("a wrong loop edge is pruned and does not wreck the trajectory") {
  Graph good = drifting_pan();
  optimise_pose_graph(good.poses, good.edges, {});
  const double good_ate = trajectory_metrics(good.poses, good.truth).ate_rmse_m;

  auto with_wrong_edge = [](bool robust) {
    Graph g = drifting_pan();
    PoseGraphEdge wrong;  // a mismatched revisit: 25 degrees and 40 cm off
    wrong.target = 2;
    wrong.source = 8;
    wrong.T_target_source = g.truth[2].inverse() * g.truth[8] * make_transform(25, Eigen::Vector3d::UnitZ(), {0.4, 0, 0});
    wrong.information = g.edges.front().information;
    wrong.kind = EdgeKind::Loop;
    wrong.robust = robust;
    g.edges.push_back(wrong);
    optimise_pose_graph(g.poses, g.edges, {});
    return g;
  };
  const Graph robust = with_wrong_edge(true);
  const TrajectoryMetrics m = trajectory_metrics(robust.poses, robust.truth);
  INFO("ATE with the wrong edge " << m.ate_rmse_m << " m, without " << good_ate << " m");
  CHECK((!robust.edges.back().active || robust.edges.back().weight < 0.05));
  for (size_t i = 0; i + 1 < robust.edges.size(); ++i) CHECK(robust.edges[i].active);  // the right loops stay
  CHECK(m.ate_rmse_m < 1.2 * good_ate + 0.002);
  CHECK(m.final_rotation_drift_deg < 1.5);
  // without the robust loss the same edge bends the trajectory: the loss is what protects it
  const Graph plain = with_wrong_edge(false);
  const TrajectoryMetrics p = trajectory_metrics(plain.poses, plain.truth);
  INFO("ATE with the wrong edge and no robust loss " << p.ate_rmse_m << " m");
  CHECK(p.ate_rmse_m > 2 * m.ate_rmse_m);
}

TEST_CASE("without_motion removes the information along one motion and keeps the rest, hand-computed") {
  Matrix6d I = Matrix6d::Zero();
  I.diagonal() << 1, 2, 3, 4, 5, 6;
  Eigen::Matrix<double, 6, 1> tx = Eigen::Matrix<double, 6, 1>::Unit(3);
  // along a principal axis: that diagonal entry times keep, nothing else changes
  const Matrix6d a = without_motion(I, tx, 0.01);
  Matrix6d expected = I;
  expected(3, 3) = 0.04;
  CHECK((a - expected).norm() < 1e-12);
  // a motion mixing a rotation and a translation (scale is irrelevant: m and 7m agree)
  Eigen::Matrix<double, 6, 1> m;
  m << 0, 0, 1, 1, 0, 0;
  const Matrix6d b = without_motion(I, 7 * m, 0.1);
  CHECK(m.dot(b * m) == Approx(0.1 * m.dot(I * m)));  // 0.1 * (3 + 4)
  // a motion I-orthogonal to m keeps its information: v = (0, 0, 4, -3, 0, 0), v^T I m = 12 - 12 = 0
  Eigen::Matrix<double, 6, 1> v;
  v << 0, 0, 4, -3, 0, 0;
  CHECK(v.dot(b * v) == Approx(v.dot(I * v)));
  CHECK(b(0, 0) == 1);
  CHECK(b(5, 5) == 6);
  const Eigen::SelfAdjointEigenSolver<Matrix6d> eig(b);
  CHECK(eig.eigenvalues().minCoeff() > -1e-12);  // still positive semi-definite
  CHECK(without_motion(I, Eigen::Matrix<double, 6, 1>::Zero(), 0.1) == I);  // no motion: unchanged
}

TEST_CASE("twist_in_frame: a turn about the origin of A is a turn about A's origin seen from B, hand-computed") {
  // A's origin sits at (5, 0, 0) in B: a turn about A's z axis is, in B, the turn
  // about the line x = 5, y = 0: w = (0, 0, 1), t = -w x (5, 0, 0) = (0, -5, 0)
  Eigen::Isometry3d T_BA = Eigen::Isometry3d::Identity();
  T_BA.translation() = Eigen::Vector3d(5, 0, 0);
  Eigen::Matrix<double, 6, 1> turn, expected;
  turn << 0, 0, 1, 0, 0, 0;
  expected << 0, 0, 1, 0, -5, 0;
  CHECK((twist_in_frame(T_BA, turn) - expected).norm() < 1e-12);
  // any frame: a point's velocity under the twist, mapped by R, is its velocity in B
  const Eigen::Isometry3d T = make_transform(37, Eigen::Vector3d(1, 2, 3).normalized(), {0.3, -1.2, 2.0});
  Eigen::Matrix<double, 6, 1> xi;
  xi << 0.1, -0.4, 0.2, 0.7, 0.05, -0.3;
  const Eigen::Matrix<double, 6, 1> xb = twist_in_frame(T, xi);
  for (const Eigen::Vector3d& x : {Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(-2, 3, 0.5)}) {
    const Eigen::Vector3d in_a = xi.head<3>().cross(x) + xi.tail<3>();
    const Eigen::Vector3d in_b = xb.head<3>().cross(T * x) + xb.tail<3>();
    CHECK((T.linear() * in_a - in_b).norm() < 1e-12);
  }
}

TEST_CASE("an odometry edge without information along a slide lets a loop closure move it there") {
  // three views along a corridor: 0 -> 1 measured right, 1 -> 2 measured 5 cm off
  // along x (a slide along a wall the pairs could not see); the loop edge 0 -> 2 is right
  std::vector<Eigen::Isometry3d> truth;
  for (int k = 0; k < 3; ++k) truth.push_back(make_transform(0, Eigen::Vector3d::UnitZ(), {0.3 * k, 0, 0}));
  Graph g = drifting_pan();  // for a realistic information matrix
  const Matrix6d info = g.edges.front().information;
  auto solve = [&](bool downdated) {
    std::vector<PoseGraphEdge> edges(3);
    edges[0].target = 0, edges[0].source = 1, edges[0].T_target_source = truth[0].inverse() * truth[1];
    edges[1].target = 1, edges[1].source = 2;
    edges[1].T_target_source = truth[1].inverse() * truth[2] * make_transform(0, Eigen::Vector3d::UnitZ(), {0.05, 0, 0});
    edges[2].target = 0, edges[2].source = 2, edges[2].T_target_source = truth[0].inverse() * truth[2];
    edges[2].kind = EdgeKind::Loop;
    edges[2].robust = true;
    for (auto& e : edges) e.information = info;
    if (downdated) edges[1].information = without_motion(info, Eigen::Matrix<double, 6, 1>::Unit(3), 0.001);
    std::vector<Eigen::Isometry3d> poses = {truth[0], truth[1], truth[1] * edges[1].T_target_source};
    optimise_pose_graph(poses, edges, {});
    return translation_error_m(poses[2], truth[2]);
  };
  const double plain = solve(false), downdated = solve(true);
  INFO("view 2 off by " << plain << " m with the full information, " << downdated << " m without it along x");
  CHECK(plain > 0.015);    // the loop and the slid edge share the 5 cm
  CHECK(downdated < 0.003);  // the loop edge moves it, alone
}
