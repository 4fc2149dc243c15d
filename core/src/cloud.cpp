#include "reglab/cloud.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "reglab/errors.hpp"
#include "reglab/nearest.hpp"

namespace reglab {

bool is_finite(const Point& p) { return std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z); }

size_t count_finite(const Cloud& cloud) {
  return static_cast<size_t>(std::count_if(cloud.begin(), cloud.end(), [](const Point& p) { return is_finite(p); }));
}

bool has_normal(const Point& p) {
  return is_finite(p) && std::isfinite(p.normal_x) && std::isfinite(p.normal_y) && std::isfinite(p.normal_z) &&
         (p.normal_x != 0 || p.normal_y != 0 || p.normal_z != 0);
}

bool has_normals(const Cloud& cloud) {
  return std::any_of(cloud.begin(), cloud.end(), [](const Point& p) { return has_normal(p); });
}

bool has_colour(const Cloud& cloud) {
  return std::any_of(cloud.begin(), cloud.end(), [](const Point& p) { return p.r != 0 || p.g != 0 || p.b != 0; });
}

Cloud::Ptr remove_non_finite(const Cloud& cloud) {
  auto out = std::make_shared<Cloud>();
  out->reserve(cloud.size());
  for (const auto& p : cloud)
    if (is_finite(p)) out->push_back(p);
  out->width = static_cast<uint32_t>(out->size());
  out->height = 1;
  out->is_dense = true;
  out->sensor_origin_ = cloud.sensor_origin_;
  out->sensor_orientation_ = cloud.sensor_orientation_;
  return out;
}

FarPoints far_points(const Cloud& cloud, double factor) {
  FarPoints out;
  std::array<std::vector<float>, 3> axis;
  for (auto& a : axis) a.reserve(cloud.size());
  for (const auto& p : cloud)
    if (is_finite(p)) axis[0].push_back(p.x), axis[1].push_back(p.y), axis[2].push_back(p.z);
  out.finite = axis[0].size();
  if (out.finite < 4) return out;
  const size_t n = out.finite;
  Eigen::Vector3d median, q1, q3;
  std::vector<float> v;
  for (int a = 0; a < 3; ++a) {
    // the median's selection leaves the smaller values before it and the larger
    // after: each quartile is then selected within its half (the same values)
    v = axis[a];
    const auto at = [&v](size_t k) { return v.begin() + static_cast<std::ptrdiff_t>(k); };
    std::nth_element(v.begin(), at(n / 2), v.end());
    median[a] = v[n / 2];
    std::nth_element(v.begin(), at(n / 4), at(n / 2));
    q1[a] = v[n / 4];
    std::nth_element(at(n / 2 + 1), at((3 * n) / 4), v.end());
    q3[a] = v[(3 * n) / 4];
  }
  const double scale = (q3 - q1).maxCoeff();
  if (!(scale > 0)) return out;
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
  size_t far = 0;
  double farthest = 0;
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d p(axis[0][i], axis[1][i], axis[2][i]);
    if (((p - median).cwiseAbs().array() > factor * scale).any()) {
      ++far;
      farthest = std::max(farthest, (p - median).norm());
    } else {
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
  }
  if (far == 0 || far > std::max<size_t>(1, n / 100)) return out;
  out.count = far;
  out.rest_extent = hi - lo;
  out.farthest = farthest;
  return out;
}

Cloud::Ptr transformed(const Cloud& cloud, const Eigen::Isometry3d& T) {
  auto out = std::make_shared<Cloud>(cloud);
  const Eigen::Matrix3f R = T.linear().cast<float>();
  const Eigen::Vector3f t = T.translation().cast<float>();
  for (auto& p : *out) {
    p.getVector3fMap() = R * p.getVector3fMap() + t;
    p.getNormalVector3fMap() = R * p.getNormalVector3fMap();
  }
  move_sensor(*out, T);
  return out;
}

void move_sensor(Cloud& cloud, const Eigen::Affine3d& A) {
  // the rotation of a similarity (a scaled copy): its linear part over the scale
  const Eigen::Matrix3d R = A.linear() / std::cbrt(A.linear().determinant());
  const Eigen::Vector3d o = A * cloud.sensor_origin_.head<3>().cast<double>();
  cloud.sensor_origin_.head<3>() = o.cast<float>();
  const Eigen::Matrix3d turned = R * cloud.sensor_orientation_.toRotationMatrix().cast<double>();
  cloud.sensor_orientation_ = Eigen::Quaternionf(turned.cast<float>());
  cloud.sensor_orientation_.normalize();
}

// ---- resolution ------------------------------------------------------------

static double measure_resolution(const Cloud& cloud) {
  std::vector<size_t> finite;  // the samples are taken over the finite points, in order
  finite.reserve(cloud.size());
  for (size_t i = 0; i < cloud.size(); ++i)
    if (is_finite(cloud[i])) finite.push_back(i);
  if (finite.size() < 2) return 0;
  const size_t n = finite.size(), samples = std::min<size_t>(n, 5000);
  const double stride = static_cast<double>(n) / samples;
  std::vector<int> sample(samples);
  for (size_t s = 0; s < samples; ++s) sample[s] = static_cast<int>(finite[static_cast<size_t>(s * stride)]);
  // Each sample's nearest other point (its second nearest: the first is
  // itself), the samples of a k-d tree leaf found in one walk of the tree. A
  // pcl::KdTreeFLANN query per sample opened a FLANN OpenMP region each (a tenth
  // of the preprocessing); FLANN's batched k = 2 search then handed back two
  // std::vectors per sample (a quarter of a small scene's preprocessing), and a
  // search per sample walked the tree once per sample (issue 20: 0.49 -> 0.12
  // ms on mOSD learn17 at 2 cm). The same distances, summed in the same order,
  // so the same value.
  const NearestNeighbours index(cloud);  // indexes the finite points
  const std::vector<float> d2 = index.nearest_other_sq_distance(sample);
  double sum = 0;
  size_t count = 0;
  for (size_t s = 0; s < samples; ++s)
    if (std::isfinite(d2[s]) && d2[s] > 0) {
      sum += std::sqrt(d2[s]);
      ++count;
    }
  return count ? sum / count : 0;
}

double cloud_resolution(const Cloud::ConstPtr& cloud) {
  if (!cloud || cloud->empty()) return 0;
  return measure_resolution(*cloud);
}

double pair_resolution(double a, double b) {
  if (a > 0 && b > 0) return 0.5 * (a + b);
  return a > 0 ? a : b > 0 ? b : 0;
}

double cloud_resolution(const Frame& frame) {
  return frame.resolution > 0 ? frame.resolution : cloud_resolution(frame.cloud);
}
}  // namespace reglab
