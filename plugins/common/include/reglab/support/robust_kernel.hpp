#pragma once
// Robust kernels (M-estimators solved by iteratively reweighted least squares,
// as Open3D's robust_kernel.h): a kernel maps a pair's residual to its weight,
// and RobustEstimator wraps any estimator with one, so a kernel is chosen once
// and no code switches over kernels.
#include <memory>
#include <string>
#include <vector>

#include "reglab/support/icp_estimator.hpp"

namespace reglab::support {

// Weight w(r) = rho'(r) / r of a kernel with scale k (metres):
//   none           1
//   huber          1 for |r| <= k, k / |r| beyond
//   tukey          (1 - (r/k)^2)^2 for |r| < k, 0 beyond
//   cauchy         1 / (1 + (r/k)^2)
//   geman_mcclure  (k^2 / (k^2 + r^2))^2
//   welsch         exp(-(r/k)^2)
class RobustKernel {
 public:
  // The kernel of that name (one of names()); throws std::invalid_argument otherwise.
  RobustKernel(const std::string& name, double scale);
  static const std::vector<std::string>& names();
  double weight(double residual) const { return weight_(residual, scale_); }
  const std::string& name() const { return name_; }
  double scale() const { return scale_; }
  // every weight is 1 (no residual needed)
  bool is_none() const { return name_ == "none"; }

 private:
  std::string name_;
  double scale_;
  double (*weight_)(double, double);
};

// An estimator whose pairs are weighted by a kernel of their residual; pairs of
// weight 0 are not added (the accumulator's `pairs` counts the others).
class RobustEstimator : public IcpEstimator {
 public:
  RobustEstimator(IcpEstimator& inner, const RobustKernel& kernel) : inner_(inner), kernel_(kernel) {}
  const char* name() const override { return inner_.name(); }
  bool needs_target_normals() const override { return inner_.needs_target_normals(); }
  bool needs_source_normals() const override { return inner_.needs_source_normals(); }
  long min_pairs() const override { return inner_.min_pairs(); }
  void prepare(const Cloud& source, const Cloud& target) override { inner_.prepare(source, target); }
  void prepare_targets(const std::vector<int>& targets) const override { inner_.prepare_targets(targets); }
  double residual(const IcpPair& pair) const override { return inner_.residual(pair); }
  void add(const IcpPair& pair, double w, IcpAccumulator& a) const override;
  bool solve(const IcpAccumulator& a, Eigen::Isometry3d& increment) const override { return inner_.solve(a, increment); }
  void add_constraint_rows(const IcpPair& pair, std::vector<Eigen::Vector3d>& directions) const override {
    inner_.add_constraint_rows(pair, directions);
  }

 private:
  IcpEstimator& inner_;
  RobustKernel kernel_;
};

}  // namespace reglab::support
