#pragma once
// The one ICP loop (issue 8.3) behind every refiner plugin: the plugins choose an
// estimator, the loop does everything else the same way for all of them, so that
// comparing point-to-point with point-to-plane compares the estimators only.
//
// Each iteration: move the source by the current estimate, pair every source
// point with its nearest target point (one batched NearestNeighbours search),
// reject pairs (farther than max_correspondence_distance; optionally not
// reciprocal nearest neighbours, or normals more than max_normal_angle apart),
// weight the rest with an optional robust kernel, sum the estimator's statistics
// in fixed chunks (bit-identical for any thread count, support/parallel.hpp),
// solve for the increment, apply it on the left, and test the criteria.
//
// After the loop, at the final estimate: fitness and inlier RMSE (Open3D's
// evaluate_registration), the information matrix and count of the final
// correspondences (RefineResult), and the credibility checks of issue 10 — a
// registration that ran but is not credible is reported as not converged with
// the reason:
// - fitness below min_fitness (the source mostly lands where the target is not);
// - degenerate geometry: the smallest eigenvalue of the point-to-plane normal
//   equations of the final pairs, relative to the largest, below
//   degeneracy_threshold (a plane slides within itself, a line along and about
//   itself). The point-to-plane system is the test for point-to-point too: pairs
//   found by nearest neighbour on a smooth surface constrain only the normal
//   direction, whatever the estimator (Gelfand et al. 2003). The reason says how
//   far the refinement moved along that motion. Measured on the partial-overlap
//   bench: neither that distance nor the coarse alignment's evidence separates
//   right answers on weak geometry from wrong ones (bench/partial_overlap.py
//   prints the verdict against the truth), so a degenerate result stays not
//   converged even after a coarse alignment.
#include <Eigen/Geometry>
#include <array>
#include <memory>
#include <string>

#include "reglab/params.hpp"
#include "reglab/types.hpp"

namespace reglab::support {

enum class RobustKernel { None, Huber, Tukey };

// One set of convergence criteria with one meaning for every estimator.
struct IcpCriteria {
  long max_iterations = 50;
  // Stop when the increment's squared translation (m^2) and squared rotation
  // angle (rad^2) are both below this.
  double transformation_epsilon = 1e-10;
  // Stop when the correspondences' RMSE changes by at most this fraction.
  double relative_rmse = 1e-6;
  // Reaching max_iterations counts as converged unless this is set (as PCL).
  bool fail_after_max_iterations = false;
};

struct IcpOptions {
  double max_correspondence_distance = 0.03;  // m
  bool reciprocal = false;
  double max_normal_angle = 0;  // rad; 0 = no normal-compatibility test
  RobustKernel kernel = RobustKernel::None;
  double kernel_scale = 0.01;  // m: Huber's corner, Tukey's cut-off
  IcpCriteria criteria;
  double min_fitness = 0.2;
  double degeneracy_threshold = 1e-2;
  // When the ratio is below the threshold: ICP is restarted from the result moved
  // this far (m of displacement at the pairs) either way along the weakest motion;
  // when both restarts come back to within a third of it, the pairs do fix that
  // motion (weakly, but to a single minimum) and the result stands. 0 = no probe.
  double degeneracy_probe = 0;
  int threads = 1;
};

// What an estimator sums over the pairs of one iteration: a fixed-size vector
// of doubles, so that the loop can sum it in fixed chunks.
struct IcpStatistics {
  static constexpr int kSize = 48;
  std::array<double, kSize> v{};
  IcpStatistics& operator+=(const IcpStatistics& o) {
    for (int i = 0; i < kSize; ++i) v[static_cast<size_t>(i)] += o.v[static_cast<size_t>(i)];
    return *this;
  }
};

// An estimator strategy. Points arrive relative to a fixed reference point of
// the target (the loop's choice, for floating-point conditioning); the increment
// is expressed in the same coordinates. Room for GICP (covariances per point),
// coloured and symmetric ICP: they need per-point data the loop would pass the
// same way it passes the target normal.
class IcpEstimator {
 public:
  virtual ~IcpEstimator() = default;
  virtual const char* name() const = 0;
  virtual bool needs_target_normals() const = 0;
  // Fewest pairs the estimate needs.
  virtual long min_pairs() const = 0;
  // The residual the robust kernel weighs (metres).
  virtual double residual(const Eigen::Vector3d& p, const Eigen::Vector3d& q, const Eigen::Vector3d& n) const = 0;
  // Adds the pair (moved source p, target q with normal n) with weight w.
  virtual void add(const Eigen::Vector3d& p, const Eigen::Vector3d& q, const Eigen::Vector3d& n, double w,
                   IcpStatistics& s) const = 0;
  // The increment from the summed statistics; false when it is undetermined.
  virtual bool solve(const IcpStatistics& s, Eigen::Isometry3d& increment) const = 0;
};

// Closed form of the weighted least-squares rigid motion (Horn 1987, Umeyama 1991; Kabsch's SVD).
std::unique_ptr<IcpEstimator> point_to_point_estimator();
// Linearised least squares of the distances to the target tangent planes (Chen & Medioni 1992, Low 2004).
std::unique_ptr<IcpEstimator> point_to_plane_estimator();

// The parameter table every ICP refiner plugin declares (one table, one meaning).
ParamTable icp_param_table();
// The options from a plugin's parameters (lengths resolved against the source frame).
IcpOptions icp_options(const Params& p, const Frame& source, const std::string& plugin);

// Registers source onto target from T_init.
RefineResult run_icp(const Frame& source, const Frame& target, const Eigen::Isometry3d& T_init,
                     const IcpEstimator& estimator, const IcpOptions& options, const std::string& plugin);

// Robust weight of a residual (1 for RobustKernel::None).
double robust_weight(RobustKernel kernel, double residual, double scale);

// The degeneracy measure of a set of pairs (target points q with unit normals n):
// eigenvalues of sum j j^T, j = [((q - c) / L) x n ; n] (c their centroid, L their
// RMS distance from it, so rotations and translations compare as displacements).
struct Degeneracy {
  double ratio = 0;          // smallest / largest eigenvalue (0 when fewer than 6 pairs)
  size_t pairs = 0;          // pairs with a finite normal
  std::string weakest;       // the least constrained motion, in words
  // That motion as a unit vector x = [L w; t] (w rotation vector about c, t
  // translation, both in metres of displacement), with c and L.
  Eigen::Matrix<double, 6, 1> weakest_motion = Eigen::Matrix<double, 6, 1>::Zero();
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  double scale = 0;
};
Degeneracy degeneracy(const std::vector<Eigen::Vector3d>& q, const std::vector<Eigen::Vector3d>& n);

// d's least constrained motion as a unit twist (rx, ry, rz, tx, ty, tz) about the
// origin of the pairs' frame (RefineResult::weakest_motion); zero when d has none.
Eigen::Matrix<double, 6, 1> weakest_twist(const Degeneracy& d);

// How far the motion from `from` to `to` goes along d's least constrained
// motion (metres of displacement, >= 0).
double displacement_along_weakest(const Degeneracy& d, const Eigen::Isometry3d& from, const Eigen::Isometry3d& to);

}  // namespace reglab::support
