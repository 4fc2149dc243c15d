#pragma once
// The estimator strategy of the one ICP loop (issue 19.1), in the shape of
// small_gicp's factors and Open3D's TransformationEstimation: prepare() once per
// registration, add() per pair with everything the pair knows, one shared solve
// of the 6x6 normal equations (point-to-point keeps its closed form).
//
// Coordinates: the loop hands points relative to a fixed reference point of the
// target (for floating-point conditioning) and expects the increment in the same
// coordinates; it maps the increment back itself.
#include <Eigen/Geometry>
#include <vector>

#include "reglab/cloud.hpp"

namespace reglab::support {

// One correspondence of an iteration.
struct IcpPair {
  int source = -1, target = -1;  // indices into the loop's source and target clouds (those given to prepare())
  Eigen::Vector3d p, q;          // the moved source point and the target point, relative to the reference point
  const Eigen::Isometry3d& T;    // the current estimate T_target_source (target coordinates)
};

// What the estimators sum over the pairs of an iteration; the loop sums it in
// fixed chunks (bit-identical for any thread count), so it is plain data.
struct IcpAccumulator {
  // Normal equations H x = -b of the linearised objective, x = (rotation vector, translation).
  Eigen::Matrix<double, 6, 6> H = Eigen::Matrix<double, 6, 6>::Zero();
  Eigen::Matrix<double, 6, 1> b = Eigen::Matrix<double, 6, 1>::Zero();
  // Weighted moments of the pairs, for closed-form estimators: sum w, sum w p,
  // sum w q, sum w p q^T.
  double w = 0;
  Eigen::Vector3d p = Eigen::Vector3d::Zero(), q = Eigen::Vector3d::Zero();
  Eigen::Matrix3d pq = Eigen::Matrix3d::Zero();
  long pairs = 0;  // pairs added with a positive weight

  IcpAccumulator& operator+=(const IcpAccumulator& o);
  // Adds w J J^T to H and w J r to b (element by element, in a fixed order).
  void add_normal_equations(const Eigen::Matrix<double, 6, 1>& J, double r, double w);
};

class IcpEstimator {
 public:
  virtual ~IcpEstimator() = default;
  virtual const char* name() const = 0;
  // The loop keeps only target points with a finite normal when this is true.
  virtual bool needs_target_normals() const { return false; }
  // The loop gives the source normals (the frame's or estimated) when this is true.
  virtual bool needs_source_normals() const { return false; }
  // Fewest pairs the estimate needs.
  virtual long min_pairs() const = 0;
  // Once per registration, with the clouds the pair indices refer to (finite
  // points; they outlive the registration): precompute per-point data here. The
  // base keeps the two clouds for source_point() and target_point().
  virtual void prepare(const Cloud& source, const Cloud& target);
  // Before an iteration's pairs (and the final evaluation's) are added: the
  // target index of each pair (-1: none). Per-point data that only paired target
  // points need is computed here, once per point, instead of for the whole target
  // in prepare() (coloured ICP's gradients: on the simulated room pairs only 10-
  // 50 % of the target lies within 3 cm of the source). A point's data must
  // depend on the point alone, so the results are those of computing it for
  // every point. The default does nothing.
  virtual void prepare_targets(const std::vector<int>& /*targets*/) const {}
  // The residual a robust kernel weighs (metres).
  virtual double residual(const IcpPair& pair) const = 0;
  // Adds the pair with weight w > 0.
  virtual void add(const IcpPair& pair, double w, IcpAccumulator& a) const = 0;
  // The increment from the summed pairs; false when it is undetermined. The
  // default solves the normal equations (solve_normal_equations, increment_of).
  virtual bool solve(const IcpAccumulator& a, Eigen::Isometry3d& increment) const;
  // What the objective constrains at a final pair beyond its geometry (the
  // photometric term of coloured ICP): each direction g appended means a residual
  // that changes by g . delta when the pair's target point is displaced by delta,
  // the row [q x g ; g] of a left perturbation (rx, ry, rz, tx, ty, tz), weighted
  // against the pair's point-to-plane row [q x n ; n] (|n| = 1) as the objective
  // weighs the two. The final evaluation adds these rows to the information matrix
  // and the degeneracy check to its normal equations. The default appends none:
  // geometry alone, for estimators whose objective is geometric.
  virtual void add_constraint_rows(const IcpPair& /*pair*/, std::vector<Eigen::Vector3d>& /*directions*/) const {}

 protected:
  const Point& source_point(int i) const { return (*source_)[static_cast<size_t>(i)]; }
  const Point& target_point(int i) const { return (*target_)[static_cast<size_t>(i)]; }
  const Cloud& target_cloud() const { return *target_; }
  static Eigen::Vector3d normal_of(const Point& x) { return x.getNormalVector3fMap().cast<double>(); }

 private:
  const Cloud* source_ = nullptr;
  const Cloud* target_ = nullptr;
};

// The shared solve of H x = -b in the eigenbasis of H, leaving out directions
// the pairs do not constrain at all (numerically zero eigenvalues): a flat target
// then slides nowhere instead of jumping by a huge, noise-driven step. The
// degeneracy check after the loop reports such geometry. False when H has no
// positive eigenvalue or x is not finite.
bool solve_normal_equations(const IcpAccumulator& a, Eigen::Matrix<double, 6, 1>& x);
// The rigid motion of x = (rotation vector, translation): rotation, then translation.
Eigen::Isometry3d increment_of(const Eigen::Matrix<double, 6, 1>& x);

// Closed form of the weighted least-squares rigid motion (Horn 1987, Umeyama
// 1991; Kabsch's SVD), as PCL's TransformationEstimationSVD.
class PointToPointEstimator : public IcpEstimator {
 public:
  const char* name() const override { return "point-to-point"; }
  long min_pairs() const override { return 3; }
  double residual(const IcpPair& pair) const override;
  void add(const IcpPair& pair, double w, IcpAccumulator& a) const override;
  bool solve(const IcpAccumulator& a, Eigen::Isometry3d& increment) const override;
};

// Linearised least squares of the distances to the target tangent planes
// (Chen & Medioni 1992, Low 2004), as PCL's IterativeClosestPointWithNormals.
class PointToPlaneEstimator : public IcpEstimator {
 public:
  const char* name() const override { return "point-to-plane"; }
  bool needs_target_normals() const override { return true; }
  long min_pairs() const override { return 6; }
  double residual(const IcpPair& pair) const override;
  void add(const IcpPair& pair, double w, IcpAccumulator& a) const override;
};

}  // namespace reglab::support
