#pragma once
// The pose graph (DESIGN 6b): nodes are the views' T_world_frame, edges the
// registrations between them (odometry and verified loop closures), optimised with
// Ceres under a robust loss on the loop edges.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstddef>
#include <string>
#include <vector>

#include "reglab/types.hpp"

namespace reglab {

struct PairResult;  // reglab/engine/pipeline.hpp

using Matrix6d = Eigen::Matrix<double, 6, 6>;

// Open3D's get_information_matrix_from_point_clouds: for each source point p,
// T_target_source p's nearest target point q within max_distance adds J^T J,
// J = [-[q]x | I], parameters (rx, ry, rz, tx, ty, tz) of a left perturbation in
// the target frame. `pairs` receives the number of correspondences.
Matrix6d information_from_clouds(const Cloud& source, const Cloud& target, const Eigen::Isometry3d& T_target_source,
                                 double max_distance, size_t* pairs = nullptr);

// The information of a registration's edge: the refiner's own matrix when it
// reported one (RefineResult::information, not all zero), else
// information_from_clouds(source, target, T_target_source, max_distance).
Matrix6d edge_information(const PairResult& registration, const Cloud& source, const Cloud& target,
                          const Eigen::Isometry3d& T_target_source, double max_distance);

enum class EdgeKind { Odometry, Loop };

struct PoseGraphEdge {
  size_t target = 0, source = 0;  // node indices; the measurement maps source into target
  Eigen::Isometry3d T_target_source = Eigen::Isometry3d::Identity();
  Matrix6d information = Matrix6d::Identity();  // (rx, ry, rz, tx, ty, tz), as information_from_clouds
  EdgeKind kind = EdgeKind::Odometry;
  bool robust = false;  // Cauchy loss on this edge (loop closures)
  double strength = 1;  // multiplies the normalised information (a failed view's guess edge is weak)
  bool active = true;   // false after pruning
  // filled by optimise_pose_graph: whitened residual norm after optimisation and
  // the robust loss's weight on it (1 for a non-robust edge)
  double residual = 0, weight = 1;
  std::string note;  // why pruned, or how it was verified
};

struct PoseGraphOptions {
  // Residuals are whitened by information / (pairs * sigma^2): an edge whose
  // displacement is sigma counts 1. sigma is the registration accuracy.
  double sigma_m = 0.01;
  // robust loss scale and pruning threshold, in multiples of the typical residual
  // (the median of the non-robust edges', at least 1 = sigma)
  double cauchy_scale = 1.0;
  double prune_residual = 3.0;     // robust edges left above this are dropped and the graph re-solved
  int max_iterations = 100;
};

struct PoseGraphSummary {
  int iterations = 0;
  double initial_cost = 0, final_cost = 0;
  size_t pruned = 0;
  double typical_residual = 1;  // median odometry residual (>= 1), the yardstick of the loss and pruning
  bool converged = false;
  std::string report;  // Ceres' brief report
};

// Optimises `poses` (T_world_node, node 0 fixed) over the active edges with Ceres.
// Each edge's information is divided by its translation block's mean diagonal (the
// number of pairs, for a matrix from correspondences), so the residual is the
// point displacement the pose error causes, and whitened by sigma: only the
// matrix's shape (which directions the geometry constrains) weights an edge. Robust
// edges get a Cauchy loss; afterwards robust edges whose residual exceeds
// prune_residual are deactivated and the graph is solved again.
PoseGraphSummary optimise_pose_graph(std::vector<Eigen::Isometry3d>& poses, std::vector<PoseGraphEdge>& edges,
                                     const PoseGraphOptions& options = {});

// `information` with all but a `keep` share of its information along the twist
// `motion` removed: a rank-one downdate, I - (1 - keep) (I m)(I m)^T / (m^T I m).
// m^T I' m = keep m^T I m; motions I-orthogonal to m keep theirs; I' stays
// positive semi-definite for keep in [0, 1]. Unchanged when m^T I m is not positive.
Matrix6d without_motion(const Matrix6d& information, const Eigen::Matrix<double, 6, 1>& motion, double keep);

// A twist (rx, ry, rz, tx, ty, tz), a left perturbation in frame A, expressed in
// frame B, given T_BA (maps A's points into B): w_B = R w_A, t_B = R t_A + t x w_B.
Eigen::Matrix<double, 6, 1> twist_in_frame(const Eigen::Isometry3d& T_BA, const Eigen::Matrix<double, 6, 1>& twist_A);

}  // namespace reglab
