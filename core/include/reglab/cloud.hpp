#pragma once
// Small cloud utilities every stage needs: resolution, validity, transforms.
// The file readers and writers are in cloud_io.hpp and transform_io.hpp
// (core/src/io/), included here so that one include gives a stage everything.
#include <string>

#include "reglab/types.hpp"

namespace reglab {

bool is_finite(const Point& p);
size_t count_finite(const Cloud& cloud);
bool has_normal(const Point& p);       // a finite point with a finite, non-zero normal
bool has_normals(const Cloud& cloud);  // at least one finite normal (has_normal)
bool has_colour(const Cloud& cloud);   // at least one non-black point

// Mean distance to the nearest neighbour over finite points (PCL's
// computeCloudResolution), estimated on up to 5000 evenly spaced points.
// Measures every time it is called (no cache keyed on addresses).
double cloud_resolution(const Cloud::ConstPtr& cloud);
// frame.resolution when set (the pipeline sets it once per frame after
// preprocessing, one value per pair), otherwise measured on frame.cloud.
double cloud_resolution(const Frame& frame);
// The one resolution a pair resolves "Nres" against: the mean of the two measured
// resolutions (either alone when the other is 0).
double pair_resolution(double source_resolution, double target_resolution);

// Points far outside the rest of a cloud: one stray return kilometres away pulls
// the mean nearest-neighbour distance (the resolution, hence every length given
// in "res") up by orders of magnitude. A finite point is far when one of its
// coordinates lies more than `factor` times the cloud's scale from the median,
// the scale being the largest interquartile range over x, y and z. Reported only
// when they are few (at most 1 % of the finite points, at least one): a larger
// group is part of the scene. O(n); the pipeline warns with it after preprocessing.
struct FarPoints {
  size_t count = 0;                    // far points (0: none, or too many to be strays)
  size_t finite = 0;                   // finite points considered
  Eigen::Vector3d rest_extent{0, 0, 0};  // bounding-box size of the other finite points
  double farthest = 0;                 // largest distance of a far point from the median point
};
FarPoints far_points(const Cloud& cloud, double factor = 20.0);

// A copy without non-finite points (unorganized).
Cloud::Ptr remove_non_finite(const Cloud& cloud);
// Transforms points and normals.
// The cloud moved by T: points, normals and the sensor pose (sensor_origin_,
// sensor_orientation_), so that normals oriented towards the viewpoint after the
// move point as on a scan taken from the moved sensor.
Cloud::Ptr transformed(const Cloud& cloud, const Eigen::Isometry3d& T);
// The sensor pose of `cloud` moved by A (a rigid motion or a similarity: the
// origin by A, the orientation by A's rotation).
void move_sensor(Cloud& cloud, const Eigen::Affine3d& A);

}  // namespace reglab

#include "reglab/cloud_io.hpp"
#include "reglab/transform_io.hpp"
