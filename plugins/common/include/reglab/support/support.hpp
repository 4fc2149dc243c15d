#pragma once
// Shared by in-tree plugins; not part of the plugin ABI.
#include <pcl/point_types.h>

#include <string>

#include "reglab/cloud.hpp"
#include "reglab/params.hpp"

namespace reglab::support {

// OpenMP thread count for a `threads` parameter (0 = the calling thread's share of
// the process budget, reglab/threads.hpp).
int threads(long long requested);

// What a filter returns: `frame` with `filtered` as its cloud, which keeps the
// input's sensor origin and orientation (PCL's filters do not copy them).
Frame with_filtered_cloud(const Frame& frame, Cloud::Ptr filtered);

// A length parameter in metres, resolving "Nres" against the frame's resolution.
// Warns (once per plugin and parameter) when the radius is below the resolution.
double length_m(const Params& p, const std::string& name, const Frame& frame, const std::string& plugin);
// The same for a length a plugin's settings already hold (read once in its
// constructor); `name` is the parameter's name for the warning.
double length_m(const Length& length, const std::string& name, const Frame& frame, const std::string& plugin);

// The cloud of the frame with normals: the frame's own when it has them,
// otherwise estimated (radius = 3 x resolution) with a warning naming the filter to add.
Cloud::ConstPtr with_normals(const Frame& frame, const std::string& plugin);
// The finite points of the frame that have finite normals (normals estimated as
// with_normals() when the frame has none), dense: the search surface of
// descriptors and the target of point-to-plane ICP.
Cloud::Ptr surface_with_normals(const Frame& frame, const std::string& plugin);
// The frame with normals for a detector: estimated at `normal_radius` when it is
// positive (the detector's own choice), otherwise with_normals().
Frame frame_with_normals(const Frame& frame, double normal_radius, int threads, const std::string& plugin);
// Estimates normals on `cloud` in place (PCL NormalEstimationOMP), oriented to the sensor origin.
void estimate_normals(Cloud& cloud, double radius, int knn, int threads);

// The finite points of a frame, and for each the index in the frame's cloud.
struct FiniteView {
  Cloud::Ptr cloud;
  std::vector<int> original;
};
FiniteView finite_view(const Frame& frame);

// Key point positions as a cloud (order of `kp`): the input cloud of a descriptor.
Cloud::Ptr keypoint_cloud(const Keypoints& kp);
// Builds Keypoints from indices into the frame's cloud: sorted by index, deduplicated,
// non-finite points dropped (so parallel detectors give a deterministic order).
Keypoints keypoints_from_indices(const Frame& frame, const std::vector<int>& indices,
                                 const std::vector<float>& scores = {});

// Logs a warning only the first time a given key is seen in this process.
void warn_once(const std::string& key, const std::string& message);

// Throws InputError when the frame cannot be processed at all (no cloud, no finite point).
void require_points(const Frame& frame, size_t min_points, const std::string& plugin);

}  // namespace reglab::support
