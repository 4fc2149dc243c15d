#pragma once
// The arithmetic of the shot plugin that is not PCL's code but gives PCL's
// values (issue 20), in a header so that tests/descriptors checks it directly.
//
// acos and atan2 in double precision, without branches, for SHOT's per-neighbour
// angles (the library calls were a fifth of SHOT-colour's time on a room view,
// and they kept the neighbour loop from being vectorised).
//
// Accuracy: within 1 ulp of glibc's std::acos / std::atan2 (tests/descriptors
// checks 10 million arguments each), so a float rounded from a value computed
// with them differs from PCL's only when that value lies within 1 double ulp of a
// float rounding boundary (odds of about 2^-29 per float): the descriptors stay
// PCL's bit for bit on the real captures of the tests.
//
// Method: asin(x) = x + x s P(s), s = x^2, for |x| <= 1/2, and acos(x) =
// 2 asin(sqrt((1 - x) / 2)) above; atan(t) on t <= tan(pi/8), or pi/4 + atan((t -
// 1) / (t + 1)) above, of t = min(|x|, |y|) / max(|x|, |y|), then the octant.
// P and Q are Chebyshev fits (mpmath chebyfit, 13 and 11 terms: 1.5e-17 and 3.2e-17
// worst absolute error on their intervals, [0, 1/4] and [0, tan^2(pi/8)]);
// pi, pi/2 and pi/4 are split into a double and its remainder.
#include <cmath>

#include "reglab/cpu.hpp"  // REGLAB_ALWAYS_INLINE

// The functions are always inlined, so that the vectorised loops calling them
// (and their AVX2 copies) compute them in lanes.
namespace reglab::shot_math {

constexpr double kPiHi = 3.141592653589793, kPiLo = 1.2246467991473532e-16;
constexpr double kPio2Hi = 1.5707963267948966, kPio2Lo = 6.123233995736766e-17;
constexpr double kPio4Hi = 0.7853981633974483, kPio4Lo = 3.061616997868383e-17;
constexpr double kTanPi8 = 0.41421356237309503;

// The polynomials are evaluated by Estrin's scheme (pairs, then pairs of pairs
// with s^2, s^4, s^8): four levels of dependent operations where Horner's rule
// has twelve, so the lanes of a vectorised loop do not wait on one chain.

// (asin(sqrt(s)) - sqrt(s)) / s^1.5 on [0, 1/4]
REGLAB_ALWAYS_INLINE double asin_p(double s) {
  const double s2 = s * s, s4 = s2 * s2, s8 = s4 * s4;
  const double e0 = 0.16666666666666669 + 0.07499999999998433 * s;
  const double e1 = 0.04464285714635543 + 0.030381944138531247 * s;
  const double e2 = 0.02237217294214989 + 0.017352392720869973 * s;
  const double e3 = 0.013971212973552933 + 0.011479177415184906 * s;
  const double e4 = 0.01032281435018578 + 0.005457506718640358 * s;
  const double e5 = 0.01740087944269402 - 0.014851887071247204 * s;
  const double f0 = e0 + e1 * s2, f1 = e2 + e3 * s2, f2 = e4 + e5 * s2;
  return (f0 + f1 * s4) + (f2 + 0.028757851367421566 * s4) * s8;
}

// (atan(sqrt(v)) - sqrt(v)) / v^1.5 on [0, tan^2(pi/8)]
REGLAB_ALWAYS_INLINE double atan_q(double v) {
  const double v2 = v * v, v4 = v2 * v2, v8 = v4 * v4;
  const double e0 = -0.3333333333333333 + 0.1999999999999552 * v;
  const double e1 = -0.14285714284666542 + 0.11111111015256361 * v;
  const double e2 = -0.09090904578123903 + 0.07692183190826087 * v;
  const double e3 = -0.06664511447381948 + 0.0585814891280221 * v;
  const double e4 = -0.0508544973794026 + 0.03923165829558719 * v;
  const double f0 = e0 + e1 * v2, f1 = e2 + e3 * v2;
  return (f0 + f1 * v4) + (e4 - 0.01917688711906226 * v2) * v8;
}

// acos(c) for c in [-1, 1] (NaN for NaN).
REGLAB_ALWAYS_INLINE double acos(double c) {
  const double a = std::fabs(c);
  const bool big = a > 0.5;
  const double s = big ? (1 - a) * 0.5 : a * a;  // (1 - a) is exact for a in [1/2, 1]
  const double x = big ? std::sqrt(s) : a;
  const double as = x + x * (s * asin_p(s));  // asin(x)
  const double near_half_pi = kPio2Hi - ((c < 0 ? -as : as) - kPio2Lo);
  const double near_zero = 2 * as;
  const double near_pi = kPiHi - (2 * as - kPiLo);
  return big ? (c < 0 ? near_pi : near_zero) : near_half_pi;
}

// atan2(y, x), for x and y not both zero (NaN then). Neither may be -0 (SHOT sets
// coordinates below 1e-30 to +0 first): atan2(+0, x < 0) is +pi, as glibc's.
REGLAB_ALWAYS_INLINE double atan2(double y, double x) {
  const double ax = std::fabs(x), ay = std::fabs(y);
  const bool swap = ay > ax;
  const double num = swap ? ax : ay, den = swap ? ay : ax;
  const bool reduce = num > kTanPi8 * den;
  const double u = (reduce ? num - den : num) / (reduce ? num + den : den);
  const double v = u * u;
  const double at = u + u * (v * atan_q(v));
  const double octant = reduce ? kPio4Hi + (at + kPio4Lo) : at;
  const double quadrant = swap ? kPio2Hi - (octant - kPio2Lo) : octant;
  const double half = x < 0 ? kPiHi - (quadrant - kPiLo) : quadrant;
  return y < 0 ? -half : half;
}

// PCL's normalizeHistogram sums the squares of a histogram's float bins (each
// square in float) in double, one bin after the other: a chain of dim dependent
// additions. sum_of_squares sums them in 8 lanes instead. The two sums differ by
// at most 2 dim 2^-53 times the sum (Higham's bound for sums of non-negative
// terms, each way; 2.5 with a margin), so when the square roots of both ends of
// that interval round to the same float, that float is the one PCL divides by
// (sqrt and the conversion to float are monotone): root_settled. When not (odds
// of about 1 in 10^6 per key point), PCL's own chain gives the sum.
inline bool root_settled(double sum, int dim) {
  const double bound = sum * (2.5 * dim * 0x1p-53);
  return static_cast<float>(std::sqrt(sum - bound)) == static_cast<float>(std::sqrt(sum + bound));
}

// A sum of the squares of h[0 .. dim) whose square root's float is PCL's (and
// which is zero, finite or NaN exactly when PCL's is).
template <int dim>
REGLAB_ALWAYS_INLINE double sum_of_squares(const float* h) {
  static_assert(dim % 8 == 0);
  double lane[8] = {0, 0, 0, 0, 0, 0, 0, 0};
  for (int j = 0; j < dim; j += 8)
    for (int k = 0; k < 8; ++k) lane[k] += h[j + k] * h[j + k];
  const double sum = ((lane[0] + lane[1]) + (lane[2] + lane[3])) + ((lane[4] + lane[5]) + (lane[6] + lane[7]));
  if (root_settled(sum, dim)) return sum;
  double chain = 0;  // PCL's order
  for (int j = 0; j < dim; j++) chain += h[j] * h[j];
  return chain;
}

}  // namespace reglab::shot_math
