#pragma once
// Transform files: one rigid 4x4 matrix in a text file (core/src/io/transform_io.cpp).
// Trajectories (many poses) are read by trajectory_io.hpp.
#include <Eigen/Geometry>
#include <string>

namespace reglab {

// A 4x4 matrix (16 numbers, row-major, whitespace or commas) from a text file.
Eigen::Isometry3d load_transform(const std::string& path);
// Checks that a 4x4 matrix is a rigid transform; throws InputError naming `what`.
Eigen::Isometry3d to_isometry(const Eigen::Matrix4d& m, const std::string& what);

}  // namespace reglab
