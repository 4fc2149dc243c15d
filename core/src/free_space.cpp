// Free-space evidence against a registration: see reglab/engine/free_space.hpp.
#include "reglab/engine/free_space.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace reglab {

DepthView DepthView::moved(const Eigen::Isometry3d& A) const {
  DepthView v = *this;
  v.T_frame_camera = A * T_frame_camera;
  return v;
}

namespace {

// Least squares y = a x + b over (x, y) pairs, and the fraction of pairs off the
// line by more than `half` of a step of x (|a| / 2).
struct Line {
  double a = 0, b = 0;
  double off = 1;  // fraction of pairs more than half a pixel off
};

Line fit_line(const std::vector<double>& x, const std::vector<double>& y) {
  Line l;
  const double n = static_cast<double>(x.size());
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (size_t i = 0; i < x.size(); ++i) {
    sx += x[i];
    sy += y[i];
    sxx += x[i] * x[i];
    sxy += x[i] * y[i];
  }
  const double det = n * sxx - sx * sx;
  if (!(det > 0)) return l;
  l.a = (n * sxy - sx * sy) / det;
  l.b = (sy - l.a * sx) / n;
  if (!(std::abs(l.a) > 0) || !std::isfinite(l.a) || !std::isfinite(l.b)) return l;
  size_t far = 0;
  for (size_t i = 0; i < x.size(); ++i) far += std::abs(y[i] - (l.a * x[i] + l.b)) > 0.5 * std::abs(l.a);
  l.off = static_cast<double>(far) / n;
  return l;
}

}  // namespace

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
  v.T_frame_camera.linear() = cloud.sensor_orientation_.normalized().toRotationMatrix().cast<double>();
  v.T_frame_camera.translation() = cloud.sensor_origin_.head<3>().cast<double>();
  const Eigen::Isometry3d T_camera_frame = v.T_frame_camera.inverse();
  v.z.assign(cloud.size(), std::numeric_limits<float>::quiet_NaN());
  std::vector<double> us, xs, vs, ys;
  size_t behind = 0;
  for (int r = 0; r < v.height; ++r)
    for (int c = 0; c < v.width; ++c) {
      const size_t i = static_cast<size_t>(r) * cloud.width + static_cast<size_t>(c);
      const Point& p = cloud[i];
      if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z)) continue;
      const Eigen::Vector3d q = T_camera_frame * Eigen::Vector3d(p.x, p.y, p.z);
      if (!(q.z() > 1e-6)) {
        ++behind;
        continue;
      }
      v.z[i] = static_cast<float>(q.z());
      us.push_back(c);
      xs.push_back(q.x() / q.z());
      vs.push_back(r);
      ys.push_back(q.y() / q.z());
    }
  if (us.size() < 1000) return no("fewer than 1000 valid pixels");
  if (behind > us.size() / 100) return no("points behind the sensor pose: the viewpoint is not the camera's");
  const Line lx = fit_line(us, xs), ly = fit_line(vs, ys);
  // a point moved with its cloud but not its viewpoint, or a cloud in world
  // coordinates, leaves the rays of neighbouring pixels far from a pinhole's
  if (lx.off > 0.01 || ly.off > 0.01)
    return no("the points do not lie on a pinhole's pixel rays seen from the sensor pose (" +
              std::to_string(100 * std::max(lx.off, ly.off)) + " % more than half a pixel off)");
  v.ax = lx.a;
  v.bx = lx.b;
  v.ay = ly.a;
  v.by = ly.b;
  return v;
}

double free_space_tolerance(double z, double resolution) {
  return std::max(0.03, 5 * resolution) + 0.005 * z * z;
}

FreeSpace free_space(const DepthView& view, const Cloud& points, const Eigen::Isometry3d& T_view_points,
                     double resolution, size_t max_points) {
  FreeSpace out;
  if (view.width <= 0 || points.empty()) return out;
  const Eigen::Isometry3d T = view.T_frame_camera.inverse() * T_view_points;
  const size_t stride = std::max<size_t>(1, (points.size() + max_points - 1) / std::max<size_t>(1, max_points));
  for (size_t i = 0; i < points.size(); i += stride) {
    const Point& p = points[i];
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z)) continue;
    const Eigen::Vector3d q = T * Eigen::Vector3d(p.x, p.y, p.z);
    if (!(q.z() > 1e-6)) continue;
    const double u = (q.x() / q.z() - view.bx) / view.ax, v = (q.y() / q.z() - view.by) / view.ay;
    if (!(u > -0.5 && u < view.width - 0.5 && v > -0.5 && v < view.height - 0.5)) continue;
    const int cu = static_cast<int>(std::lround(u)), cv = static_cast<int>(std::lround(v));
    // the nearest measurement of the 3x3 pixels: a depth edge or a mixed pixel
    // next to the ray never counts against the pose
    float zmin = std::numeric_limits<float>::infinity();
    for (int dv = -1; dv <= 1; ++dv)
      for (int du = -1; du <= 1; ++du) {
        const int r = cv + dv, c = cu + du;
        if (r < 0 || r >= view.height || c < 0 || c >= view.width) continue;
        const float z = view.z[static_cast<size_t>(r) * static_cast<size_t>(view.width) + static_cast<size_t>(c)];
        if (z < zmin) zmin = z;  // false for NaN
      }
    if (!std::isfinite(zmin)) continue;  // nothing measured there: no evidence either way
    ++out.seen;
    if (q.z() < zmin - free_space_tolerance(zmin, resolution)) ++out.violations;
  }
  return out;
}

}  // namespace reglab
