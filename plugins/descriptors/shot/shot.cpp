// Signature of Histograms of OrienTations (Tombari, Salti & Di Stefano 2010;
// PCL SHOTEstimationOMP, 352 floats) and its colour variant SHOT-colour
// (Tombari et al. 2011; PCL SHOTColorEstimationOMP, 1344 floats): histograms of
// normal angles (and CIELab colour differences) in 32 spatial sectors of a
// repeatable local reference frame (LRF), over the whole frame as search surface.
//
// The values of PCL's SHOTLocalReferenceFrameEstimation + SHOT(Color)EstimationOMP
// (the same neighbourhoods, nearest first, and PCL's arithmetic in PCL's order,
// pcl/features/impl/shot_lrf.hpp and shot.hpp), computed faster:
//  - one k-d tree over the surface and one batched radius search per key point
//    (reglab::NearestNeighbours), shared by the LRF and the descriptor when
//    lrf_radius equals radius; the plugin used to search every key point's
//    neighbourhood four times through PCL (SHOTLocalReferenceFrameEstimationOMP
//    searches twice, then the plugin's neighbour count, then the descriptor), each
//    per-point query opening a FLANN parallel region;
//  - the histogram accumulates in a per-thread buffer, which the normalisation
//    writes to the output column; the output asks for transparent huge pages
//    (columns);
//  - the CIELab colour of every surface point once (PCL converts each neighbour's
//    RGB again for every key point whose support contains it);
//  - no per-key-point allocation (scratch buffers per thread);
//  - each neighbourhood gathered once into arrays and passed over in lanes
//    (SSE2, or an AVX2 copy: the same bits), PCL's branches made selects, the
//    angles from shot_math.hpp's acos and atan2 (within 1 ulp of the library's),
//    three quotients by constants as products with their reciprocals (within 1
//    ulp), the norm summed in lanes (shot_math::sum_of_squares): see interpolate
//    and the plugin's README.
// Equal to PCL's estimators bit for bit on real captures (tests/descriptors), with
// the LRFs of PCL's SHOTLocalReferenceFrameEstimationOMP at lrf_radius (PCL's SHOT
// estimators, left to compute their own LRFs, store a separate LRF radius as a
// float).
// Every key point's column depends on its own neighbourhood only, so the thread
// count does not change it.
//
// Key points whose LRF is invalid (too few neighbours, degenerate scatter) or
// that have fewer than 5 neighbours get a zero column and valid = false, counted
// in a single log line (PCL prints a warning per such point).
//
// As with PCL's estimators given the key point cloud as input, SHOT-colour's
// reference colour is the input point's colour, and the key point cloud
// (support::keypoint_cloud) carries positions only: black. The key point's own
// colour (Tombari 2011's definition) was tried and registered worse: README.
#include <pcl/common/colors.h>
#include <spdlog/spdlog.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#ifdef __linux__
#include <sys/mman.h>
#endif

#include "reglab/cpu.hpp"
#include "reglab/nearest.hpp"
#include "reglab/plugin.hpp"
#include "reglab/support/support.hpp"
#include "shot_math.hpp"

namespace {

// PCL's computePointSHOT and getLocalRF refuse neighbourhoods smaller than this.
constexpr size_t kMinNeighbours = 5;

constexpr int kSectors = 32;     // PCL nr_grid_sector_
constexpr int kShapeBins = 10;   // PCL nr_shape_bins_ (11 floats per sector with the wrap-around bin)
constexpr int kColourBins = 30;  // PCL nr_color_bins_ (31 floats per sector)
constexpr int kMaxAngularSectors = 32;
constexpr int kShapeDim = kSectors * (kShapeBins + 1);                // 352
constexpr int kColourDim = kShapeDim + kSectors * (kColourBins + 1);  // 1344

// PCL's constants (shot.hpp)
constexpr double kRad45 = 0.78539816339744830961566084581988;
constexpr double kRad90 = 1.5707963267948966192313216916398;
constexpr double kRad135 = 2.3561944901923449288469825374596;
constexpr double kRadPi78 = 2.7488935718910690836548129603691;

inline bool near_zero(double v) { return std::abs(v - 0.0) < 1E-15; }  // PCL areEquals(distance, 0.0)

// PCL SHOTColorEstimation::RGB2CIELAB
struct Lab {
  float L, a, b;
};
Lab rgb_to_cielab(unsigned char R, unsigned char G, unsigned char B) {
  static const std::array<float, 256> srgb = pcl::RGB2sRGB_LUT<float, 8>();
  static const std::array<float, 4000> xyz = pcl::XYZ2LAB_LUT<float, 4000>();
  const float fr = srgb[R], fg = srgb[G], fb = srgb[B];
  // white = D65
  const float x = fr * 0.412453f + fg * 0.357580f + fb * 0.180423f;
  const float y = fr * 0.212671f + fg * 0.715160f + fb * 0.072169f;
  const float z = fr * 0.019334f + fg * 0.119193f + fb * 0.950227f;
  float vx = x / 0.95047f;
  float vy = y;
  float vz = z / 1.08883f;
  vx = xyz[static_cast<size_t>(int(vx * 4000))];
  vy = xyz[static_cast<size_t>(int(vy * 4000))];
  vz = xyz[static_cast<size_t>(int(vz * 4000))];
  Lab out;
  out.L = 116.0f * vy - 16.0f;
  if (out.L > 100) out.L = 100.0f;
  out.a = 500.0f * (vx - vy);
  if (out.a > 120)
    out.a = 120.0f;
  else if (out.a < -120)
    out.a = -120.0f;
  out.b = 200.0f * (vy - vz);
  if (out.b > 120)
    out.b = 120.0f;
  else if (out.b < -120)
    out.b = -120.0f;
  // normalised as computePointSHOT does: 0 < L < 1, -1 < a < 1, -1 < b < 1
  out.L /= 100.0f;
  out.a /= 120.0f;
  out.b /= 120.0f;
  return out;
}

// The dim x n matrix of the descriptors, uninitialised: describe writes every
// column once (a described key point's by the normalisation, every other one
// zeroed at the end), so no pass zeroes it first. SHOT's columns are large (352
// or 1344 floats: 20 MB for 3800 SHOT-colour key points), and fresh pages are
// faulted in one 4 KiB page at a time on first write: measured 50 ms for 20 MB
// on the benchmark machine (a virtual machine), more than the descriptors' own
// arithmetic. Where the kernel allows it, the buffer asks for transparent huge
// pages (2 MiB; 7 ms for the same 20 MB). Only how the pages are mapped changes,
// never a value.
Eigen::MatrixXf columns(long dim, long n) {
  Eigen::MatrixXf m(dim, n);
#if defined(__linux__) && defined(MADV_HUGEPAGE)
  constexpr uintptr_t kPage = 4096;
  const size_t bytes = static_cast<size_t>(m.size()) * sizeof(float);
  if (bytes >= (size_t{4} << 20)) {
    const auto begin = (reinterpret_cast<uintptr_t>(m.data()) + kPage - 1) & ~(kPage - 1);
    const auto end = (reinterpret_cast<uintptr_t>(m.data()) + bytes) & ~(kPage - 1);
    if (end > begin) (void)madvise(reinterpret_cast<void*>(begin), end - begin, MADV_HUGEPAGE);  // a hint only
  }
#endif
  return m;
}

// One key point's neighbours, one array per quantity (interpolate's passes).
struct Frames {
  std::vector<float> dx, dy, dz;                   // neighbour - key point
  std::vector<float> nx, ny, nz, nw;               // the neighbour's normal (PCL's 4 floats)
  std::vector<float> L, A, B;                      // its CIELab colour (SHOT-colour)
  std::vector<double> shape, colour;               // PCL's binDistanceShape / binDistanceColor (-1: no normal)
  std::vector<double> x, y, z, distance;           // in the LRF (PCL's float dots), |neighbour - key point|
  std::vector<double> inclination, azimuth;        // PCL's acos and atan2 (shot_math's)
  std::vector<int> sector;                         // PCL desc_index
  std::vector<int> radial_to, incl_to, azimuth_to; // the sector the share goes to, -1 for none
  std::vector<float> radial_share, incl_share, azimuth_share;
  std::vector<double> radial_weight, incl_weight, azimuth_weight;  // the own bin's terms (azimuth: 0 for none)
  std::vector<int> skip;                           // PCL's continue: no normal, or at distance 0
  // Per channel (shape, colour), the five bins each neighbour adds to and the
  // floats it adds (PCL's order: the cosine's neighbour bin, the radial,
  // inclination and azimuth shares, the own bin), the spare float (index
  // kColourDim of the histogram) for those PCL does not make. The shares' floats
  // are the ones above.
  struct Channel {
    std::vector<int> to[5];
    std::vector<float> neighbour_share, own;
  } channel[2];
  // room for n neighbours: the arrays only grow (their entries are all written
  // before they are read), so a smaller neighbourhood after a larger one
  // neither frees nor zero-fills
  void resize(size_t n) {
    if (skip.size() >= n) return;
    for (auto* v : {&dx, &dy, &dz, &nx, &ny, &nz, &nw, &L, &A, &B, &radial_share, &incl_share, &azimuth_share})
      v->resize(n);
    for (auto& c : channel) {
      for (auto& v : c.to) v.resize(n);
      c.neighbour_share.resize(n), c.own.resize(n);
    }
    for (auto* v : {&x, &y, &z, &distance, &shape, &colour, &inclination, &azimuth, &radial_weight, &incl_weight,
                    &azimuth_weight})
      v->resize(n);
    for (auto* v : {&sector, &radial_to, &incl_to, &azimuth_to, &skip}) v->resize(n);
  }
};

// Per-thread scratch, sized on first use.
struct Scratch {
  std::vector<double> v0, v1, v2;               // local_rf's neighbours
  Frames frames;                                // the neighbourhood, one array per quantity
  std::vector<float> hist{std::vector<float>(kColourDim + 1)};  // the histogram, and the spare float
};


// local_rf's sign counts: how many of the n neighbours (v0, v1, v2) lie on the
// positive side (dot >= 0) of axes t and u, PCL's dot (below).
REGLAB_ALWAYS_INLINE void signs_lanes(const double* __restrict v0, const double* __restrict v1, const double* __restrict v2,
                              const double* t, const double* u, size_t n, long& t_plus, long& u_plus) {
  const double t0 = t[0], t1 = t[1], t2 = t[2], u0 = u[0], u1 = u[1], u2 = u[2];
  long tp = 0, up = 0;
  for (size_t i = 0; i < n; ++i) {
    tp += ((v0[i] * t0 + v1[i] * t1) + v2[i] * t2) >= 0;
    up += ((v0[i] * u0 + v1[i] * u1) + v2[i] * u2) >= 0;
  }
  t_plus = tp, u_plus = up;
}
void signs_baseline(const double* v0, const double* v1, const double* v2, const double* t, const double* u, size_t n,
                    long& t_plus, long& u_plus) {
  signs_lanes(v0, v1, v2, t, u, n, t_plus, u_plus);
}
#if defined(__GNUC__) && defined(__x86_64__)
__attribute__((target("avx2"))) void signs_avx2(const double* v0, const double* v1, const double* v2, const double* t,
                                                const double* u, size_t n, long& t_plus, long& u_plus) {
  signs_lanes(v0, v1, v2, t, u, n, t_plus, u_plus);
}
#endif
void signs(const double* v0, const double* v1, const double* v2, const double* t, const double* u, size_t n,
           long& t_plus, long& u_plus) {
#if defined(__GNUC__) && defined(__x86_64__)
  if (reglab::use_avx2()) return signs_avx2(v0, v1, v2, t, u, n, t_plus, u_plus);
#endif
  signs_baseline(v0, v1, v2, t, u, n, t_plus, u_plus);
}

// PCL SHOTLocalReferenceFrameEstimation::getLocalRF over the n neighbours
// gathered in f (their offsets from the key point, f.dx, f.dy, f.dz, and
// distances, f.distance) at radius `r`. False when PCL returns a NaN frame.
bool local_rf(const Frames& f, size_t n, double r, Scratch& s, Eigen::Matrix3f& rf) {
  if (s.v0.size() < n) s.v0.resize(n), s.v1.resize(n), s.v2.resize(n);
  double* v0 = s.v0.data();  // PCL's vij, the neighbours other than the key point, in double
  double* v1 = s.v1.data();
  double* v2 = s.v2.data();
  // PCL's cov_m += distance * (v^T v): Eigen makes it (distance v)^T v, element
  // (i, j) += v_j (distance v_i), and the solver reads the lower triangle only
  double c00 = 0, c10 = 0, c20 = 0, c11 = 0, c21 = 0, c22 = 0;
  double sum = 0.0;
  int valid_nn_points = 0;
  for (size_t i_idx = 0; i_idx < n; ++i_idx) {
    const float dx = f.dx[i_idx], dy = f.dy[i_idx], dz = f.dz[i_idx];
    if ((dx == 0.0f) & (dy == 0.0f) & (dz == 0.0f)) continue;  // PCL: the point is the key point
    const double a = dx, b = dy, c = dz;
    v0[valid_nn_points] = a, v1[valid_nn_points] = b, v2[valid_nn_points] = c;
    const double distance = r - f.distance[i_idx];
    const double w0 = distance * a, w1 = distance * b, w2 = distance * c;
    c00 += a * w0;
    c10 += a * w1;
    c20 += a * w2;
    c11 += b * w1;
    c21 += b * w2;
    c22 += c * w2;
    sum += distance;
    valid_nn_points++;
  }
  if (valid_nn_points < 5) return false;
  Eigen::Matrix3d cov_m;
  cov_m << c00, c10, c20, c10, c11, c21, c20, c21, c22;
  cov_m /= sum;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(cov_m);
  const double& e1c = solver.eigenvalues()[0];
  const double& e2c = solver.eigenvalues()[1];
  const double& e3c = solver.eigenvalues()[2];
  if (!std::isfinite(e1c) || !std::isfinite(e2c) || !std::isfinite(e3c)) return false;

  // Disambiguation. PCL's vij.row(ne).dot(axis), 4 doubles whose last are 0, is
  // (v0 a0 + v1 a1) + v2 a2 (Eigen's unrolled sum, (e0 + e1) + (e2 + e3), with
  // e3 = 0: only the sign is used, and a zero's sign does not change it)
  Eigen::Vector3d tangent = solver.eigenvectors().col(2);
  Eigen::Vector3d normal = solver.eigenvectors().col(0);
  const auto dot = [&](int ne, const Eigen::Vector3d& axis) {
    return (v0[ne] * axis[0] + v1[ne] * axis[1]) + v2[ne] * axis[2];
  };
  long tangent_plus = 0, normal_plus = 0;  // neighbours on each axis' positive side (counts: in any order)
  signs(v0, v1, v2, tangent.data(), normal.data(), static_cast<size_t>(valid_nn_points), tangent_plus, normal_plus);
  const int plusNormal = static_cast<int>(normal_plus), plusTangentDirection1 = static_cast<int>(tangent_plus);
  // PCL's sign disambiguation of an axis: towards the majority of the neighbours,
  // at a tie towards the majority of the 5 around the median one
  const auto disambiguate = [&](int plus, auto& axis) {
    plus = 2 * plus - valid_nn_points;
    if (plus == 0) {
      const int points = 5;
      const int medianIndex = valid_nn_points / 2;
      for (int i = -points / 2; i <= points / 2; i++)
        if (dot(medianIndex - i, axis) > 0) plus++;
      if (plus < points / 2 + 1) axis *= -1;
    } else if (plus < 0) {
      axis *= -1;
    }
  };
  disambiguate(plusTangentDirection1, tangent);
  disambiguate(plusNormal, normal);
  rf.row(0).matrix() = tangent.cast<float>();
  rf.row(2).matrix() = normal.cast<float>();
  rf.row(1).matrix() = rf.row(2).cross(rf.row(0));
  return rf.allFinite();
}

// The radii PCL's computeFeature derives from the search radius.
struct Radii {
  double r1_4, r1_2, r3_4;
  double inv_r1_2;  // 1 / r1_2
  explicit Radii(double r) : r1_4(r / 4), r1_2(r / 2), r3_4((r * 3) / 4), inv_r1_2(1 / r1_2) {}
};

// interpolate's passes over one key point's neighbours. PCL's interpolation
// (SHOTEstimationBase::interpolateSingleChannel, SHOTColorEstimation::
// interpolateDoubleChannel) branches on every neighbour, half one way, half the
// other (sector, husk, hemisphere, azimuth side), and those mispredicted branches
// were most of its time (issue 20). Here the same arithmetic runs in lanes over
// the gathered neighbourhood (gather: offsets, normals, colours, distances):
//  - bins: the positions in the LRF (PCL's float dots) and the shape bins;
//  - geometry: inclination and azimuth (shot_math's acos and atan2, within 1 ulp
//    of the library's), PCL's sector, and for the radial, inclination and
//    azimuth interpolation the sector each share goes to (or none), the share as
//    PCL adds it (a float) and the own bin's weight term;
//  - channel (shape, then colour): the five bins each neighbour adds to, its
//    cosine-neighbour share and the own bin's weight, PCL's sum in PCL's order;
// then one scalar pass adds each neighbour's five floats per channel to their
// bins, or to a spare float those PCL does not make. A neighbour's five bins are
// distinct (different sectors, or the cosine's neighbour bin in its own sector),
// the channels' bins are disjoint, and the neighbours come in PCL's order, so
// each bin sums PCL's floats in PCL's order. (PCL's `-= v` is `+= -v`, `a - b`
// is `a + -b`, and `w += 0.0` leaves a positive w as it is.)
// Each pass is a loop the compiler vectorises: two doubles at a time at the
// baseline (SSE2), four in the AVX2 copy (the same operations, so the same bits:
// no FMA).
REGLAB_ALWAYS_INLINE void angle_lanes(const double* __restrict x, const double* __restrict y, const double* __restrict z,
                              const double* __restrict distance, double* __restrict inclination,
                              double* __restrict azimuth, size_t n) {
  for (size_t i = 0; i < n; ++i) {
    const double c = z[i] / distance[i];
    inclination[i] = reglab::shot_math::acos(c < -1.0 ? -1.0 : (c > 1.0 ? 1.0 : c));
    azimuth[i] = reglab::shot_math::atan2(y[i], x[i]);
  }
}

REGLAB_ALWAYS_INLINE void share_lanes(const double* __restrict x, const double* __restrict y, const double* __restrict z,
                              const double* __restrict distance, const double* __restrict inclination,
                              const double* __restrict azimuth, const double* __restrict shape, const Radii& R,
                              int* __restrict sector, int* __restrict radial_to, int* __restrict incl_to,
                              int* __restrict azimuth_to, float* __restrict radial_share,
                              float* __restrict incl_share, float* __restrict azimuth_share,
                              double* __restrict radial_weight, double* __restrict incl_weight,
                              double* __restrict azimuth_weight, int* __restrict skip, size_t n) {
  for (size_t i = 0; i < n; ++i) {
    const double xi = x[i], yi = y[i], zi = z[i], d = distance[i];
    skip[i] = (shape[i] < 0) | near_zero(d);  // PCL's continue: no normal (bin -1 here), distance 0
    // PCL's sector, its conditions combined without short circuits
    const int bit4 = (yi > 0) | ((yi == 0.0) & (xi < 0));
    const int bit3 = bit4 ^ ((xi > 0) | ((xi == 0.0) & (yi > 0)));  // PCL: cond ? !bit4 : bit4
    const int same_sign = (xi * yi > 0) | (xi == 0.0);
    const double ax = std::abs(xi), ay = std::abs(yi);
    // PCL: same_sign ? (|x| >= |y| ? 0 : 4) : (|x| > |y| ? 4 : 0), on finite x and y
    const int half = (same_sign & (ax < ay)) | ((same_sign ^ 1) & (ax > ay));
    const int outer = d > R.r1_2;  // 2 radii
    const int desc = (((bit4 << 3) + (bit3 << 2)) << 1) + 4 * half + (zi > 0) + 2 * outer;
    sector[i] = desc;
    // radial: from the outer husk's middle inwards, from the inner husk's middle outwards
    // PCL's (d - r3_4) / r1_2 or (d - r1_4) / r1_2, the quotient as a product with
    // the reciprocal (within 1 ulp of it, as the two below: README)
    const double radial = (d - (outer ? R.r3_4 : R.r1_4)) * R.inv_r1_2;
    const int radial_shares = outer ? !(d > R.r3_4) : !(d < R.r1_4);
    radial_weight[i] = outer == radial_shares ? 1 + radial : 1 - radial;
    radial_to[i] = radial_shares ? desc + (outer ? -2 : 2) : -1;
    radial_share[i] = outer ? -static_cast<float>(radial) : static_cast<float>(radial);
    // PCL: inclination > 90 degrees, or at 90 degrees with z <= 0: exactly z <= 0
    // (acos(z / d) > pi/2 for z < 0, == pi/2 for z == 0, <= pi/2 for z > 0)
    const double inc = inclination[i];
    const int lower = zi <= 0;
    const double incl = (inc - (lower ? kRad135 : kRad45)) * (1 / kRad90);
    const int incl_shares = lower ? !(inc > kRad135) : !(inc < kRad45);
    incl_weight[i] = lower == incl_shares ? 1 + incl : 1 - incl;
    incl_to[i] = incl_shares ? desc + (lower ? 1 : -1) : -1;
    incl_share[i] = lower ? -static_cast<float>(incl) : static_cast<float>(incl);
    // azimuth, when the neighbour is off the LRF's z axis
    const int has_azimuth = (yi != 0.0) | (xi != 0.0);
    double azimuth_distance = (azimuth[i] - (-kRadPi78 + kRad45 * (desc >> 2))) * (1 / kRad45);  // PCL: start + span * sel
    azimuth_distance = (std::max)(-0.5, std::min(azimuth_distance, 0.5));
    const int up = azimuth_distance > 0;
    // PCL: (desc + 4) % 32 or (desc - 4 + 32) % 32, of non-negative values
    static_assert(kMaxAngularSectors == 32);
    azimuth_to[i] = has_azimuth ? (desc + (up ? 4 : kMaxAngularSectors - 4)) & 31 : -1;
    azimuth_share[i] = static_cast<float>(std::abs(azimuth_distance));
    azimuth_weight[i] = has_azimuth ? (up ? 1 - azimuth_distance : 1 + azimuth_distance) : 0.0;
  }
}

// The neighbours in the LRF: PCL's float dot products in Eigen's order for a
// Vector4f, (d0 f0 + d2 f2) + (d1 f1 + d3 f3) with d3 f3 = 0 for the positions
// (values below 1e-30 set to 0, "to avoid numerical problems") and the normal's
// n3 f3 kept (a NaN there is PCL's NaN bin), and PCL's createBinDistanceShape.
// dx, dy, dz and nx are overwritten (the float coordinates, the float cosine).
REGLAB_ALWAYS_INLINE void frame_of(float* __restrict dx, float* __restrict dy, float* __restrict dz,
                           float* __restrict nx, const float* __restrict ny, const float* __restrict nz,
                           const float* __restrict nw, const float* rf, double* __restrict x,
                           double* __restrict y, double* __restrict z, double* __restrict shape, size_t n) {
  const float x0 = rf[0], x1 = rf[1], x2 = rf[2], y0 = rf[3], y1 = rf[4], y2 = rf[5], z0 = rf[6], z1 = rf[7],
              z2 = rf[8];
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const auto finite = [](float v) -> int { return std::abs(v) <= std::numeric_limits<float>::max(); };
  for (size_t i = 0; i < n; ++i) {  // in float, in place: the dots
    const float px = (dx[i] * x0 + dz[i] * x2) + (dy[i] * x1 + 0.0f);
    const float py = (dx[i] * y0 + dz[i] * y2) + (dy[i] * y1 + 0.0f);
    const float pz = (dx[i] * z0 + dz[i] * z2) + (dy[i] * z1 + 0.0f);
    const float cosine = (nx[i] * z0 + nz[i] * z2) + (ny[i] * z1 + nw[i] * 0.0f);
    dx[i] = px, dy[i] = py, dz[i] = pz;
    nx[i] = (finite(nx[i]) & finite(ny[i]) & finite(nz[i])) ? cosine : nan;
  }
  const auto flush = [](double v) { return std::abs(v) < 1E-30 ? 0.0 : v; };
  for (size_t i = 0; i < n; ++i) {  // in double
    x[i] = flush(dx[i]);
    y[i] = flush(dy[i]);
    z[i] = flush(dz[i]);
    double cosine = nx[i];
    cosine = cosine > 1.0 ? 1.0 : cosine;
    cosine = cosine < -1.0 ? -1.0 : cosine;
    const double bin = ((1.0 + cosine) * kShapeBins) / 2;
    shape[i] = bin == bin ? bin : -1.0;  // PCL skips a neighbour whose bin is not finite (NaN: no normal)
  }
}

// PCL SHOTColorEstimation's colour bins: the L1 distance of the neighbours' CIELab
// colours from the reference's (in float, as PCL computes it).
REGLAB_ALWAYS_INLINE void colour_of(const float* __restrict L, const float* __restrict A, const float* __restrict B,
                            float ref_l, float ref_a, float ref_b, double* __restrict colour, size_t n) {
  for (size_t i = 0; i < n; ++i) {
    double d = (std::fabs(ref_l - L[i]) + ((std::fabs(ref_a - A[i]) + std::fabs(ref_b - B[i])) / 2)) / 3;
    d = d > 1.0 ? 1.0 : d;
    d = d < 0.0 ? 0.0 : d;
    colour[i] = d * kColourBins;
  }
}

// The neighbours' distances, PCL's sqrt in double of the search's float squares.
REGLAB_ALWAYS_INLINE void distance_of(const float* __restrict d2, double* __restrict distance, size_t n) {
  for (size_t i = 0; i < n; ++i) distance[i] = std::sqrt(static_cast<double>(d2[i]));
}

REGLAB_ALWAYS_INLINE void bins_lanes(Frames& f, const float* rf, bool colour, const Lab& ref, size_t n) {
  frame_of(f.dx.data(), f.dy.data(), f.dz.data(), f.nx.data(), f.ny.data(), f.nz.data(), f.nw.data(), rf,
           f.x.data(), f.y.data(), f.z.data(), f.shape.data(), n);
  if (colour) colour_of(f.L.data(), f.A.data(), f.B.data(), ref.L, ref.a, ref.b, f.colour.data(), n);
}

REGLAB_ALWAYS_INLINE void geometry_lanes(Frames& f, const double* shape, const Radii& R, size_t n) {
  angle_lanes(f.x.data(), f.y.data(), f.z.data(), f.distance.data(), f.inclination.data(), f.azimuth.data(), n);
  share_lanes(f.x.data(), f.y.data(), f.z.data(), f.distance.data(), f.inclination.data(), f.azimuth.data(), shape, R,
              f.sector.data(), f.radial_to.data(), f.incl_to.data(), f.azimuth_to.data(), f.radial_share.data(),
              f.incl_share.data(), f.azimuth_share.data(), f.radial_weight.data(), f.incl_weight.data(),
              f.azimuth_weight.data(), f.skip.data(), n);
}

// One channel's bins (`bins` of them, values 0 to bins: PCL's binDistance; -1 for
// a neighbour without a normal, skipped): the five bins each neighbour adds to
// (sectors of `stride` floats from `offset`; `spare` for a share PCL does not
// make, and for all five of a skipped neighbour) and the two floats of its own.
REGLAB_ALWAYS_INLINE void channel_of(const double* __restrict value, int bins, int stride, int offset, int spare,
                             const int* __restrict sector, const int* __restrict radial_to,
                             const int* __restrict incl_to, const int* __restrict azimuth_to,
                             const int* __restrict skip, const double* __restrict radial_weight,
                             const double* __restrict incl_weight, const double* __restrict azimuth_weight,
                             int* __restrict to0, int* __restrict to1, int* __restrict to2, int* __restrict to3,
                             int* __restrict to4, float* __restrict neighbour_share, float* __restrict own, size_t n) {
  // in double lanes: the bin (to4 for now) and its neighbour bin (to0), the floats
  for (size_t i = 0; i < n; ++i) {
    const double v = value[i];
    const int st = static_cast<int>(v + 0.5);  // PCL floor(v + 0.5), of v >= 0 (or -1: skipped, unused)
    const double step = st;
    const double bin = v - step;
    // PCL: (st + 1) % bins or (st - 1 + bins) % bins, each below 2 bins
    double nb = bin > 0 ? step + 1 : step - 1 + bins;
    nb -= nb >= bins ? bins : 0;
    to4[i] = st;
    to0[i] = static_cast<int>(nb);
    neighbour_share[i] = static_cast<float>(std::abs(bin));
    double w = 1 - std::abs(bin);
    w += radial_weight[i];
    w += incl_weight[i];
    w += azimuth_weight[i];
    own[i] = static_cast<float>(w);
  }
  // in int lanes: the five bins
  for (size_t i = 0; i < n; ++i) {
    const int st = to4[i], nb = to0[i], base = offset + sector[i] * stride, skipped = skip[i];
    to0[i] = skipped ? spare : base + nb;
    to1[i] = (skipped | (radial_to[i] < 0)) ? spare : offset + radial_to[i] * stride + st;
    to2[i] = (skipped | (incl_to[i] < 0)) ? spare : offset + incl_to[i] * stride + st;
    to3[i] = (skipped | (azimuth_to[i] < 0)) ? spare : offset + azimuth_to[i] * stride + st;
    to4[i] = skipped ? spare : base + st;
  }
}

// Channel c's bins of `value` (kShapeBins for the shape, kColourBins for the colour).
REGLAB_ALWAYS_INLINE void channel_lanes(Frames& f, int c, const double* value, size_t n) {
  const int bins = c == 0 ? kShapeBins : kColourBins, offset = c == 0 ? 0 : kShapeDim;
  auto& ch = f.channel[c];
  channel_of(value, bins, bins + 1, offset, kColourDim, f.sector.data(), f.radial_to.data(), f.incl_to.data(),
             f.azimuth_to.data(), f.skip.data(), f.radial_weight.data(), f.incl_weight.data(),
             f.azimuth_weight.data(), ch.to[0].data(), ch.to[1].data(), ch.to[2].data(), ch.to[3].data(),
             ch.to[4].data(), ch.neighbour_share.data(), ch.own.data(), n);
}

// The lane passes of interpolate, bins to channels, in one kernel: its baseline
// and AVX2 copies (the same operations, so the same bits), chosen per call.
REGLAB_ALWAYS_INLINE void passes_lanes(Frames& f, const float* rf, bool colour, const Lab& ref, const Radii& R,
                                       size_t n) {
  bins_lanes(f, rf, colour, ref, n);
  geometry_lanes(f, f.shape.data(), R, n);
  channel_lanes(f, 0, f.shape.data(), n);
  if (colour) channel_lanes(f, 1, f.colour.data(), n);
}
void distances_baseline(Frames& f, const float* d2, size_t n) { distance_of(d2, f.distance.data(), n); }
void passes_baseline(Frames& f, const float* rf, bool colour, const Lab& ref, const Radii& R, size_t n) {
  passes_lanes(f, rf, colour, ref, R, n);
}
#if defined(__GNUC__) && defined(__x86_64__)
__attribute__((target("avx2"))) void distances_avx2(Frames& f, const float* d2, size_t n) {
  distance_of(d2, f.distance.data(), n);
}
__attribute__((target("avx2"))) void passes_avx2(Frames& f, const float* rf, bool colour, const Lab& ref,
                                                 const Radii& R, size_t n) {
  passes_lanes(f, rf, colour, ref, R, n);
}
#endif
void distances(Frames& f, const float* d2, size_t n) {
#if defined(__GNUC__) && defined(__x86_64__)
  if (reglab::use_avx2()) return distances_avx2(f, d2, n);
#endif
  distances_baseline(f, d2, n);
}
void passes(Frames& f, const float* rf, bool colour, const Lab& ref, const Radii& R, size_t n) {
#if defined(__GNUC__) && defined(__x86_64__)
  if (reglab::use_avx2()) return passes_avx2(f, rf, colour, ref, R, n);
#endif
  passes_baseline(f, rf, colour, ref, R, n);
}

// The scalar pass: each neighbour's five floats per channel (kChannels: 1 for
// SHOT, 2 for SHOT-colour) into `hist` (dim + 1 floats: the last is the spare).
template <int kChannels>
void add_shares(const Frames& f, size_t n, float* hist) {
  const Frames::Channel& s = f.channel[0];
  const Frames::Channel& c = f.channel[kChannels - 1];
  for (size_t i = 0; i < n; ++i) {
    hist[s.to[0][i]] += s.neighbour_share[i];
    hist[s.to[1][i]] += f.radial_share[i];
    hist[s.to[2][i]] += f.incl_share[i];
    hist[s.to[3][i]] += f.azimuth_share[i];
    hist[s.to[4][i]] += s.own[i];
    if constexpr (kChannels == 2) {
      hist[c.to[0][i]] += c.neighbour_share[i];
      hist[c.to[1][i]] += f.radial_share[i];
      hist[c.to[2][i]] += f.incl_share[i];
      hist[c.to[3][i]] += f.azimuth_share[i];
      hist[c.to[4][i]] += c.own[i];
    }
  }
}

// One key point's neighbourhood `nn` into f, one array per quantity: each
// neighbour's offset from the key point (PCL's Vector4f difference), normal and
// (kColour) CIELab colour, and its distance.
template <bool kColour>
void gather(const reglab::Cloud& surface, const std::vector<Lab>& lab, const Eigen::Vector4f& central_point,
            const reglab::Neighbourhood& nn, Frames& f) {
  const size_t n = nn.size();
  f.resize(n);
  for (size_t i = 0; i < n; ++i) {
    const auto& p = surface[static_cast<size_t>(nn[i])];
    f.dx[i] = p.x - central_point[0];
    f.dy[i] = p.y - central_point[1];
    f.dz[i] = p.z - central_point[2];
    f.nx[i] = p.data_n[0];
    f.ny[i] = p.data_n[1];
    f.nz[i] = p.data_n[2];
    f.nw[i] = p.data_n[3];
    if constexpr (kColour) {
      const Lab& c = lab[static_cast<size_t>(nn[i])];
      f.L[i] = c.L, f.A[i] = c.a, f.B[i] = c.b;
    }
  }
  distances(f, nn.sq_distance, n);
}

// PCL's interpolation (above) of the n neighbours gathered in f, in the LRF `rf`,
// into `hist` (dim + 1 floats, zero on entry; the last is the spare). Entries a
// skipped neighbour would not have (no azimuth on the LRF's z axis, no angle at
// distance 0) are computed anyway and never added.
template <bool kColour>
void interpolate(Frames& f, size_t n, const Lab& ref, const Eigen::Matrix3f& rf, const Radii& R, float* hist) {
  const float frame[9] = {rf(0, 0), rf(0, 1), rf(0, 2), rf(1, 0), rf(1, 1), rf(1, 2), rf(2, 0), rf(2, 1), rf(2, 2)};
  passes(f, frame, kColour, ref, R, n);
  add_shares<kColour ? 2 : 1>(f, n, hist);
}

// PCL's normalizeHistogram: the histogram divided by its L2 norm, the square of
// each float bin, in float, summed in double, the float of its square root
// (shot_math::sum_of_squares: in lanes, PCL's float). Returns the norm, whose
// float is the one PCL divides by (finite and positive exactly when PCL's is).
// The squares and the division run 8 floats at a time in the AVX2 copy (issue
// 20: PCL's chain of additions and the division were a third of SHOT-colour's
// time on a small scene).
template <int dim>
REGLAB_ALWAYS_INLINE double normalise_lanes(const float* __restrict hist, float* __restrict shot) {
  const double acc_norm = std::sqrt(reglab::shot_math::sum_of_squares<dim>(hist));
  const float norm = static_cast<float>(acc_norm);
  for (int j = 0; j < dim; j++) shot[j] = hist[j] / norm;
  return acc_norm;
}
template <int dim>
double normalise_baseline(const float* hist, float* shot) {
  return normalise_lanes<dim>(hist, shot);
}
#if defined(__GNUC__) && defined(__x86_64__)
template <int dim>
__attribute__((target("avx2"))) double normalise_avx2(const float* hist, float* shot) {
  return normalise_lanes<dim>(hist, shot);
}
#endif
template <int dim>
double normalise(const float* hist, float* shot) {
#if defined(__GNUC__) && defined(__x86_64__)
  if (reglab::use_avx2()) return normalise_avx2<dim>(hist, shot);
#endif
  return normalise_baseline<dim>(hist, shot);
}

// PCL SHOTEstimation(Color)::computePointSHOT after the neighbour count check:
// the bins, the interpolation, L2 normalisation (PCL normalizeHistogram), into
// `shot` (dim floats, zero on entry: a column of the output). Returns the norm
// PCL divides by. PCL's column is finite and non-zero (the plugin's test of a
// valid descriptor) exactly when that norm is finite and positive: a bin whose
// float square is 0 (or infinite) leaves 0 / 0, x / 0 (or x / inf = 0 everywhere)
// in PCL's column, and a NaN bin makes the norm NaN.
template <bool kColour>
double point_shot(Scratch& s, size_t n, const Lab& ref, const Eigen::Matrix3f& rf, const Radii& R, float* shot) {
  constexpr int dim = kColour ? kColourDim : kShapeDim;
  float* hist = s.hist.data();  // kColourDim + 1 floats: the spare is the last
  std::fill(hist, hist + dim, 0.0f);
  interpolate<kColour>(s.frames, n, ref, rf, R, hist);
  return normalise<dim>(hist, shot);
}

class Shot : public reglab::Descriptor {
 public:
  explicit Shot(const reglab::Params& p)
      : radius_(p.length("radius")), lrf_radius_(p.length("lrf_radius")), colour_mode_(p.str("color")),
        threads_(p.integer("threads")) {}

  reglab::Descriptors describe(const reglab::Frame& frame, const reglab::Keypoints& kp) const override {
    // "auto": SHOT-colour when the frame has colour, plain SHOT when it has none
    const bool color = colour_mode_ == "true" || (colour_mode_ == "auto" && reglab::has_colour(*frame.cloud));
    const long dim = color ? kColourDim : kShapeDim;
    reglab::Descriptors d;
    d.data = columns(dim, static_cast<long>(kp.size()));
    d.valid.assign(kp.size(), false);
    if (kp.size() == 0) return d;
    reglab::support::require_points(frame, 1, "shot");
    if (color && !reglab::has_colour(*frame.cloud))
      throw reglab::InputError("shot: color: true but frame '" + frame.id + "' has no colour (every point is black)",
                               "use color: false (or auto: colour when the cloud has it) or a coloured cloud");
    const double radius = reglab::support::length_m(radius_, "radius", frame, "shot");
    double lrf_radius = reglab::support::length_m(lrf_radius_, "lrf_radius", frame, "shot");
    if (!(lrf_radius > 0)) lrf_radius = radius;
    const int nthreads = reglab::support::threads(threads_);

    // The search surface: finite points with finite normals (PCL warns per point
    // about NaN normals in a neighbourhood, and they carry no information).
    const auto surface_ptr = reglab::support::surface_with_normals(frame, "shot");
    const reglab::Cloud& surface = *surface_ptr;
    if (surface.size() < kMinNeighbours) {
      spdlog::info("shot: frame '{}' has {} points with normals; all {} key points are marked invalid", frame.id,
                   surface.size(), kp.size());
      d.data.setZero();
      return d;
    }
    // The input points as PCL's estimators see them (support::keypoint_cloud):
    // the positions, w = 1, colour black.
    const auto keypoints = reglab::support::keypoint_cloud(kp);

    // One tree, one batched search of the key points (two when the LRF has its own
    // radius: the LRFs first), each neighbourhood used as the search finds it
    // (visit_neighbours), never stored. surface is dense: its indices are the tree's.
    const reglab::NearestNeighbours index(surface);
    std::vector<int> finite;
    for (size_t i = 0; i < kp.size(); ++i)
      if (kp.positions[i].allFinite()) finite.push_back(static_cast<int>(i));
    std::vector<Eigen::Vector3f> queries(finite.size());
    for (size_t q = 0; q < finite.size(); ++q) queries[q] = kp.positions[static_cast<size_t>(finite[q])];
    const bool shared = lrf_radius == radius;

    // CIELab once per surface point (SHOT-colour).
    std::vector<Lab> lab(color ? surface.size() : 0);
    if (color) {
#pragma omp parallel for num_threads(nthreads) schedule(static)
      for (long i = 0; i < static_cast<long>(surface.size()); ++i) {
        const auto& p = surface[static_cast<size_t>(i)];
        lab[static_cast<size_t>(i)] = rgb_to_cielab(p.r, p.g, p.b);
      }
    }

    const Radii R(radius);
    // 0 described, 1 no valid LRF (also: no neighbour at all, never visited), 2 too
    // few neighbours, 3 empty or non-finite descriptor; 4 while a valid LRF of its
    // own radius waits for the descriptor's search
    std::vector<char> status(finite.size(), 1);
    std::vector<Eigen::Matrix3f> lrf(shared ? 0 : finite.size());
    if (!shared)
      index.visit_neighbours(queries, lrf_radius, nthreads, true, [&](size_t q, const reglab::Neighbourhood& nn) {
        thread_local Scratch s;
        const Eigen::Vector4f central_point = (*keypoints)[static_cast<size_t>(finite[q])].getVector4fMap();
        gather<false>(surface, lab, central_point, nn, s.frames);
        if (local_rf(s.frames, nn.size(), lrf_radius, s, lrf[q])) status[q] = 4;
      });
    index.visit_neighbours(queries, radius, nthreads, true, [&](size_t q, const reglab::Neighbourhood& nn) {
      thread_local Scratch s;
      const auto i = static_cast<size_t>(finite[q]);
      const reglab::Point& input = (*keypoints)[i];
      const Eigen::Vector4f central_point = input.getVector4fMap();
      Eigen::Matrix3f rf;
      if (color)
        gather<true>(surface, lab, central_point, nn, s.frames);
      else
        gather<false>(surface, lab, central_point, nn, s.frames);
      if (shared) {
        if (!local_rf(s.frames, nn.size(), lrf_radius, s, rf)) return;  // status 1
      } else {
        if (status[q] != 4) return;  // no valid LRF
        rf = lrf[q];
      }
      if (nn.size() < kMinNeighbours) {
        status[q] = 2;
        return;
      }
      status[q] = 0;
      float* column = d.data.col(static_cast<long>(i)).data();  // written whole by the normalisation
      const double norm = color ? point_shot<true>(s, nn.size(), rgb_to_cielab(input.r, input.g, input.b), rf, R,
                                                   column)
                                : point_shot<false>(s, nn.size(), Lab{}, rf, R, column);
      if (!(std::isfinite(norm) && norm > 0)) status[q] = 3;
    });
    // a key point with a valid LRF of its own radius and no neighbour within
    // `radius` (never visited by the second search) has too few neighbours
    for (auto& st : status)
      if (st == 4) st = 2;
    size_t bad_lrf = kp.size() - finite.size(), sparse = 0, non_finite = 0;
    for (size_t q = 0; q < finite.size(); ++q) {
      if (status[q] == 0) d.valid[static_cast<size_t>(finite[q])] = true;
      bad_lrf += status[q] == 1;
      sparse += status[q] == 2;
      non_finite += status[q] == 3;
    }
    for (size_t i = 0; i < kp.size(); ++i)  // the columns no normalisation wrote (or a NaN one)
      if (!d.valid[i]) d.data.col(static_cast<long>(i)).setZero();
    const size_t invalid = bad_lrf + sparse + non_finite;
    if (invalid)
      spdlog::info(
          "shot: {} of {} key points marked invalid ({} without a valid local reference frame within {:.4f} m, {} with "
          "fewer than {} neighbours within {:.4f} m, {} empty descriptors)",
          invalid, kp.size(), bad_lrf, lrf_radius, sparse, kMinNeighbours, radius, non_finite);
    return d;
  }

 private:
  // the parameters, read once
  reglab::Length radius_, lrf_radius_;
  std::string colour_mode_;  // false, true or auto
  long long threads_;
};

}  // namespace

REGLAB_PLUGIN(Shot, "shot", "1.0.0",
              "Signature of Histograms of OrienTations, 352 floats, or SHOT-colour, 1344 (Tombari 2010/2011, PCL "
              "SHOTEstimationOMP's values)",
              {reglab::p_length("radius", "10res", 1e-4, 10.0,
                                "descriptor support radius; 10res is about 7.5 cm after a 1 cm voxel grid"),
               reglab::p_length("lrf_radius", "0", 0.0, 10.0, "local reference frame radius (0 = same as radius)"),
               reglab::p_enum("color", "false", {"false", "true", "auto"},
                              "SHOT-colour (1344 floats, adds CIELab colour): true needs a coloured cloud; auto uses "
                              "colour when the frame has it (both frames of a pair must agree)"),
               reglab::p_int("threads", 0, 0, 1024, "OpenMP threads (0 = this run's share of the thread budget)")})
