// The keyframe set (reglab/engine/sequence/keyframes.hpp).
#include "reglab/engine/sequence/keyframes.hpp"

#include <algorithm>

#include "reglab/cloud.hpp"
#include "reglab/metrics.hpp"
#include "reglab/engine/sequence/voxel_model.hpp"

namespace reglab {

bool Frustum::contains(const Eigen::Vector3f& p) const {
  if (!(p.z() > 0.05f) || p.z() > zmax) return false;
  const float tx = p.x() / p.z(), ty = p.y() / p.z();
  return tx >= tx0 && tx <= tx1 && ty >= ty0 && ty <= ty1;
}

Frustum frustum_of(const Cloud& cloud) {
  Frustum f;
  f.tx0 = f.ty0 = 1e9f;
  f.tx1 = f.ty1 = -1e9f;
  for (const auto& p : cloud.points) {
    if (!is_finite(p) || p.z <= 0.05f) continue;
    f.tx0 = std::min(f.tx0, p.x / p.z);
    f.tx1 = std::max(f.tx1, p.x / p.z);
    f.ty0 = std::min(f.ty0, p.y / p.z);
    f.ty1 = std::max(f.ty1, p.y / p.z);
    f.zmax = std::max(f.zmax, p.z);
  }
  return f;
}

double overlap(const Cloud& c, const Eigen::Isometry3d& T_world_from, const Frustum& to,
               const Eigen::Isometry3d& T_world_to) {
  if (c.empty()) return 0;
  const Eigen::Isometry3d T = T_world_to.inverse() * T_world_from;
  const Eigen::Matrix3f R = T.linear().cast<float>();
  const Eigen::Vector3f t = T.translation().cast<float>();
  const size_t step = std::max<size_t>(1, c.size() / 400);
  size_t in = 0, n = 0;
  for (size_t i = 0; i < c.size(); i += step) {
    if (!is_finite(c.points[i])) continue;
    ++n;
    if (to.contains(R * c.points[i].getVector3fMap() + t)) ++in;
  }
  return n ? static_cast<double>(in) / static_cast<double>(n) : 0;
}

bool KeyframeSet::near(const Eigen::Isometry3d& pose) const {
  for (const auto& kf : keyframes_)
    if (rotation_error_deg(kf.odometry, pose) < angle_deg_ && translation_error_m(kf.odometry, pose) < distance_m_)
      return true;
  return false;
}

Cloud::Ptr KeyframeSet::merge(const std::vector<Eigen::Isometry3d>& poses, double leaf) {
  VoxelModel merged(leaf);
  for (auto& kf : keyframes_) {
    merged.add(*kf.prepared.frame.cloud, poses.at(kf.view));
    kf.prepared = {};
  }
  keyframes_.clear();
  return merged.cloud();
}

}  // namespace reglab
