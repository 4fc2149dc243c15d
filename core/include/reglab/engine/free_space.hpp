#pragma once
// Free-space evidence against a registration (DESIGN 9): a depth camera sees
// along each pixel's ray up to the first surface, so the space in front of it is
// empty. A registered point of the other frame that lands well in front of what
// this camera measured at its pixel contradicts the pose: the camera looked
// through the place where the pose puts a surface. Geometry near the overlap
// cannot tell a slide along a room's wall, a turn about its floor or a flip of a
// symmetric room from the truth (their fitness stays high); this can, since the
// wrongly placed walls stand in the room the other camera saw empty.
//
// It needs the frame as its camera took it: an organized cloud (width x height)
// whose points, seen from the cloud's sensor pose (PCD VIEWPOINT, moved with the
// cloud by reglab), lie on a pinhole's pixel rays. A fused fragment, an
// unorganized cloud, or one moved without its viewpoint gives no view, and no
// check (never a false alarm from a wrong camera).
#include <Eigen/Geometry>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "reglab/types.hpp"

namespace reglab {

// A frame's depth image as its camera took it, in the frame's coordinates.
struct DepthView {
  Eigen::Isometry3d T_frame_camera = Eigen::Isometry3d::Identity();  // the sensor pose
  // pixel (u, v) sees the ray x/z = ax u + bx, y/z = ay v + by (camera coordinates)
  double ax = 0, bx = 0, ay = 0, by = 0;
  int width = 0, height = 0;
  std::vector<float> z;  // camera-frame depth per pixel (row-major), NaN where none
  // The view of the same camera after the frame moved by A (rigid).
  DepthView moved(const Eigen::Isometry3d& A) const;
};

// The view of `cloud` (organized, sensor pose from sensor_origin_ /
// sensor_orientation_), or none with `why` saying why: not organized, too few
// valid pixels, points behind the sensor, or pixel rays that do not fit a pinhole
// within a quarter pixel (the viewpoint is not where the camera was).
std::optional<DepthView> depth_view(const Cloud& cloud, std::string* why = nullptr);

struct FreeSpace {
  size_t seen = 0;        // points that project into a pixel with a measured depth near it
  size_t violations = 0;  // of those, points in front of every measurement of its 3x3 pixels by > tolerance
  double fraction() const { return seen ? static_cast<double>(violations) / static_cast<double>(seen) : 0.0; }
};

// The tolerance in front of a measurement at depth z: noise (a Kinect's depth
// error grows with z squared) and the registration's own resolution.
double free_space_tolerance(double z, double resolution);

// `points` (in their frame) moved into the view's frame by T_view_points, tested
// against the view; at most `max_points` of them, evenly spaced.
FreeSpace free_space(const DepthView& view, const Cloud& points, const Eigen::Isometry3d& T_view_points,
                     double resolution, size_t max_points = 20000);

// The verdict's limits (DESIGN 9): a registration fails when more than
// kFreeSpaceMaxFraction of the points one camera saw placed are in its free
// space, and at least kFreeSpaceMinViolations of them.
constexpr double kFreeSpaceMaxFraction = 0.05;
constexpr size_t kFreeSpaceMinViolations = 50;

}  // namespace reglab
