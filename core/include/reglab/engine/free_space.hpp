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
// whose points, seen from the cloud's sensor origin (PCD VIEWPOINT, moved with the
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
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();  // the camera centre (the cloud's sensor origin)
  // The camera as a projection of offsets from the origin: w = P (p - origin) has
  // pixel u = w0 / w2, v = w1 / w2 and depth along the optical axis w2 (K R^T with
  // the last row of unit length). Fitted to the pixels, so a file's sensor
  // orientation, often not the camera's (PCL's captures say 180 degrees about x),
  // is never needed.
  Eigen::Matrix3d P = Eigen::Matrix3d::Identity();
  int width = 0, height = 0;
  // per pixel (row-major) the nearest depth measured within kFreeSpaceWindow
  // pixels of it, NaN where none: what a point projected there is tested against;
  // shared by the moved copies of a view
  std::shared_ptr<const std::vector<float>> near;
  // The view of the same camera after the frame moved by A (rigid): the same image.
  DepthView moved(const Eigen::Isometry3d& A) const;
};

// The view of `cloud` (organized, camera centre at sensor_origin_), or none with
// `why` saying why: not organized, too few valid pixels, or pixel rays that do
// not meet at the sensor origin as a pinhole's do (more than 1 % of the points
// project more than half a pixel from their own pixel: the origin is not where
// the camera was, e.g. points moved without their viewpoint).
std::optional<DepthView> depth_view(const Cloud& cloud, std::string* why = nullptr);

// depth_view of a raw frame, shared (a PreparedFrame's view), or null when it has
// none; the reason is logged at debug level with the frame's id. What
// Pipeline::run, Pipeline::prepare and the sequence feed take each side's
// evidence with, before preprocessing.
std::shared_ptr<const DepthView> shared_depth_view(const Frame& raw);

struct FreeSpace {
  size_t seen = 0;        // points that project into a pixel with a measured depth near it
  size_t violations = 0;  // of those, points in front of every measurement near its pixel by > tolerance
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
// How far from its pixel (each way) a point is tested against the nearest
// measurement: a depth edge moves by the sensor's lateral noise (Kinect V2: 1.6 px
// standard deviation, Fankhauser 2015), so a foreground point beside an edge may
// fall on pixels that measured the background. Measured on the simulated frag_115
// orbit (views 10 degrees apart, 36 registrations): with 1 pixel (3 x 3) right
// answers (0.1-1.1 degrees, 2-24 mm off) reached 11.5 % violations, with 4
// (9 x 9) 3.4 %; on the room at full resolution wrong answers (6-86 degrees,
// 5-76 cm) keep 11-35 % (12-37 % with 3 x 3) and right ones fall from 0.4 % to 0.01 %.
constexpr int kFreeSpaceWindow = 4;
constexpr size_t kFreeSpaceMinViolations = 50;

}  // namespace reglab
