// The voxel model (reglab/engine/sequence/voxel_model.hpp).
#include "reglab/engine/sequence/voxel_model.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <tuple>

#include "reglab/cloud.hpp"
#include "reglab/errors.hpp"

namespace reglab {

void VoxelModel::add(const Cloud& cloud, const Eigen::Isometry3d& T) {
  const Eigen::Matrix3f R = T.linear().cast<float>();
  const Eigen::Vector3f t = T.translation().cast<float>();
  for (const auto& p : cloud.points) {
    if (!is_finite(p)) continue;
    const Eigen::Vector3f x = R * p.getVector3fMap() + t;
    Acc& a = voxels_[key(x)];
    a.xyz += x.cast<double>();
    Eigen::Vector3f n = R * p.getNormalVector3fMap();
    if (n.allFinite()) {
      a.normal += n.cast<double>();
      ++a.normals;
    }
    a.rgb += Eigen::Vector3d(p.r, p.g, p.b);
    ++a.count;
  }
}

Cloud::Ptr VoxelModel::cloud(const Eigen::Vector3f& lo, const Eigen::Vector3f& hi) const {
  auto out = std::make_shared<Cloud>();
  out->reserve(voxels_.size());
  const bool crop = (lo.array() <= hi.array()).all();
  for (const auto& [_, a] : voxels_) {
    const Eigen::Vector3f x = (a.xyz / a.count).cast<float>();
    if (crop && ((x.array() < lo.array()).any() || (x.array() > hi.array()).any())) continue;
    Point p;
    p.getVector3fMap() = x;
    const Eigen::Vector3d n = a.normal.normalized();
    if (a.normals > 0 && n.allFinite()) {
      p.getNormalVector3fMap() = n.cast<float>();
    } else {
      p.normal_x = p.normal_y = p.normal_z = std::numeric_limits<float>::quiet_NaN();
    }
    p.curvature = 0;
    const Eigen::Vector3d c = a.rgb / a.count;
    p.r = static_cast<uint8_t>(std::lround(c.x()));
    p.g = static_cast<uint8_t>(std::lround(c.y()));
    p.b = static_cast<uint8_t>(std::lround(c.z()));
    out->push_back(p);
  }
  // deterministic order whatever the hash map's iteration: sort by position
  std::sort(out->points.begin(), out->points.end(), [](const Point& a, const Point& b) {
    return std::tie(a.x, a.y, a.z) < std::tie(b.x, b.y, b.z);
  });
  out->width = static_cast<uint32_t>(out->size());
  out->height = 1;
  out->is_dense = false;
  return out;
}

uint64_t VoxelModel::key(const Eigen::Vector3f& x) const {
  auto c = [&](float v) { return static_cast<uint64_t>(static_cast<int64_t>(std::floor(v / leaf_)) + (1 << 20)) & 0x1fffff; };
  return c(x.x()) | (c(x.y()) << 21) | (c(x.z()) << 42);
}

Cloud::Ptr voxel_merge(const Cloud& cloud, double leaf) {
  if (!(leaf > 0)) throw InputError("the voxel leaf must be positive", "give a leaf > 0");
  VoxelModel m(leaf);
  m.add(cloud, Eigen::Isometry3d::Identity());
  return m.cloud();
}

}  // namespace reglab
