#pragma once
// Text readers of the kinect2 replay: TUM lists and trajectories, Redwood .log.
// Every error is an InputError at file:line.
#include <Eigen/Geometry>
#include <string>
#include <utility>
#include <vector>

namespace reglab::kinect2 {

struct Stamped {
  double t = 0;
  std::string value;
  int line = 0;
};

struct StampedPose {
  double t;
  Eigen::Isometry3d T;
};

// TUM list files (rgb.txt, depth.txt): "timestamp filename" a line.
std::vector<Stamped> read_list(const std::string& file);
// TUM groundtruth.txt: "timestamp tx ty tz qx qy qz qw" a line, sorted by time.
std::vector<StampedPose> read_groundtruth(const std::string& file);
// Redwood / Open3D .log: "id id n" then four rows of the 4x4 T_world_frame.
std::vector<std::pair<int, Eigen::Isometry3d>> read_log(const std::string& file);
// A trajectory file: TUM ('timestamp tx ty tz qx qy qz qw', or without the
// timestamp), 16 numbers a line, or a Redwood .log. Errors carry file and line.
std::vector<Eigen::Isometry3d> read_trajectory(const std::string& file);

}  // namespace reglab::kinect2
