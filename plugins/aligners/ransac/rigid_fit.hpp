#pragma once
// The rigid motion of a RANSAC sample (issue 20): Horn's closed form (1987) with
// Theobald's QCP (2005) for its eigenvalue, in place of Eigen::umeyama's 3x3 SVD,
// which was a fifth of the default pipeline's align stage on a small scene (0.75
// against 0.22 us a sample of 3 on the benchmark machine).
//
// The rotation maximising sum (R a_i) . b_i over the centred points is that of
// the unit quaternion q maximising q^T K q, K the 4x4 symmetric matrix of the
// cross-covariance M = sum a_i b_i^T: the eigenvector of K's largest eigenvalue.
// That eigenvalue is the largest root of K's characteristic polynomial
// lambda^4 + c2 lambda^2 + c1 lambda + c0 (c2 = -2 |M|_F^2, c1 = -8 det M, c0 =
// det K), reached by Newton's method from (|a|^2 + |b|^2) / 2, which bounds it
// from above; the eigenvector is a column of the adjugate of K - lambda I (rank
// one when the eigenvalue is simple), the column of its largest diagonal entry.
//
// The same least-squares optimum as Umeyama's (tests/aligners, 30 000 samples of
// 3 to 10 points: residuals equal to 1e-12 of the points' scale, motions within
// 1e-9 but on nearly collinear samples, whose rotation about their line the data
// hardly fix; exact motions recovered to 1e-9, where Umeyama reaches 3e-13: far
// below the float a hypothesis is kept in, and the final refit on the inliers is
// Umeyama's). Where the largest eigenvalue is not simple (collinear points) the
// adjugate vanishes, and fit_rigid returns false: the caller falls back to
// Eigen::umeyama. On 21 runs of the shipped pipelines (captures, moved mOSD
// scenes and fragment, room views) the results (pose, inliers, verdict) are the
// same bits as with Umeyama for every sample (issue 20).
#include <Eigen/Core>
#include <Eigen/LU>
#include <cmath>

namespace reglab::ransac {

// T (4x4, target from source) moving the columns of a onto those of b in the
// least-squares sense; false when the fit is ill-posed (see above).
template <class A, class B>
bool fit_rigid(const A& a, const B& b, Eigen::Matrix4d& T) {
  const long n = a.cols();
  if (n < 1) return false;
  const Eigen::Vector3d ca = a.rowwise().mean(), cb = b.rowwise().mean();
  Eigen::Matrix3d M = Eigen::Matrix3d::Zero();
  double g = 0;
  for (long i = 0; i < n; ++i) {
    const Eigen::Vector3d p = a.col(i) - ca, q = b.col(i) - cb;
    M += p * q.transpose();
    g += p.squaredNorm() + q.squaredNorm();
  }
  const double sxx = M(0, 0), sxy = M(0, 1), sxz = M(0, 2), syx = M(1, 0), syy = M(1, 1), syz = M(1, 2),
               szx = M(2, 0), szy = M(2, 1), szz = M(2, 2);
  Eigen::Matrix4d K;
  K << sxx + syy + szz, syz - szy, szx - sxz, sxy - syx,  //
      syz - szy, sxx - syy - szz, sxy + syx, szx + sxz,    //
      szx - sxz, sxy + syx, -sxx + syy - szz, syz + szy,   //
      sxy - syx, szx + sxz, syz + szy, -sxx - syy + szz;
  const double c2 = -2 * M.squaredNorm(), c1 = -8 * M.determinant(), c0 = K.determinant();
  double lambda = g / 2;
  for (int it = 0; it < 50; ++it) {
    const double l2 = lambda * lambda;
    const double f = (l2 + c2) * l2 + c1 * lambda + c0;
    const double df = (4 * l2 + 2 * c2) * lambda + c1;
    if (!(df != 0)) break;
    const double step = f / df;
    lambda -= step;
    if (!(std::abs(step) > 1e-13 * std::abs(lambda))) break;
  }
  const Eigen::Matrix4d N = K - lambda * Eigen::Matrix4d::Identity();
  // cofactor (r, c) of N
  const auto cofactor = [&N](int r, int c) {
    Eigen::Matrix3d m;
    for (int i = 0, mi = 0; i < 4; ++i) {
      if (i == r) continue;
      for (int j = 0, mj = 0; j < 4; ++j)
        if (j != c) m(mi, mj++) = N(i, j);
      ++mi;
    }
    return ((r + c) % 2 ? -1.0 : 1.0) * m.determinant();
  };
  double diagonal[4];
  int best = 0;
  for (int j = 0; j < 4; ++j) {
    diagonal[j] = cofactor(j, j);
    if (std::abs(diagonal[j]) > std::abs(diagonal[best])) best = j;
  }
  // the adjugate is (product of the other eigenvalues' gaps) q q^T: it vanishes
  // (to rounding, relative to lambda^3) when the largest eigenvalue is not simple
  const double scale = std::abs(lambda);
  if (!(std::abs(diagonal[best]) > 1e-10 * scale * scale * scale)) return false;
  Eigen::Vector4d q;
  for (int i = 0; i < 4; ++i) q[i] = i == best ? diagonal[i] : cofactor(i, best);
  q.normalize();
  const double w = q[0], x = q[1], y = q[2], z = q[3];
  Eigen::Matrix3d R;
  R << w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y),  //
      2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x),    //
      2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z;
  T.setIdentity();
  T.topLeftCorner<3, 3>() = R;
  T.topRightCorner<3, 1>() = cb - R * ca;
  return T.allFinite();
}

}  // namespace reglab::ransac
