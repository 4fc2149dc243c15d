#pragma once
// Correspondence search of the one ICP loop, with its rejectors: the clouds the
// loop works on, and for an estimate the nearest target point of every moved
// source point (one batched NearestNeighbours search, bounded by
// max_correspondence_distance), optionally kept only when reciprocal or when the
// normals agree within max_normal_angle.
#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "reglab/nearest.hpp"
#include "reglab/support/icp_estimator.hpp"
#include "reglab/support/icp_options.hpp"

namespace reglab::support {

// What one registration works on.
struct IcpClouds {
  // Finite points; the target only those with a finite normal when the estimator
  // or the normal test needs normals, and then the source too (when it has normals
  // or they are needed: estimated then); the source with normals when the
  // estimator or the normal test needs them.
  Cloud::Ptr source, target;
  // Target centroid (summed in index order): statistics of points near it keep
  // their precision whatever the clouds' distance from the origin.
  Eigen::Vector3d reference = Eigen::Vector3d::Zero();
};

// The clouds for `estimator` under `o`; `reason` is set (and the clouds are not
// to be used) when there are fewer usable points than the estimator needs.
IcpClouds icp_clouds(const Frame& source, const Frame& target, const IcpEstimator& estimator, const IcpOptions& o,
                     const std::string& plugin, std::string& reason);

// The pairs of one estimate, per source point.
struct Correspondences {
  std::vector<Eigen::Vector3f> moved;  // the source points moved by the estimate
  std::vector<int> target;             // index of the paired target point, -1 when none or rejected
  std::vector<float> d2;               // squared distance of the nearest target point
  NearestTrack track;                  // the searches so far (the nearest target points before the rejectors)
};

class CorrespondenceSearch {
 public:
  CorrespondenceSearch(const IcpClouds& clouds, const IcpOptions& o);
  // Pairs within max_correspondence_distance that pass the rejectors.
  void pair_up(const Eigen::Isometry3d& T, Correspondences& c) const;
  // Pairs within max_correspondence_distance alone (Open3D's evaluate_registration).
  void nearest(const Eigen::Isometry3d& T, Correspondences& c) const;
  const IcpClouds& clouds() const { return clouds_; }

 private:
  void reject_non_reciprocal(Correspondences& c) const;
  void reject_normals(const Eigen::Isometry3d& T, Correspondences& c) const;

  const IcpClouds& clouds_;
  const IcpOptions& o_;
  const NearestNeighbours tree_;
};

}  // namespace reglab::support
