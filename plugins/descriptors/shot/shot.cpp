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
//  - the histogram accumulates in the output column; the output asks for
//    transparent huge pages (zero_columns);
//  - the CIELab colour of every surface point once (PCL converts each neighbour's
//    RGB again for every key point whose support contains it);
//  - no per-key-point allocation (scratch buffers per thread).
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

#include "reglab/nearest.hpp"
#include "reglab/plugin.hpp"
#include "reglab/support/support.hpp"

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

// A zero matrix of dim x n for the descriptors. SHOT's columns are large (352 or
// 1344 floats: 20 MB for 3800 SHOT-colour key points), and the freshly mapped
// zero pages Eigen's Zero() gets from calloc are faulted in one 4 KiB page at a
// time on first write: measured 50 ms for 20 MB on the benchmark machine (a
// virtual machine), more than the descriptors' own arithmetic. Where the kernel
// allows it, the buffer asks for transparent huge pages (2 MiB; 7 ms for the same
// 20 MB). Only how the pages are mapped changes, never a value.
Eigen::MatrixXf zero_columns(long dim, long n) {
  Eigen::MatrixXf m = Eigen::MatrixXf::Zero(dim, n);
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

// Per-thread scratch, sized on first use.
struct Scratch {
  Eigen::Matrix<double, Eigen::Dynamic, 4> vij;
  std::vector<double> shape, colour;
};

// PCL SHOTLocalReferenceFrameEstimation::getLocalRF for the key point `centre`
// over its neighbourhood (nn, d2) on `surface` at radius `r`. False when PCL
// returns a NaN frame.
bool local_rf(const reglab::Cloud& surface, const Eigen::Vector4f& central_point, const reglab::Neighbourhood& nn,
              double r, Scratch& s, Eigen::Matrix3f& rf) {
  const float* d2 = nn.sq_distance;
  auto& vij = s.vij;
  if (vij.rows() < static_cast<long>(nn.size())) vij.resize(static_cast<long>(nn.size()), 4);
  Eigen::Matrix3d cov_m = Eigen::Matrix3d::Zero();
  double distance = 0.0;
  double sum = 0.0;
  int valid_nn_points = 0;
  for (size_t i_idx = 0; i_idx < nn.size(); ++i_idx) {
    Eigen::Vector4f pt = surface[static_cast<size_t>(nn[i_idx])].getVector4fMap();
    if (pt.head<3>() == central_point.head<3>()) continue;
    vij.row(valid_nn_points).matrix() = (pt - central_point).cast<double>();
    vij(valid_nn_points, 3) = 0;
    distance = r - std::sqrt(static_cast<double>(d2[i_idx]));  // PCL: sqrt in double
    cov_m += distance * (vij.row(valid_nn_points).head<3>().transpose() * vij.row(valid_nn_points).head<3>());
    sum += distance;
    valid_nn_points++;
  }
  if (valid_nn_points < 5) return false;
  cov_m /= sum;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(cov_m);
  const double& e1c = solver.eigenvalues()[0];
  const double& e2c = solver.eigenvalues()[1];
  const double& e3c = solver.eigenvalues()[2];
  if (!std::isfinite(e1c) || !std::isfinite(e2c) || !std::isfinite(e3c)) return false;

  // Disambiguation
  Eigen::Vector4d v1 = Eigen::Vector4d::Zero();
  Eigen::Vector4d v3 = Eigen::Vector4d::Zero();
  v1.head<3>().matrix() = solver.eigenvectors().col(2);
  v3.head<3>().matrix() = solver.eigenvectors().col(0);
  int plusNormal = 0, plusTangentDirection1 = 0;
  for (int ne = 0; ne < valid_nn_points; ne++) {
    double dp = vij.row(ne).dot(v1);
    if (dp >= 0) plusTangentDirection1++;
    dp = vij.row(ne).dot(v3);
    if (dp >= 0) plusNormal++;
  }
  // PCL's sign disambiguation of an axis: towards the majority of the neighbours,
  // at a tie towards the majority of the 5 around the median one
  const auto disambiguate = [&](int plus, auto& axis) {
    plus = 2 * plus - valid_nn_points;
    if (plus == 0) {
      const int points = 5;
      const int medianIndex = valid_nn_points / 2;
      for (int i = -points / 2; i <= points / 2; i++)
        if (vij.row(medianIndex - i).dot(axis) > 0) plus++;
      if (plus < points / 2 + 1) axis *= -1;
    } else if (plus < 0) {
      axis *= -1;
    }
  };
  disambiguate(plusTangentDirection1, v1);  // tangent
  disambiguate(plusNormal, v3);             // normal
  rf.row(0).matrix() = v1.head<3>().cast<float>();
  rf.row(2).matrix() = v3.head<3>().cast<float>();
  rf.row(1).matrix() = rf.row(2).cross(rf.row(0));
  return rf.allFinite();
}

// The radii PCL's computeFeature derives from the search radius.
struct Radii {
  double r1_4, r1_2, r3_4;
  explicit Radii(double r) : r1_4(r / 4), r1_2(r / 2), r3_4((r * 3) / 4) {}
};

// PCL SHOTEstimationBase::interpolateSingleChannel (colour = false) and
// SHOTColorEstimation::interpolateDoubleChannel (colour = true), shape and colour
// bins precomputed in s.shape / s.colour.
template <bool kColour>
void interpolate(const reglab::Cloud& surface, const Eigen::Vector4f& central_point, const Eigen::Matrix3f& rf,
                 const reglab::Neighbourhood& nn, const Radii& R, Scratch& s, float* shot) {
  const float* d2 = nn.sq_distance;
  constexpr int nr_bins_shape = kShapeBins;
  constexpr int nr_bins_color = kColourBins;
  constexpr int shapeToColorStride = kSectors * (nr_bins_shape + 1);
  const Eigen::Vector4f current_frame_x(rf(0, 0), rf(0, 1), rf(0, 2), 0);
  const Eigen::Vector4f current_frame_y(rf(1, 0), rf(1, 1), rf(1, 2), 0);
  const Eigen::Vector4f current_frame_z(rf(2, 0), rf(2, 1), rf(2, 2), 0);
  for (size_t i_idx = 0; i_idx < nn.size(); ++i_idx) {
    if (!std::isfinite(s.shape[i_idx])) continue;
    Eigen::Vector4f delta = surface[static_cast<size_t>(nn[i_idx])].getVector4fMap() - central_point;
    delta[3] = 0;
    const double distance = std::sqrt(static_cast<double>(d2[i_idx]));  // PCL: sqrt in double
    if (near_zero(distance)) continue;
    double xInFeatRef = delta.dot(current_frame_x);
    double yInFeatRef = delta.dot(current_frame_y);
    double zInFeatRef = delta.dot(current_frame_z);
    // To avoid numerical problems afterwards
    if (std::abs(yInFeatRef) < 1E-30) yInFeatRef = 0;
    if (std::abs(xInFeatRef) < 1E-30) xInFeatRef = 0;
    if (std::abs(zInFeatRef) < 1E-30) zInFeatRef = 0;
    const unsigned char bit4 = ((yInFeatRef > 0) || ((yInFeatRef == 0.0) && (xInFeatRef < 0))) ? 1 : 0;
    const auto bit3 =
        static_cast<unsigned char>(((xInFeatRef > 0) || ((xInFeatRef == 0.0) && (yInFeatRef > 0))) ? !bit4 : bit4);
    int desc_index = (bit4 << 3) + (bit3 << 2);
    desc_index = desc_index << 1;
    if ((xInFeatRef * yInFeatRef > 0) || (xInFeatRef == 0.0))
      desc_index += (std::abs(xInFeatRef) >= std::abs(yInFeatRef)) ? 0 : 4;
    else
      desc_index += (std::abs(xInFeatRef) > std::abs(yInFeatRef)) ? 4 : 0;
    desc_index += zInFeatRef > 0 ? 1 : 0;
    // 2 radii
    desc_index += (distance > R.r1_2) ? 2 : 0;

    double& bin_shape = s.shape[i_idx];
    const int step_index_shape = static_cast<int>(std::floor(bin_shape + 0.5));
    const int volume_index_shape = desc_index * (nr_bins_shape + 1);
    bin_shape -= step_index_shape;
    double intWeightShape = (1 - std::abs(bin_shape));
    if (bin_shape > 0)
      shot[volume_index_shape + ((step_index_shape + 1) % nr_bins_shape)] += static_cast<float>(bin_shape);
    else
      shot[volume_index_shape + ((step_index_shape - 1 + nr_bins_shape) % nr_bins_shape)] -=
          static_cast<float>(bin_shape);  // PCL: += -(float)bin for one channel; the same value
    int step_index_color = 0, volume_index_color = 0;
    double intWeightColor = 0;
    if constexpr (kColour) {
      double& bin_colour = s.colour[i_idx];
      step_index_color = static_cast<int>(std::floor(bin_colour + 0.5));
      volume_index_color = shapeToColorStride + desc_index * (nr_bins_color + 1);
      bin_colour -= step_index_color;
      intWeightColor = (1 - std::abs(bin_colour));
      if (bin_colour > 0)
        shot[volume_index_color + ((step_index_color + 1) % nr_bins_color)] += static_cast<float>(bin_colour);
      else
        shot[volume_index_color + ((step_index_color - 1 + nr_bins_color) % nr_bins_color)] -=
            static_cast<float>(bin_colour);
    }

    // Interpolation on the distance (adjacent husks)
    if (distance > R.r1_2) {
      const double radiusDistance = (distance - R.r3_4) / R.r1_2;
      if (distance > R.r3_4) {
        intWeightShape += 1 - radiusDistance;
        if constexpr (kColour) intWeightColor += 1 - radiusDistance;
      } else {
        intWeightShape += 1 + radiusDistance;
        if constexpr (kColour) intWeightColor += 1 + radiusDistance;
        shot[(desc_index - 2) * (nr_bins_shape + 1) + step_index_shape] -= static_cast<float>(radiusDistance);
        if constexpr (kColour)
          shot[shapeToColorStride + (desc_index - 2) * (nr_bins_color + 1) + step_index_color] -=
              static_cast<float>(radiusDistance);
      }
    } else {
      const double radiusDistance = (distance - R.r1_4) / R.r1_2;
      if (distance < R.r1_4) {
        intWeightShape += 1 + radiusDistance;
        if constexpr (kColour) intWeightColor += 1 + radiusDistance;
      } else {
        intWeightShape += 1 - radiusDistance;
        if constexpr (kColour) intWeightColor += 1 - radiusDistance;
        shot[(desc_index + 2) * (nr_bins_shape + 1) + step_index_shape] += static_cast<float>(radiusDistance);
        if constexpr (kColour)
          shot[shapeToColorStride + (desc_index + 2) * (nr_bins_color + 1) + step_index_color] +=
              static_cast<float>(radiusDistance);
      }
    }

    // Interpolation on the inclination (adjacent vertical volumes)
    double inclinationCos = zInFeatRef / distance;
    if (inclinationCos < -1.0) inclinationCos = -1.0;
    if (inclinationCos > 1.0) inclinationCos = 1.0;
    const double inclination = std::acos(inclinationCos);
    if (inclination > kRad90 || (std::abs(inclination - kRad90) < 1e-30 && zInFeatRef <= 0)) {
      const double inclinationDistance = (inclination - kRad135) / kRad90;
      if (inclination > kRad135) {
        intWeightShape += 1 - inclinationDistance;
        if constexpr (kColour) intWeightColor += 1 - inclinationDistance;
      } else {
        intWeightShape += 1 + inclinationDistance;
        if constexpr (kColour) intWeightColor += 1 + inclinationDistance;
        shot[(desc_index + 1) * (nr_bins_shape + 1) + step_index_shape] -= static_cast<float>(inclinationDistance);
        if constexpr (kColour)
          shot[shapeToColorStride + (desc_index + 1) * (nr_bins_color + 1) + step_index_color] -=
              static_cast<float>(inclinationDistance);
      }
    } else {
      const double inclinationDistance = (inclination - kRad45) / kRad90;
      if (inclination < kRad45) {
        intWeightShape += 1 + inclinationDistance;
        if constexpr (kColour) intWeightColor += 1 + inclinationDistance;
      } else {
        intWeightShape += 1 - inclinationDistance;
        if constexpr (kColour) intWeightColor += 1 - inclinationDistance;
        shot[(desc_index - 1) * (nr_bins_shape + 1) + step_index_shape] += static_cast<float>(inclinationDistance);
        if constexpr (kColour)
          shot[shapeToColorStride + (desc_index - 1) * (nr_bins_color + 1) + step_index_color] +=
              static_cast<float>(inclinationDistance);
      }
    }

    if (yInFeatRef != 0.0 || xInFeatRef != 0.0) {
      // Interpolation on the azimuth (adjacent horizontal volumes)
      const double azimuth = std::atan2(yInFeatRef, xInFeatRef);
      const int sel = desc_index >> 2;
      const double angularSectorSpan = kRad45;
      const double angularSectorStart = -kRadPi78;
      double azimuthDistance = (azimuth - (angularSectorStart + angularSectorSpan * sel)) / angularSectorSpan;
      azimuthDistance = (std::max)(-0.5, std::min(azimuthDistance, 0.5));
      if (azimuthDistance > 0) {
        intWeightShape += 1 - azimuthDistance;
        if constexpr (kColour) intWeightColor += 1 - azimuthDistance;
        const int interp_index = (desc_index + 4) % kMaxAngularSectors;
        shot[interp_index * (nr_bins_shape + 1) + step_index_shape] += static_cast<float>(azimuthDistance);
        if constexpr (kColour)
          shot[shapeToColorStride + interp_index * (nr_bins_color + 1) + step_index_color] +=
              static_cast<float>(azimuthDistance);
      } else {
        const int interp_index = (desc_index - 4 + kMaxAngularSectors) % kMaxAngularSectors;
        intWeightShape += 1 + azimuthDistance;
        if constexpr (kColour) intWeightColor += 1 + azimuthDistance;
        shot[interp_index * (nr_bins_shape + 1) + step_index_shape] -= static_cast<float>(azimuthDistance);
        if constexpr (kColour)
          shot[shapeToColorStride + interp_index * (nr_bins_color + 1) + step_index_color] -=
              static_cast<float>(azimuthDistance);
      }
    }
    shot[volume_index_shape + step_index_shape] += static_cast<float>(intWeightShape);
    if constexpr (kColour) shot[volume_index_color + step_index_color] += static_cast<float>(intWeightColor);
  }
}

// PCL SHOTEstimation(Color)::computePointSHOT after the neighbour count check:
// the bins, the interpolation, L2 normalisation (PCL normalizeHistogram), into
// `shot` (dim floats, zero on entry: a column of the output). Returns the norm
// PCL divides by. PCL's column is finite and non-zero (the plugin's test of a
// valid descriptor) exactly when that norm is finite and positive: a bin whose
// float square is 0 (or infinite) leaves 0 / 0, x / 0 (or x / inf = 0 everywhere)
// in PCL's column, and a NaN bin makes the norm NaN.
template <bool kColour>
double point_shot(const reglab::Cloud& surface, const std::vector<Lab>& lab, const Eigen::Vector4f& central_point,
                const Lab& ref, const Eigen::Matrix3f& rf, const reglab::Neighbourhood& nn, const Radii& R, Scratch& s,
                float* shot) {
  constexpr int dim = kColour ? kColourDim : kShapeDim;
  // createBinDistanceShape
  s.shape.resize(nn.size());
  const Eigen::Vector4f current_frame_z(rf(2, 0), rf(2, 1), rf(2, 2), 0);
  for (size_t i_idx = 0; i_idx < nn.size(); ++i_idx) {
    const Eigen::Vector4f& normal_vec = surface[static_cast<size_t>(nn[i_idx])].getNormalVector4fMap();
    if (!std::isfinite(normal_vec[0]) || !std::isfinite(normal_vec[1]) || !std::isfinite(normal_vec[2])) {
      s.shape[i_idx] = std::numeric_limits<double>::quiet_NaN();  // not on a surface_with_normals
    } else {
      double cosineDesc = normal_vec.dot(current_frame_z);
      if (cosineDesc > 1.0) cosineDesc = 1.0;
      if (cosineDesc < -1.0) cosineDesc = -1.0;
      s.shape[i_idx] = ((1.0 + cosineDesc) * kShapeBins) / 2;
    }
  }
  if constexpr (kColour) {
    s.colour.resize(nn.size());
    for (size_t i_idx = 0; i_idx < nn.size(); ++i_idx) {
      const Lab& c = lab[static_cast<size_t>(nn[i_idx])];
      double colorDistance = (std::fabs(ref.L - c.L) + ((std::fabs(ref.a - c.a) + std::fabs(ref.b - c.b)) / 2)) / 3;
      if (colorDistance > 1.0) colorDistance = 1.0;
      if (colorDistance < 0.0) colorDistance = 0.0;
      s.colour[i_idx] = colorDistance * kColourBins;
    }
  }
  interpolate<kColour>(surface, central_point, rf, nn, R, s, shot);
  double acc_norm = 0;
  for (int j = 0; j < dim; j++) acc_norm += shot[j] * shot[j];
  acc_norm = std::sqrt(acc_norm);
  const float norm = static_cast<float>(acc_norm);
  for (int j = 0; j < dim; j++) shot[j] /= norm;
  return acc_norm;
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
    d.data = zero_columns(dim, static_cast<long>(kp.size()));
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
        if (local_rf(surface, central_point, nn, lrf_radius, s, lrf[q])) status[q] = 4;
      });
    index.visit_neighbours(queries, radius, nthreads, true, [&](size_t q, const reglab::Neighbourhood& nn) {
      thread_local Scratch s;
      const auto i = static_cast<size_t>(finite[q]);
      const reglab::Point& input = (*keypoints)[i];
      const Eigen::Vector4f central_point = input.getVector4fMap();
      Eigen::Matrix3f rf;
      if (shared) {
        if (!local_rf(surface, central_point, nn, lrf_radius, s, rf)) return;  // status 1
      } else {
        if (status[q] != 4) return;  // no valid LRF
        rf = lrf[q];
      }
      if (nn.size() < kMinNeighbours) {
        status[q] = 2;
        return;
      }
      status[q] = 0;
      float* column = d.data.col(static_cast<long>(i)).data();  // zero: the histogram accumulates here
      const double norm =
          color ? point_shot<true>(surface, lab, central_point, rgb_to_cielab(input.r, input.g, input.b), rf, nn, R,
                                   s, column)
                : point_shot<false>(surface, lab, central_point, Lab{}, rf, nn, R, s, column);
      if (!(std::isfinite(norm) && norm > 0)) {
        status[q] = 3;
        d.data.col(static_cast<long>(i)).setZero();
      }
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
