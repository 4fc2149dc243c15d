#include "reglab/support/icp_estimator.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>

namespace reglab::support {

using Vec3 = Eigen::Vector3d;
using Vec6 = Eigen::Matrix<double, 6, 1>;
using Mat6 = Eigen::Matrix<double, 6, 6>;

IcpAccumulator& IcpAccumulator::operator+=(const IcpAccumulator& o) {
  H += o.H;
  b += o.b;
  w += o.w;
  p += o.p;
  q += o.q;
  pq += o.pq;
  pairs += o.pairs;
  return *this;
}

void IcpAccumulator::add_normal_equations(const Vec6& J, double r, double weight) {
  for (int i = 0; i < 6; ++i) {
    const double wj = weight * J[i];
    for (int j = 0; j < 6; ++j) H(i, j) += wj * J[j];
    b[i] += wj * r;
  }
}

void IcpEstimator::prepare(const Cloud& source, const Cloud& target) {
  source_ = &source;
  target_ = &target;
}

bool IcpEstimator::solve(const IcpAccumulator& a, Eigen::Isometry3d& increment) const {
  Vec6 x;
  if (!solve_normal_equations(a, x)) return false;
  increment = increment_of(x);
  return true;
}

bool solve_normal_equations(const IcpAccumulator& a, Vec6& x) {
  const Eigen::SelfAdjointEigenSolver<Mat6> eig(a.H);
  if (eig.info() != Eigen::Success) return false;
  const Vec6 lambda = eig.eigenvalues();
  const double top = lambda.maxCoeff();
  if (!(top > 0)) return false;
  const Vec6 c = eig.eigenvectors().transpose() * (-a.b);
  Vec6 y = Vec6::Zero();
  for (int i = 0; i < 6; ++i)
    if (lambda[i] > 1e-12 * top) y[i] = c[i] / lambda[i];
  x = eig.eigenvectors() * y;
  return x.allFinite();
}

Eigen::Isometry3d increment_of(const Vec6& x) {
  const Vec3 w = x.head<3>();
  Eigen::Isometry3d increment = Eigen::Isometry3d::Identity();
  if (w.norm() > 0) increment.linear() = Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix();
  increment.translation() = x.tail<3>();
  return increment;
}

double PointToPointEstimator::residual(const IcpPair& pair) const { return (pair.p - pair.q).norm(); }

void PointToPointEstimator::add(const IcpPair& pair, double w, IcpAccumulator& a) const {
  a.w += w;
  for (int i = 0; i < 3; ++i) {
    a.p[i] += w * pair.p[i];
    a.q[i] += w * pair.q[i];
    for (int j = 0; j < 3; ++j) a.pq(i, j) += w * pair.p[i] * pair.q[j];
  }
}

bool PointToPointEstimator::solve(const IcpAccumulator& a, Eigen::Isometry3d& increment) const {
  const double W = a.w;
  if (!(W > 0)) return false;
  const Vec3 mp(a.p[0] / W, a.p[1] / W, a.p[2] / W), mq(a.q[0] / W, a.q[1] / W, a.q[2] / W);
  Eigen::Matrix3d C;  // cross-covariance sum w (p - mp)(q - mq)^T / W
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) C(i, j) = a.pq(i, j) / W - mp[i] * mq[j];
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(C, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  if ((svd.matrixV() * svd.matrixU().transpose()).determinant() < 0) D(2, 2) = -1;  // no reflection
  const Eigen::Matrix3d R = svd.matrixV() * D * svd.matrixU().transpose();
  if (!R.allFinite()) return false;
  increment = Eigen::Isometry3d::Identity();
  increment.linear() = R;
  increment.translation() = mq - R * mp;
  return increment.matrix().allFinite();
}

double PointToPlaneEstimator::residual(const IcpPair& pair) const {
  return (pair.p - pair.q).dot(normal_of(target_point(pair.target)));
}

void PointToPlaneEstimator::add(const IcpPair& pair, double w, IcpAccumulator& a) const {
  const Vec3 n = normal_of(target_point(pair.target));
  Vec6 J;
  J << pair.p.cross(n), n;
  a.add_normal_equations(J, (pair.p - pair.q).dot(n), w);
}

}  // namespace reglab::support
