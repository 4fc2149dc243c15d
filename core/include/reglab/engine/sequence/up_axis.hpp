#pragma once
// The up axis of a reconstruction's world, taken from the data (issue 17.8):
// "up" is not a fixed axis, because a real RGB-D sequence's ground truth (TUM,
// Redwood) lives in camera coordinates (y down, z forward), where +z is forward.
//
// First guess: the cameras' mean up direction (each camera's -y in the world):
// a hand-held or tripod Kinect is held roughly upright. Then the horizontal
// surfaces of the model (floor, table tops, ceiling: normals within 25 degrees
// of that guess, from a PCA of each sample point's neighbours) give the answer,
// when at least a tenth of the samples are such surfaces. Without either, +z.
#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "reglab/types.hpp"

namespace reglab {

struct UpAxis {
  Eigen::Vector3d up = Eigen::Vector3d::UnitZ();
  std::string source;  // how it was found, in words: "the floor and other horizontal surfaces", ...
};

UpAxis estimate_up(const std::vector<Eigen::Isometry3d>& camera_poses, const Cloud* model);

}  // namespace reglab
