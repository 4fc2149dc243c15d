#pragma once
// The voxel model: the running model of frame-to-model odometry and the merged
// model a sequence returns.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <unordered_map>

#include "reglab/types.hpp"

namespace reglab {

// Mean position, colour and normal per voxel: points accumulate, so the model's
// size is bounded by the scene's extent / leaf, not by the frames added.
class VoxelModel {
 public:
  explicit VoxelModel(double leaf) : leaf_(leaf) {}

  // Adds the cloud's finite points, moved by T (a normal counts where it is finite).
  void add(const Cloud& cloud, const Eigen::Isometry3d& T);
  size_t size() const { return voxels_.size(); }  // voxels
  // The model's points inside [lo, hi] (everything when lo > hi), sorted by
  // position: the same cloud whatever the hash map's iteration order.
  Cloud::Ptr cloud(const Eigen::Vector3f& lo = Eigen::Vector3f::Constant(1),
                   const Eigen::Vector3f& hi = Eigen::Vector3f::Constant(0)) const;

 private:
  struct Acc {
    Eigen::Vector3d xyz = Eigen::Vector3d::Zero(), normal = Eigen::Vector3d::Zero(), rgb = Eigen::Vector3d::Zero();
    size_t count = 0, normals = 0;
  };
  uint64_t key(const Eigen::Vector3f& x) const;
  double leaf_;
  std::unordered_map<uint64_t, Acc> voxels_;
};

// Voxel grid that keeps the mean point (position, colour, normal) per voxel.
// Throws InputError unless leaf > 0.
Cloud::Ptr voxel_merge(const Cloud& cloud, double leaf);

}  // namespace reglab
