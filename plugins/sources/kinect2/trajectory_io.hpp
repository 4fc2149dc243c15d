#pragma once
// Text readers of the kinect2 replay: TUM lists here; trajectories (TUM ground
// truth, Redwood .log, pose files) through the core's one parser, named here for
// the replay and the fuzz targets. Every error is an InputError at file:line.
#include <string>
#include <vector>

#include "reglab/trajectory_io.hpp"

namespace reglab::kinect2 {

struct Stamped {
  double t = 0;
  std::string value;
  int line = 0;
};

// TUM list files (rgb.txt, depth.txt): "timestamp filename" a line.
std::vector<Stamped> read_list(const std::string& file);

using reglab::read_trajectory;
using reglab::StampedPose;
// TUM groundtruth.txt, sorted by time (the replay's and the fuzz targets' name)
inline std::vector<StampedPose> read_groundtruth(const std::string& file) { return read_tum_trajectory(file); }

}  // namespace reglab::kinect2
