#pragma once
// Readers of trajectory files: one parser for every pose file reglab reads (the
// `files` source's `poses`, the kinect2 source's `poses` and replay ground truth,
// and what `reglab reconstruct` writes). Every error is an InputError at
// file:line with a fix. Poses are T_world_frame.
#include <Eigen/Geometry>
#include <string>
#include <utility>
#include <vector>

namespace reglab {

struct StampedPose {
  double t = 0;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
};

// TUM groundtruth.txt: "timestamp tx ty tz qx qy qz qw" a line, sorted by time.
std::vector<StampedPose> read_tum_trajectory(const std::string& file);
// Redwood / Open3D .log: "id id n" then four rows of the 4x4 T_world_frame.
std::vector<std::pair<int, Eigen::Isometry3d>> read_redwood_log(const std::string& file);
// A trajectory in any of the accepted forms, in file order: a Redwood .log (by
// extension), else a line per pose of 'timestamp tx ty tz qx qy qz qw' (TUM),
// 'tx ty tz qx qy qz qw', or 16 numbers of a row-major 4x4 matrix.
std::vector<Eigen::Isometry3d> read_trajectory(const std::string& file);

}  // namespace reglab
