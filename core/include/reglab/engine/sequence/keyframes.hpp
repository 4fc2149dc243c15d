#pragma once
// The keyframe set: the views kept for loop closure and the merged model. A view
// becomes a keyframe when no keyframe lies near its estimated pose, so memory is
// bounded by the keyframes, not by the sequence length.
#include <Eigen/Geometry>
#include <vector>

#include "reglab/engine/pipeline.hpp"

namespace reglab {

// A view's frustum, from its own points in its camera frame (no intrinsics
// needed): the tangent ranges x/z, y/z and the farthest depth.
struct Frustum {
  float tx0 = 0, tx1 = 0, ty0 = 0, ty1 = 0, zmax = 0;
  bool contains(const Eigen::Vector3f& p) const;  // in front (z > 5 cm), within the ranges
};
Frustum frustum_of(const Cloud& cloud);  // from the points with z > 5 cm

// Fraction of (up to 400 evenly spaced) finite points of `from` that fall in the
// frustum `to`, the two at their poses T_world_from and T_world_to; 0 for no points.
double overlap(const Cloud& from, const Eigen::Isometry3d& T_world_from, const Frustum& to,
               const Eigen::Isometry3d& T_world_to);

struct Keyframe {
  size_t view = 0;
  Eigen::Isometry3d odometry = Eigen::Isometry3d::Identity();  // the view's T_world_frame from odometry
  PreparedFrame prepared;  // what loop closure registers (SequencePipelines::for_loop_closure)
  Frustum frustum;
};

class KeyframeSet {
 public:
  KeyframeSet(double angle_deg, double distance_m) : angle_deg_(angle_deg), distance_m_(distance_m) {}
  // some keyframe's odometry pose lies within both the angle and the distance of `pose`
  bool near(const Eigen::Isometry3d& pose) const;
  void add(Keyframe keyframe) { keyframes_.push_back(std::move(keyframe)); }
  const std::vector<Keyframe>& all() const { return keyframes_; }
  size_t size() const { return keyframes_.size(); }
  bool empty() const { return keyframes_.empty(); }
  // The keyframes' clouds at `poses[view]` (T_world_frame per view), voxelised;
  // each keyframe is released once merged, so the peak holds the keyframes or the
  // model, not both. The set is empty afterwards.
  Cloud::Ptr merge(const std::vector<Eigen::Isometry3d>& poses, double leaf);

 private:
  double angle_deg_, distance_m_;
  std::vector<Keyframe> keyframes_;
};

}  // namespace reglab
