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

#include "reglab/cpu.hpp"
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
    out.resize(size());
    const Motion m(R, t);
    for (size_t c = 0; c < size(); ++c) out[c] = residual(m, c);
  }

  // A hypothesis' score over the candidates `all` (all[c] the correspondence of
  // column c; the candidates of one source key point consecutive): the number of
  // source key points with a candidate whose residual is below thr2, and the sum
  // of those candidates' residuals, in candidate order. The residuals are formed
  // 8 at a time in registers and never stored; only a group of 8 with one below
  // the threshold is looked at lane by lane (on a room pair about 1 % of 23
  // thousand candidates are inliers). The same count and sum, to the bit, as that
  // rule on squared()'s residuals (tests/aligners), with the AVX2 copy or without.
  void score(const Eigen::Matrix3f& R, const Eigen::Vector3f& t, const std::vector<Correspondence>& all, float thr2,
             long& count, double& err) const {
    static const auto kernel = cpu_has_avx2() ? &Residuals::kernel_avx2 : &Residuals::kernel_baseline;
    (this->*kernel)(Motion(R, t), all.data(), thr2, count, err);
  }
  // The kernel without AVX2, whatever the CPU (the tests compare the two).
  void score_baseline(const Eigen::Matrix3f& R, const Eigen::Vector3f& t, const std::vector<Correspondence>& all,
                      float thr2, long& count, double& err) const {
    kernel_baseline(Motion(R, t), all.data(), thr2, count, err);
  }
 private:
  struct Motion {
    float r00, r01, r02, r10, r11, r12, r20, r21, r22, t0, t1, t2;
    Motion(const Eigen::Matrix3f& R, const Eigen::Vector3f& t)
        : r00(R(0, 0)), r01(R(0, 1)), r02(R(0, 2)), r10(R(1, 0)), r11(R(1, 1)), r12(R(1, 2)), r20(R(2, 0)),
          r21(R(2, 1)), r22(R(2, 2)), t0(t[0]), t1(t[1]), t2(t[2]) {}
  };

  // |R s_c + t - d_c|^2 in Eigen's order: a 3x3 product sums a row as a0 + (a1 +
  // a2), squaredNorm as x^2 + (y^2 + z^2). T is a float or a vector of floats
  // (the same IEEE operations lane by lane; no fused multiply-add on any target).
  // Vectors go by reference, never by value (no ABI that depends on the target).
  template <class T>
  REGLAB_ALWAYS_INLINE static void residual(const Motion& m, const T& sx, const T& sy, const T& sz,
                                                      const T& dx, const T& dy, const T& dz, T& d2) {
    const T ex = (m.r00 * sx + (m.r01 * sy + m.r02 * sz) + m.t0) - dx;
    const T ey = (m.r10 * sx + (m.r11 * sy + m.r12 * sz) + m.t1) - dy;
    const T ez = (m.r20 * sx + (m.r21 * sy + m.r22 * sz) + m.t2) - dz;
    d2 = ex * ex + (ey * ey + ez * ez);
  }
  float residual(const Motion& m, size_t c) const {
    float d2;
    residual(m, s_[0][c], s_[1][c], s_[2][c], d_[0][c], d_[1][c], d_[2][c], d2);
    return d2;
  }

  using Lanes = float __attribute__((vector_size(8 * sizeof(float))));
  REGLAB_ALWAYS_INLINE void score_lanes(const Motion& m, const Correspondence* all, float thr2, long& count,
                                                  double& err) const {
    count = 0;
    err = 0;
    int last_source = -1;
    const auto take = [&](size_t c, float d2) {
      if (d2 < thr2 && all[c].source != last_source) ++count, err += d2, last_source = all[c].source;
    };
    const size_t n = size(), whole = n / 8 * 8;
    const float *sx = s_[0].data(), *sy = s_[1].data(), *sz = s_[2].data();
    const float *dx = d_[0].data(), *dy = d_[1].data(), *dz = d_[2].data();
    Lanes vsx, vsy, vsz, vdx, vdy, vdz, d2;
    for (size_t c = 0; c < whole; c += 8) {
      __builtin_memcpy(&vsx, sx + c, sizeof(Lanes));
      __builtin_memcpy(&vsy, sy + c, sizeof(Lanes));
      __builtin_memcpy(&vsz, sz + c, sizeof(Lanes));
      __builtin_memcpy(&vdx, dx + c, sizeof(Lanes));
      __builtin_memcpy(&vdy, dy + c, sizeof(Lanes));
      __builtin_memcpy(&vdz, dz + c, sizeof(Lanes));
      residual(m, vsx, vsy, vsz, vdx, vdy, vdz, d2);
      const auto below = d2 < thr2;  // -1 in the lanes below the threshold
      unsigned long long any[4];
      __builtin_memcpy(any, &below, sizeof any);
      if ((any[0] | any[1] | any[2] | any[3]) == 0) continue;
      for (size_t l = 0; l < 8; ++l) take(c + l, d2[l]);
    }
    for (size_t c = whole; c < n; ++c) take(c, residual(m, c));
  }
  void kernel_baseline(const Motion& m, const Correspondence* all, float thr2, long& count, double& err) const {
    score_lanes(m, all, thr2, count, err);
  }
#if defined(__x86_64__)
  __attribute__((target("avx2")))
#endif
  void kernel_avx2(const Motion& m, const Correspondence* all, float thr2, long& count, double& err) const {
    score_lanes(m, all, thr2, count, err);
  }

  std::array<std::vector<float>, 3> s_, d_;
};

}  // namespace reglab::ransac
