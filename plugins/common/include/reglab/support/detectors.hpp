#pragma once
// Helpers the PCL-based key point detectors share (issue 8.7).
#include <Eigen/Core>
#include <string>
#include <vector>

#include "reglab/types.hpp"

namespace reglab::support {

// When several detections land on one cloud point, which score it keeps.
enum class SnapTie { MaxScore, MinScore };

struct Snapped {
  std::vector<int> index;    // into the cloud, ascending, unique
  std::vector<float> score;  // of each index, by the tie rule
};

// Snaps detections (positions PCL reports: voxel centroids, refined corners,
// copies of input points) back to points of `cloud` (finite points only are
// indexed) with one batched NearestNeighbours search. A detection whose nearest
// point is farther than `max_distance` (> 0) takes `fallback[k]` when given and
// >= 0, else is dropped; non-finite positions likewise. The result is sorted by
// index, so it does not depend on the order PCL's threads emitted detections in.
Snapped snap_to_cloud(const Cloud& cloud, const std::vector<Eigen::Vector3f>& positions,
                      const std::vector<float>& scores, SnapTie tie, double max_distance = 0,
                      const std::vector<int>& fallback = {}, int threads = 1);

// `cloud` itself when its normals carry curvature, otherwise a copy with normals
// and curvature re-estimated at `radius`: normals from a generator or a mesh often
// come with curvature all zero, which makes a curvature field flat everywhere.
// Warns once per `plugin` when it re-estimates.
Cloud::ConstPtr with_curvature(const Cloud::ConstPtr& cloud, double radius, int threads, const std::string& plugin);

// The q-quantile (q in [0, 1]) of `values`, nearest rank below: the value at
// position floor(q (n - 1)) of the sorted values; 0 when empty. The relative
// thresholds of the detectors (a response above a quantile of the cloud's).
float quantile(std::vector<float> values, double q);

}  // namespace reglab::support
