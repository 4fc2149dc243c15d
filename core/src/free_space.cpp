// Free-space evidence against a registration: see reglab/engine/free_space.hpp.
#include "reglab/engine/free_space.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>

#include "reglab/cloud.hpp"

#include <spdlog/spdlog.h>

namespace reglab {

namespace {

// The smaller of a and m, NaN never the smaller: a < m is false for a NaN a
// (one instruction in vector lanes).
inline float smaller(float a, float m) { return a < m ? a : m; }

// out(r, c) = the smallest of `in` (an image of `width` x `height`, row-major)
// over the 2k + 1 entries of row r centred on column c, `across` true, or of
// column c centred on row r; NaN is never the smallest, +inf where every entry is
// NaN. Both passes run along the rows (the column pass row by row, a whole row
// at a time), so they read memory in order and vectorize.
void window_min(const std::vector<float>& in, std::vector<float>& out, int width, int height, int k, bool across) {
  const float inf = std::numeric_limits<float>::infinity();
  const auto w = static_cast<size_t>(width);
  for (int r = 0; r < height; ++r) {
    float* o = &out[static_cast<size_t>(r) * w];
    std::fill(o, o + w, inf);
    if (across) {
      const float* x = &in[static_cast<size_t>(r) * w];
      for (int d = -k; d <= k; ++d) {
        const int c0 = std::max(0, -d), c1 = std::min(width, width - d);
        for (int c = c0; c < c1; ++c) o[c] = smaller(x[c + d], o[c]);
      }
    } else {
      for (int j = std::max(0, r - k); j <= std::min(height - 1, r + k); ++j) {
        const float* x = &in[static_cast<size_t>(j) * w];
        for (size_t c = 0; c < w; ++c) o[c] = smaller(x[c], o[c]);
      }
    }
  }
}

}  // namespace

DepthView DepthView::moved(const Eigen::Isometry3d& A) const {
  DepthView v = *this;
  v.origin = A * origin;
  v.P = P * A.linear().transpose();  // offsets turn with the frame
  return v;
}

std::optional<DepthView> depth_view(const Cloud& cloud, std::string* why) {
  const auto no = [why](const std::string& reason) -> std::optional<DepthView> {
    if (why) *why = reason;
    return std::nullopt;
  };
  if (cloud.height <= 1 || cloud.width <= 1 || cloud.size() != static_cast<size_t>(cloud.width) * cloud.height)
    return no("not an organized cloud (width x height): no depth image to test free space against");
  DepthView v;
  v.width = static_cast<int>(cloud.width);
  v.height = static_cast<int>(cloud.height);
  v.origin = cloud.sensor_origin_.head<3>().cast<double>();
  const auto finite = [&](size_t i) { return is_finite(cloud[i]); };
  const auto offset = [&](size_t i) -> Eigen::Vector3d {
    return Eigen::Vector3d(cloud[i].x, cloud[i].y, cloud[i].z) - v.origin;
  };
  // The projection by direct linear transform (Hartley & Zisserman 4.1): each
  // pixel's offset x gives u (m3 x) = m1 x and v (m3 x) = m2 x, pixels scaled to
  // about [-1, 1]; m is the normal matrix's eigenvector of the smallest eigenvalue.
  // Fitted on every `step`-th pixel each way (about 20000 of a Kinect's 300000; a
  // pinhole has 11 degrees of freedom), checked on all of them below.
  const double cu = 0.5 * (v.width - 1), cv = 0.5 * (v.height - 1), scale = 0.5 * std::max(v.width, v.height);
  const int step = std::max(1, static_cast<int>(std::sqrt(static_cast<double>(cloud.size()) / 20000.0)));
  Eigen::Matrix<double, 9, 9> N = Eigen::Matrix<double, 9, 9>::Zero();
  size_t valid = 0, sampled = 0;
  for (size_t i = 0; i < cloud.size(); ++i) valid += finite(i);
  for (int r = 0; r < v.height; r += step)
    for (int c = 0; c < v.width; c += step) {
      const size_t i = static_cast<size_t>(r) * cloud.width + static_cast<size_t>(c);
      if (!finite(i)) continue;
      const Eigen::Vector3d x = offset(i);
      const double un = (c - cu) / scale, vn = (r - cv) / scale;
      Eigen::Matrix<double, 9, 1> a = Eigen::Matrix<double, 9, 1>::Zero(), b = a;
      a.head<3>() = x;
      a.tail<3>() = -un * x;
      b.segment<3>(3) = x;
      b.tail<3>() = -vn * x;
      N.noalias() += a * a.transpose() + b * b.transpose();
      ++sampled;
    }
  if (valid < 1000 || sampled < 100)
    return no("too few valid pixels (" + std::to_string(valid) + "; a view needs 1000)");
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 9, 9>> eig(N);
  const Eigen::Matrix<double, 9, 1> m = eig.eigenvectors().col(0);
  Eigen::Matrix3d Mn;
  Mn << m.segment<3>(0).transpose(), m.segment<3>(3).transpose(), m.segment<3>(6).transpose();
  Eigen::Matrix3d denorm;
  denorm << scale, 0, cu, 0, scale, cv, 0, 0, 1;
  v.P = denorm * Mn;
  const double n3 = v.P.row(2).norm();
  if (!(n3 > 0) || !v.P.allFinite()) return no("the pixel rays fit no pinhole");
  v.P /= n3;
  // the depth along the optical axis is positive in front of the camera
  size_t in_front = 0;
  for (int r = 0; r < v.height; r += step)
    for (int c = 0; c < v.width; c += step) {
      const size_t i = static_cast<size_t>(r) * cloud.width + static_cast<size_t>(c);
      if (finite(i)) in_front += v.P.row(2).dot(offset(i)) > 0;
    }
  if (in_front < sampled / 2) v.P = -v.P;
  std::vector<float> z(cloud.size(), std::numeric_limits<float>::quiet_NaN());
  size_t off = 0;
  for (int r = 0; r < v.height; ++r)
    for (int c = 0; c < v.width; ++c) {
      const size_t i = static_cast<size_t>(r) * cloud.width + static_cast<size_t>(c);
      if (!finite(i)) continue;
      const Eigen::Vector3d w = v.P * offset(i);
      if (!(w.z() > 1e-9) || std::abs(w.x() / w.z() - c) > 0.5 || std::abs(w.y() / w.z() - r) > 0.5) {
        ++off;
        continue;
      }
      z[i] = static_cast<float>(w.z());
    }
  // a point moved with its cloud but not its viewpoint, or a cloud in world
  // coordinates, leaves the pixel rays far from meeting at the sensor origin
  if (off > valid / 100)
    return no("the points do not lie on a pinhole's pixel rays from the sensor origin (" +
              std::to_string(100.0 * static_cast<double>(off) / static_cast<double>(valid)) +
              " % of them behind it or more than half a pixel off their own pixel)");
  // the nearest measurement within kFreeSpaceWindow pixels: a separable minimum,
  // along the rows, then down the columns
  std::vector<float> rows(z.size());
  window_min(z, rows, v.width, v.height, kFreeSpaceWindow, true);
  auto near = std::make_shared<std::vector<float>>(z.size());
  window_min(rows, *near, v.width, v.height, kFreeSpaceWindow, false);
  for (float& x : *near)
    if (std::isinf(x)) x = std::numeric_limits<float>::quiet_NaN();  // nothing measured near
  v.near = std::move(near);
  return v;
}

double free_space_tolerance(double z, double resolution) {
  return std::max(0.03, 5 * resolution) + 0.005 * z * z;
}

FreeSpace free_space(const DepthView& view, const Cloud& points, const Eigen::Isometry3d& T_view_points,
                     double resolution, size_t max_points) {
  FreeSpace out;
  if (view.width <= 0 || !view.near || points.empty()) return out;
  const std::vector<float>& near = *view.near;
  // w = P (T p - origin) = (P R) p + P (t - origin)
  const Eigen::Matrix3d A = view.P * T_view_points.linear();
  const Eigen::Vector3d b = view.P * (T_view_points.translation() - view.origin);
  const size_t stride = std::max<size_t>(1, (points.size() + max_points - 1) / std::max<size_t>(1, max_points));
  for (size_t i = 0; i < points.size(); i += stride) {
    const Point& p = points[i];
    if (!is_finite(p)) continue;
    const Eigen::Vector3d q = A * Eigen::Vector3d(p.x, p.y, p.z) + b;
    if (!(q.z() > 1e-6)) continue;
    const double u = q.x() / q.z(), v = q.y() / q.z();
    if (!(u > -0.5 && u < view.width - 0.5 && v > -0.5 && v < view.height - 0.5)) continue;
    const int cu = static_cast<int>(std::lround(u)), cv = static_cast<int>(std::lround(v));
    // the nearest measurement near the pixel: a depth edge, or a mixed pixel, beside
    // the ray never counts against the pose
    const float zmin = near[static_cast<size_t>(cv) * static_cast<size_t>(view.width) + static_cast<size_t>(cu)];
    if (!std::isfinite(zmin)) continue;  // nothing measured there: no evidence either way
    ++out.seen;
    if (q.z() < zmin - free_space_tolerance(zmin, resolution)) ++out.violations;
  }
  return out;
}

std::shared_ptr<const DepthView> shared_depth_view(const Frame& raw) {
  if (!raw.cloud) return nullptr;
  std::string why;
  auto v = depth_view(*raw.cloud, &why);
  if (!v) {
    spdlog::debug("frame {}: no free-space check against it: {}", raw.id, why);
    return nullptr;
  }
  return std::make_shared<const DepthView>(std::move(*v));
}

}  // namespace reglab
