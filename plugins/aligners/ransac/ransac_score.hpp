#pragma once
// The residuals a sample-consensus hypothesis is scored on: each candidate
// correspondence's squared distance |R s + t - d|^2 under the hypothesis (R, t).
// Header-only: the ransac plugin scores every hypothesis with it, and
// bench/stage_floor times one verification with it as the aligner's floor.
//
// The positions are kept one coordinate per array (x, y, z of all sources, then
// of all targets), so the loop over correspondences vectorises; each residual is
// the same arithmetic in the same order as Eigen's
// (R * s + t - d).squaredNorm() on a Vector3f (tests/aligners checks the bits).
#include <Eigen/Core>

#include <array>
#include <vector>

#include "reglab/types.hpp"

namespace reglab::ransac {

class Residuals {
 public:
  Residuals() = default;
  // Column c of `src` and `dst`: the source and target positions of correspondence c.
  Residuals(const Eigen::Matrix3Xf& src, const Eigen::Matrix3Xf& dst) {
    const auto n = static_cast<size_t>(src.cols());
    for (int a = 0; a < 3; ++a) {
      s_[static_cast<size_t>(a)].resize(n);
      d_[static_cast<size_t>(a)].resize(n);
      for (size_t c = 0; c < n; ++c) {
        s_[static_cast<size_t>(a)][c] = src(a, static_cast<long>(c));
        d_[static_cast<size_t>(a)][c] = dst(a, static_cast<long>(c));
      }
    }
  }
  size_t size() const { return s_[0].size(); }

  // out[c] = |R s_c + t - d_c|^2, for every correspondence (out is resized).
  void squared(const Eigen::Matrix3f& R, const Eigen::Vector3f& t, std::vector<float>& out) const {
    const size_t n = size();
    out.resize(n);
    const float r00 = R(0, 0), r01 = R(0, 1), r02 = R(0, 2), r10 = R(1, 0), r11 = R(1, 1), r12 = R(1, 2),
                r20 = R(2, 0), r21 = R(2, 1), r22 = R(2, 2), t0 = t[0], t1 = t[1], t2 = t[2];
    const float *sx = s_[0].data(), *sy = s_[1].data(), *sz = s_[2].data();
    const float *dx = d_[0].data(), *dy = d_[1].data(), *dz = d_[2].data();
    float* o = out.data();
    for (size_t c = 0; c < n; ++c) {
      // Eigen's 3x3 product sums a row as a0 + (a1 + a2); squaredNorm as x^2 + (y^2 + z^2)
      const float ex = (r00 * sx[c] + (r01 * sy[c] + r02 * sz[c]) + t0) - dx[c];
      const float ey = (r10 * sx[c] + (r11 * sy[c] + r12 * sz[c]) + t1) - dy[c];
      const float ez = (r20 * sx[c] + (r21 * sy[c] + r22 * sz[c]) + t2) - dz[c];
      o[c] = ex * ex + (ey * ey + ez * ez);
    }
  }

 private:
  std::array<std::vector<float>, 3> s_, d_;
};

// A hypothesis' score from its residuals `d2` over the candidates `all` (the
// candidates of one source key point consecutive): the number of source key points
// with a candidate within the threshold, and the sum of those candidates' residuals.
inline void score(const std::vector<float>& d2, const std::vector<Correspondence>& all, float thr2, long& count,
                  double& err) {
  count = 0;
  err = 0;
  int last_source = -1;
  for (size_t c = 0; c < all.size(); ++c)
    if (d2[c] < thr2 && all[c].source != last_source) {
      ++count;
      err += d2[c];
      last_source = all[c].source;
    }
}

}  // namespace reglab::ransac
