// Pose graph: Ceres Solver over T_world_node (translation + Eigen quaternion per
// node, as Ceres' pose_graph_3d example), with the edge error in the
// parametrisation of Open3D's information matrix so ICP's correspondences weight
// the edges directly.
#include <ceres/ceres.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>

#include "reglab/errors.hpp"
#include "reglab/information.hpp"
#include "reglab/nearest.hpp"
#include "reglab/engine/pipeline.hpp"
#include "reglab/engine/sequence/pose_graph.hpp"
#include "reglab/threads.hpp"

namespace reglab {

Matrix6d information_from_clouds(const Cloud& source, const Cloud& target, const Eigen::Isometry3d& T, double max_distance,
                                 size_t* pairs) {
  Matrix6d info = Matrix6d::Zero();
  if (pairs) *pairs = 0;
  const NearestNeighbours tree(target);
  if (tree.size() == 0) return info;
  const Eigen::Matrix3f R = T.linear().cast<float>();
  const Eigen::Vector3f t = T.translation().cast<float>();
  std::vector<Eigen::Vector3f> queries;
  queries.reserve(source.size());
  for (const auto& p : source.points)
    if (std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z)) queries.push_back(R * p.getVector3fMap() + t);
  std::vector<int> index;
  std::vector<float> sq;
  tree.nearest(queries, index, sq, std::max(1, thread_budget()));
  const float max_sq = static_cast<float>(max_distance * max_distance);
  size_t n = 0;
  // in query order: the sum is the same for any thread count
  for (size_t i = 0; i < queries.size(); ++i) {
    if (index[i] < 0 || sq[i] > max_sq) continue;
    add_point_information(info, target.points[static_cast<size_t>(index[i])].getVector3fMap().cast<double>());
    ++n;
  }
  if (pairs) *pairs = n;
  return info;
}

Matrix6d edge_information(const PairResult& r, const Cloud& source, const Cloud& target, const Eigen::Isometry3d& T,
                          double max_distance) {
  if (r.refine && r.refine->information.cwiseAbs().maxCoeff() > 0) return r.refine->information;
  return information_from_clouds(source, target, T, max_distance);
}

Matrix6d without_motion(const Matrix6d& information, const Eigen::Matrix<double, 6, 1>& motion, double keep) {
  const Eigen::Matrix<double, 6, 1> Im = information * motion;
  const double s = motion.dot(Im);
  if (!(s > 0) || !std::isfinite(s)) return information;
  const double k = std::clamp(keep, 0.0, 1.0);
  Matrix6d out = information - (1 - k) * (Im * Im.transpose()) / s;
  return 0.5 * (out + out.transpose());  // symmetric to the last bit
}

Eigen::Matrix<double, 6, 1> twist_in_frame(const Eigen::Isometry3d& T_BA, const Eigen::Matrix<double, 6, 1>& twist_A) {
  Eigen::Matrix<double, 6, 1> out;
  const Eigen::Vector3d w = T_BA.linear() * twist_A.head<3>();
  out << w, T_BA.linear() * twist_A.tail<3>() + T_BA.translation().cross(w);
  return out;
}

namespace {

// Residual of one edge: E = (T_a^-1 T_b) T_ab^-1 = exp(xi), xi = (2 vec(q_E), t_E),
// whitened by the upper Cholesky factor of the edge's normalised information.
struct EdgeCost {
  EdgeCost(const Eigen::Isometry3d& T_ab, const Matrix6d& sqrt_info)
      : q_m_inv_(Eigen::Quaterniond(T_ab.linear()).conjugate()), t_m_(T_ab.translation()), sqrt_info_(sqrt_info) {}

  template <class T>
  bool operator()(const T* pa, const T* qa, const T* pb, const T* qb, T* out) const {
    using V3 = Eigen::Matrix<T, 3, 1>;
    const Eigen::Map<const V3> p_a(pa), p_b(pb);
    const Eigen::Map<const Eigen::Quaternion<T>> q_a(qa), q_b(qb);
    const Eigen::Quaternion<T> q_a_inv = q_a.conjugate();
    const Eigen::Quaternion<T> q_ab = q_a_inv * q_b;
    const V3 p_ab = q_a_inv * (p_b - p_a);
    const Eigen::Quaternion<T> q_e = q_ab * q_m_inv_.cast<T>();
    const V3 t_e = p_ab - q_e * t_m_.cast<T>();
    Eigen::Matrix<T, 6, 1> xi;
    const T sign = q_e.w() < T(0) ? T(-2) : T(2);
    xi.template head<3>() = sign * q_e.vec();
    xi.template tail<3>() = t_e;
    Eigen::Map<Eigen::Matrix<T, 6, 1>> r(out);
    r = sqrt_info_.cast<T>() * xi;
    return true;
  }

  Eigen::Quaterniond q_m_inv_;
  Eigen::Vector3d t_m_;
  Matrix6d sqrt_info_;
};

Matrix6d whitening(const PoseGraphEdge& e, double sigma) {
  Matrix6d info = e.information;
  const double scale = (info(3, 3) + info(4, 4) + info(5, 5)) / 3.0;
  if (!(scale > 0) || !info.allFinite()) info = Matrix6d::Identity();
  else info /= scale;
  info += 1e-6 * Matrix6d::Identity();  // a plane leaves directions unconstrained: keep it positive definite
  info *= e.strength / (sigma * sigma);
  const Eigen::LLT<Matrix6d> llt(info);
  if (llt.info() != Eigen::Success) return std::sqrt(e.strength) / sigma * Matrix6d::Identity();
  return llt.matrixU();
}

struct Node {
  double p[3];
  double q[4];  // x, y, z, w (Eigen's storage order)
};

Node to_node(const Eigen::Isometry3d& T) {
  Node n{};
  const Eigen::Quaterniond q(T.linear());
  for (int i = 0; i < 3; ++i) n.p[i] = T.translation()[i];
  n.q[0] = q.x();
  n.q[1] = q.y();
  n.q[2] = q.z();
  n.q[3] = q.w();
  return n;
}

Eigen::Isometry3d from_node(const Node& n) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::Quaterniond(n.q[3], n.q[0], n.q[1], n.q[2]).normalized().toRotationMatrix();
  T.translation() = Eigen::Vector3d(n.p[0], n.p[1], n.p[2]);
  return T;
}

double edge_residual(const PoseGraphEdge& e, const std::vector<Node>& nodes, double sigma) {
  const EdgeCost cost(e.T_target_source, whitening(e, sigma));
  double r[6];
  cost(nodes[e.target].p, nodes[e.target].q, nodes[e.source].p, nodes[e.source].q, r);
  return Eigen::Map<Eigen::Matrix<double, 6, 1>>(r).norm();
}

ceres::Solver::Summary solve(std::vector<Node>& nodes, const std::vector<PoseGraphEdge>& edges,
                             const PoseGraphOptions& o, double cauchy_scale) {
  ceres::Problem problem;
  auto* manifold = new ceres::EigenQuaternionManifold;
  for (const auto& e : edges) {
    if (!e.active) continue;
    auto* cost = new ceres::AutoDiffCostFunction<EdgeCost, 6, 3, 4, 3, 4>(
        new EdgeCost(e.T_target_source, whitening(e, o.sigma_m)));
    ceres::LossFunction* loss = e.robust ? new ceres::CauchyLoss(cauchy_scale) : nullptr;
    problem.AddResidualBlock(cost, loss, nodes[e.target].p, nodes[e.target].q, nodes[e.source].p, nodes[e.source].q);
  }
  for (auto& n : nodes)
    if (problem.HasParameterBlock(n.q)) problem.SetManifold(n.q, manifold);
  // one manifold for all quaternions (the problem deletes it once), as pose_graph_3d
  if (problem.HasParameterBlock(nodes[0].p)) {
    problem.SetParameterBlockConstant(nodes[0].p);
    problem.SetParameterBlockConstant(nodes[0].q);
  }
  ceres::Solver::Options options;
  options.max_num_iterations = o.max_iterations;
  options.linear_solver_type = ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::SUITE_SPARSE) ||
                                       ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::EIGEN_SPARSE)
                                   ? ceres::SPARSE_NORMAL_CHOLESKY
                                   : ceres::DENSE_QR;
  options.logging_type = ceres::SILENT;
  options.minimizer_progress_to_stdout = false;
  options.num_threads = std::max(1, thread_budget());
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);
  return summary;
}

}  // namespace

PoseGraphSummary optimise_pose_graph(std::vector<Eigen::Isometry3d>& poses, std::vector<PoseGraphEdge>& edges,
                                     const PoseGraphOptions& o) {
  PoseGraphSummary s;
  if (poses.size() < 2 || edges.empty()) return s;
  if (!(o.sigma_m > 0)) throw InputError("the pose graph's sigma must be positive", "give sigma_m > 0");
  for (const auto& e : edges)
    if (e.target >= poses.size() || e.source >= poses.size())
      throw InputError("a pose-graph edge names node " + std::to_string(std::max(e.target, e.source)) + " of " +
                           std::to_string(poses.size()),
                       "give edges between existing nodes");
  std::vector<Node> nodes;
  for (const auto& T : poses) nodes.push_back(to_node(T));
  const std::vector<Node> initial = nodes;
  // Graduated non-convexity: a loop edge that closes a drifted loop starts with a
  // residual far in the Cauchy tail and would be ignored from the first step. The
  // scale starts above every initial loop residual (the problem is then nearly
  // least squares) and shrinks to cauchy_scale, each stage from the last one's
  // solution: the consistent loops converge together, an inconsistent one is left
  // alone with a large residual.
  double start = o.cauchy_scale;
  for (const auto& e : edges)
    if (e.active && e.robust) start = std::max(start, edge_residual(e, nodes, o.sigma_m));
  // The odometry's own inconsistency sets the yardstick: after the first, nearly
  // least-squares stage, the median residual of the non-robust edges says how far
  // edges that are all right disagree; the final Cauchy scale and the pruning
  // threshold are multiples of it (at least of 1, i.e. sigma).
  double typical = 1;
  auto graduated = [&](std::vector<Node>& n) {
    ceres::Solver::Summary last;
    int iterations = 0;
    double initial_cost = -1;
    double floor = o.cauchy_scale * typical;
    for (double scale = std::max(start, floor);; scale = std::max(floor, scale / 4)) {
      last = solve(n, edges, o, scale);
      if (initial_cost < 0) {
        initial_cost = last.initial_cost;
        std::vector<double> r;
        for (const auto& e : edges)
          if (e.active && !e.robust) r.push_back(edge_residual(e, n, o.sigma_m));
        if (!r.empty()) {
          std::nth_element(r.begin(), r.begin() + static_cast<long>(r.size() / 2), r.end());
          typical = std::max(typical, r[r.size() / 2]);
          floor = o.cauchy_scale * typical;
        }
      }
      iterations += static_cast<int>(last.iterations.size());
      if (scale <= floor) break;
    }
    s.initial_cost = initial_cost;
    return std::make_pair(last, iterations);
  };
  auto [summary, iterations] = graduated(nodes);
  // a wrong loop edge the robust loss has outvoted keeps a large residual: drop it
  // and solve again from the initial poses, so it leaves no trace
  for (auto& e : edges) {
    if (!e.active || !e.robust) continue;
    const double r = edge_residual(e, nodes, o.sigma_m);
    if (r > o.prune_residual * typical) {
      e.active = false;
      e.residual = r;
      e.note = "pruned: residual " + std::to_string(r) + " > " + std::to_string(o.prune_residual * typical) +
               " after optimisation (inconsistent with the other edges)";
      ++s.pruned;
    }
  }
  if (s.pruned > 0) {
    nodes = initial;
    const double first_cost = s.initial_cost;
    auto again = graduated(nodes);
    summary = again.first;
    iterations += again.second;
    s.initial_cost = first_cost;
  }
  for (auto& e : edges) {
    if (!e.active) continue;
    e.residual = edge_residual(e, nodes, o.sigma_m);
    const double a2 = o.cauchy_scale * typical * o.cauchy_scale * typical;
    e.weight = e.robust ? 1.0 / (1.0 + e.residual * e.residual / a2) : 1.0;
  }
  for (size_t i = 0; i < poses.size(); ++i) poses[i] = from_node(nodes[i]);
  s.iterations = iterations;
  s.final_cost = summary.final_cost;
  s.converged = summary.termination_type == ceres::CONVERGENCE;
  s.report = summary.BriefReport();
  s.typical_residual = typical;
  spdlog::info("pose graph: {} nodes, {} edges, {} pruned (typical odometry residual {:.3g}); {}", poses.size(),
               edges.size(), s.pruned, typical, s.report);
  return s;
}

}  // namespace reglab
