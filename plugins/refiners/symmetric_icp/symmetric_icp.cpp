// Symmetric ICP (Rusinkiewicz, "A Symmetric Objective Function for ICP", ACM
// TOG 38(4), SIGGRAPH 2019): each pair (p, q) contributes the distance along
// the sum of both normals, n = n_p + n_q, with the rotation split between the
// two sides, ((R p - R^-1 q + t) . n)^2. Linearised about the current estimate
// (rotation vector a~ = a tan(theta)): r = (p - q) . n, J = [(p + q) x n ; n],
// the loop's shared 6x6 solve gives (a~, t~), and the step is
// R(a, theta) T(t~ cos(theta)) R(a, theta), a rotation of 2 theta in all. The
// objective is zero for pairs on a common circle, not only a common plane, so
// it converges in fewer iterations than point-to-plane and from farther away.
//
// n_p is the source normal turned by the current estimate, flipped when it
// faces away from n_q; a source point without a normal contributes the
// point-to-plane term (n = n_q). n is normalised, so residuals are metres and
// kernel_scale means what it means for the other refiners.
#include <cmath>
#include <vector>

#include "reglab/support/icp_refiner.hpp"

namespace {

using Vec3 = Eigen::Vector3d;
using Vec6 = Eigen::Matrix<double, 6, 1>;

class SymmetricEstimator : public reglab::support::IcpEstimator {
 public:
  const char* name() const override { return "symmetric"; }
  bool needs_target_normals() const override { return true; }
  bool needs_source_normals() const override { return true; }
  long min_pairs() const override { return 6; }

  void prepare(const reglab::Cloud& source, const reglab::Cloud& target) override {
    IcpEstimator::prepare(source, target);
    source_normals_.resize(source.size());
    for (size_t i = 0; i < source.size(); ++i) {
      const Vec3 n = normal_of(source[i]);
      source_normals_[i] = n.allFinite() && n.norm() > 0 ? Vec3(n.normalized()) : Vec3::Zero();
    }
  }

  double residual(const reglab::support::IcpPair& pair) const override {
    return (pair.p - pair.q).dot(normal(pair));
  }

  void add(const reglab::support::IcpPair& pair, double w, reglab::support::IcpAccumulator& a) const override {
    const Vec3 n = normal(pair);
    Vec6 J;
    J << (pair.p + pair.q).cross(n), n;
    a.add_normal_equations(J, (pair.p - pair.q).dot(n), w);
  }

  bool solve(const reglab::support::IcpAccumulator& a, Eigen::Isometry3d& increment) const override {
    Vec6 x;
    if (!reglab::support::solve_normal_equations(a, x)) return false;
    const Vec3 a_tilde = x.head<3>();
    const double theta = std::atan(a_tilde.norm());
    Eigen::Isometry3d half = Eigen::Isometry3d::Identity();
    if (theta > 0) half.linear() = Eigen::AngleAxisd(theta, a_tilde.normalized()).toRotationMatrix();
    increment = half * Eigen::Translation3d(std::cos(theta) * x.tail<3>()) * half;
    return increment.matrix().allFinite();
  }

 private:
  // n_p + n_q, normalised (n_q alone where the source point has no normal).
  Vec3 normal(const reglab::support::IcpPair& pair) const {
    const Vec3 nq = normal_of(target_point(pair.target));
    const Vec3& ns = source_normals_[static_cast<size_t>(pair.source)];
    if (ns.isZero()) return nq;
    Vec3 np = pair.T.linear() * ns;
    if (np.dot(nq) < 0) np = -np;
    return (np + nq).normalized();
  }

  std::vector<Vec3> source_normals_;
};

}  // namespace

REGLAB_ICP_REFINER(SymmetricEstimator, "symmetric_icp", "1.0.0",
                   "Symmetric ICP, distances along the sum of both normals (Rusinkiewicz 2019)")
