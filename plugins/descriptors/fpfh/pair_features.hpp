#pragma once
// FPFH's pair features and their SPFH bins: pcl::computePairFeatures
// (pfh_tools.h) and FPFHEstimation::computePointSPFHSignature's binning, the same
// arithmetic in the same order, one pair at a time (pair_bins) or eight pairs of
// one point at a time in vector lanes (PairBatch: what spfh_table uses; the
// same features and bins to the bit, tests/descriptors/test_fpfh.cpp).
#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>

#include "reglab/cpu.hpp"
#include "reglab/types.hpp"

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace reglab::fpfh {

constexpr int kBins = 11;  // per angle feature (PCL's nr_bins_f1/f2/f3)

// pcl::computePairFeatures, inlined, with one shortcut: PCL orders the pair by
// comparing acos(|angle1|) > acos(|angle2|); acos is decreasing, so that is
// |angle1| < |angle2| unless the two are so close that acosf's rounding could tie
// them, and only then are the two arccosines computed (the same test, the same
// bits).
//
// The pair taken the other way round, (p2, n2, p1, n1), gives the same three
// values bit for bit, because the test puts both in one order and negation and
// squares are exact, unless the two arccosines tie, when neither order swaps:
// `symmetric` is then false.
inline bool pair_features(const Eigen::Vector4f& p1, const Eigen::Vector4f& n1, const Eigen::Vector4f& p2,
                          const Eigen::Vector4f& n2, float& f1, float& f2, float& f3, bool& symmetric) {
  symmetric = true;
  Eigen::Vector4f dp2p1 = p2 - p1;
  dp2p1[3] = 0.0f;
  const float f4 = dp2p1.norm();
  if (f4 == 0.0f) return false;
  Eigen::Vector4f n1_copy = n1, n2_copy = n2;
  n1_copy[3] = n2_copy[3] = 0.0f;
  const float angle1 = n1_copy.dot(dp2p1) / f4;
  const float angle2 = n2_copy.dot(dp2p1) / f4;
  const float a1 = std::fabs(angle1), a2 = std::fabs(angle2);
  // |d acos / dx| >= 1: a gap of 1e-3 is far beyond acosf's error
  bool swap = a2 - a1 > 1e-3f;
  if (!swap && !(a1 - a2 > 1e-3f)) {
    const float c1 = std::acos(a1), c2 = std::acos(a2);
    swap = c1 > c2;
    symmetric = c1 != c2;
  }
  if (swap) {
    n1_copy = n2;
    n2_copy = n1;
    n1_copy[3] = n2_copy[3] = 0.0f;
    dp2p1 *= (-1);
    f3 = -angle2;
  } else {
    f3 = angle1;
  }
  Eigen::Vector4f v = dp2p1.cross3(n1_copy);
  v[3] = 0.0f;
  const float v_norm = v.norm();
  if (v_norm == 0.0f) return false;
  v /= v_norm;
  Eigen::Vector4f w = n1_copy.cross3(v);
  v[3] = 0.0f;
  f2 = v.dot(n2_copy);
  w[3] = 0.0f;
  f1 = std::atan2(w.dot(n2_copy), n1_copy.dot(n2_copy));
  return true;
}

// The SPFH bins of one pair, or none when the pair has no features.
struct PairBins {
  static constexpr std::uint8_t kNone = 255;
  std::uint8_t f1 = kNone, f2 = 0, f3 = 0;
  bool symmetric = true;  // the pair the other way round has the same bins
};

// PCL's binning: floor(kBins * (f + offset) * scale) in double, clamped to the
// bins. For a finite v, truncation clamped the same way gives the same bin (they
// differ only on (-inf, 0), which both clamp to 0), so the lanes truncate.
inline std::uint8_t bin_of(double v) {
  return static_cast<std::uint8_t>(std::clamp(static_cast<int>(std::floor(v)), 0, kBins - 1));
}
constexpr float kInverseTwoPi = 1.0f / (2.0f * static_cast<float>(M_PI));  // PCL's d_pi_, a float

inline PairBins pair_bins(const Point& a, const Point& b) {
  PairBins out;
  float f1, f2, f3;
  if (!pair_features(a.getVector4fMap(), a.getNormalVector4fMap(), b.getVector4fMap(), b.getNormalVector4fMap(), f1,
                     f2, f3, out.symmetric))
    return out;
  out.f1 = bin_of(kBins * ((f1 + M_PI) * kInverseTwoPi));
  out.f2 = bin_of(kBins * ((f2 + 1.0) * 0.5));
  out.f3 = bin_of(kBins * ((f3 + 1.0) * 0.5));
  return out;
}

// Up to eight pairs (a, b_l) of one point a at a time: pair_features' arithmetic
// lane by lane. Eigen's 4-float dot products and norms (SSE) sum as
// (x0 x0' + x2 x2') + (x1 x1' + x3 x3') with the fourth lane zero, its cross3 is
// (a1 b2 - a2 b1, a2 b0 - a0 b2, a0 b1 - a1 b0), and `v /= |v|` divides: the
// lanes do the same IEEE operations (no fused multiply-add on any target: the
// AVX2 copy asks for AVX2 only), so the features are the same bits as
// pair_features' and the bins pair_bins'.
// atan2f and the rare ties' acosf are glibc's, called per lane.
class PairBatch {
 public:
  static constexpr int kLanes = 8;

  // What one batch gives: per pair its three features (pair_features' f1, f2,
  // f3, where bins.f1 is not kNone) and its bins.
  struct Result {
    float f1[kLanes], f2[kLanes], f3[kLanes];
    PairBins bins[kLanes];
  };

  // The pairs (a, b[l]) for l < n (n <= kLanes).
  static void pairs(const Point& a, const Point* const* b, int n, Result& out) {
    static const auto kernel = cpu_has_avx2() ? &kernel_avx2 : &kernel_baseline;
    kernel(a, b, n, out);
  }
  // The kernel without AVX2, whatever the CPU (the tests compare the two).
  static void pairs_baseline(const Point& a, const Point* const* b, int n, Result& out) {
    kernel_baseline(a, b, n, out);
  }

 private:
  using Lanes = float __attribute__((vector_size(kLanes * sizeof(float))));
  using Mask = int __attribute__((vector_size(kLanes * sizeof(int))));
  using Half = double __attribute__((vector_size(4 * sizeof(double))));
  using HalfInt = int __attribute__((vector_size(4 * sizeof(int))));

  // Lane-wise square root (correctly rounded, as sqrtss).
  REGLAB_ALWAYS_INLINE static void root(Lanes& v) {
#if defined(__SSE2__)
    __m128 lo, hi;
    std::memcpy(&lo, &v, sizeof lo);
    std::memcpy(&hi, reinterpret_cast<const char*>(&v) + sizeof lo, sizeof hi);
    lo = _mm_sqrt_ps(lo);
    hi = _mm_sqrt_ps(hi);
    std::memcpy(&v, &lo, sizeof lo);
    std::memcpy(reinterpret_cast<char*>(&v) + sizeof lo, &hi, sizeof hi);
#else
    for (int l = 0; l < kLanes; ++l) v[l] = std::sqrt(v[l]);
#endif
  }

  // fabs lane by lane (the sign bit cleared)
  REGLAB_ALWAYS_INLINE static void magnitude(const Lanes& v, Lanes& out) {
    Mask bits;
    std::memcpy(&bits, &v, sizeof bits);
    bits &= 0x7fffffff;
    std::memcpy(&out, &bits, sizeof out);
  }

  // PCL's dot product of two 4-vectors whose fourth lanes are zero.
  REGLAB_ALWAYS_INLINE static void dot(const Lanes& ax, const Lanes& ay, const Lanes& az, const Lanes& bx,
                                                 const Lanes& by, const Lanes& bz, Lanes& out) {
    const Lanes zero = {};
    out = (ax * bx + az * bz) + (ay * by + zero * zero);
  }

  // kBins * ((f + offset) * scale) in double, truncated and clamped, for 8 lanes.
  REGLAB_ALWAYS_INLINE static void bin_lanes(const Lanes& f, double offset, double scale,
                                                       std::uint8_t* out) {
    for (int h = 0; h < 2; ++h) {
      Half d = {f[4 * h], f[4 * h + 1], f[4 * h + 2], f[4 * h + 3]};
      d = static_cast<double>(kBins) * ((d + offset) * scale);
      HalfInt i = __builtin_convertvector(d, HalfInt);
      const HalfInt lo = {}, hi = {kBins - 1, kBins - 1, kBins - 1, kBins - 1};
      i = i < lo ? lo : i;
      i = i > hi ? hi : i;
      for (int l = 0; l < 4; ++l) out[4 * h + l] = static_cast<std::uint8_t>(i[l]);
    }
  }

  REGLAB_ALWAYS_INLINE static void lanes(const Point& a, const Point* const* b, int n, Result& out) {
    Lanes px, py, pz, nx, ny, nz;  // the second points and their normals
    for (int l = 0; l < kLanes; ++l) {
      const Point& q = *b[l < n ? l : 0];
      px[l] = q.x, py[l] = q.y, pz[l] = q.z;
      nx[l] = q.normal_x, ny[l] = q.normal_y, nz[l] = q.normal_z;
    }
    const Lanes zero = {};
    const Lanes ax = zero + a.x, ay = zero + a.y, az = zero + a.z;
    const Lanes mx = zero + a.normal_x, my = zero + a.normal_y, mz = zero + a.normal_z;
    Lanes dx = px - ax, dy = py - ay, dz = pz - az;
    Lanes f4 = (dx * dx + dz * dz) + (dy * dy + zero * zero);
    root(f4);
    Lanes angle1, angle2, a1, a2;
    dot(mx, my, mz, dx, dy, dz, angle1);
    dot(nx, ny, nz, dx, dy, dz, angle2);
    angle1 /= f4, angle2 /= f4;
    magnitude(angle1, a1);
    magnitude(angle2, a2);
    Mask swap = a2 - a1 > 1e-3f;
    const Mask tie = ~swap & ~(a1 - a2 > 1e-3f);
    bool symmetric[kLanes];
    for (int l = 0; l < kLanes; ++l) {
      symmetric[l] = true;
      if (!tie[l]) continue;
      const float c1 = std::acos(a1[l]), c2 = std::acos(a2[l]);
      swap[l] = c1 > c2 ? -1 : 0;
      symmetric[l] = c1 != c2;
    }
    // the first point of the ordered pair (its normal u), the second's normal
    const Lanes ux = swap ? nx : mx, uy = swap ? ny : my, uz = swap ? nz : mz;
    const Lanes sx = swap ? mx : nx, sy = swap ? my : ny, sz = swap ? mz : nz;
    const Lanes f3 = swap ? -angle2 : angle1;
    dx = swap ? -dx : dx, dy = swap ? -dy : dy, dz = swap ? -dz : dz;
    // v = dp x u, normalised; w = u x v
    Lanes vx = dy * uz - dz * uy, vy = dz * ux - dx * uz, vz = dx * uy - dy * ux;
    Lanes v_norm = (vx * vx + vz * vz) + (vy * vy + zero * zero);
    root(v_norm);
    vx = vx / v_norm, vy = vy / v_norm, vz = vz / v_norm;
    const Lanes wx = uy * vz - uz * vy, wy = uz * vx - ux * vz, wz = ux * vy - uy * vx;
    Lanes f2, wn, un;
    dot(vx, vy, vz, sx, sy, sz, f2);
    dot(wx, wy, wz, sx, sy, sz, wn);
    dot(ux, uy, uz, sx, sy, sz, un);
    Lanes f1;
    for (int l = 0; l < kLanes; ++l) f1[l] = l < n ? std::atan2(wn[l], un[l]) : 0.0f;
    std::uint8_t b1[kLanes], b2[kLanes], b3[kLanes];
    bin_lanes(f1, M_PI, static_cast<double>(kInverseTwoPi), b1);
    bin_lanes(f2, 1.0, 0.5, b2);
    bin_lanes(f3, 1.0, 0.5, b3);
    for (int l = 0; l < n; ++l) {
      out.f1[l] = f1[l], out.f2[l] = f2[l], out.f3[l] = f3[l];
      PairBins& o = out.bins[l];
      o.symmetric = symmetric[l];
      if (f4[l] == 0.0f || v_norm[l] == 0.0f) {
        o.f1 = PairBins::kNone, o.f2 = o.f3 = 0;
      } else {
        o.f1 = b1[l], o.f2 = b2[l], o.f3 = b3[l];
      }
    }
  }

  static void kernel_baseline(const Point& a, const Point* const* b, int n, Result& out) { lanes(a, b, n, out); }
#if defined(__x86_64__)
  __attribute__((target("avx2")))
#endif
  static void kernel_avx2(const Point& a, const Point* const* b, int n, Result& out) {
    lanes(a, b, n, out);
  }
};

}  // namespace reglab::fpfh
