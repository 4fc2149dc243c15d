#pragma once
// The final evaluation of the one ICP loop: the pairs at the final estimate by
// distance alone (Open3D's evaluate_registration and
// get_information_matrix_from_point_clouds), their fitness, inlier RMSE,
// information matrix and count.
#include <Eigen/Geometry>
#include <vector>

#include "reglab/support/icp_correspondences.hpp"
#include "reglab/types.hpp"

namespace reglab::support {

// The target points of the final pairs and their normals (NaN where the target has none).
struct FinalPairs {
  std::vector<Eigen::Vector3d> q, n;
};

// Sets r.fitness, r.inlier_rmse, r.correspondences and r.information for the estimate T.
FinalPairs evaluate(const CorrespondenceSearch& search, const Eigen::Isometry3d& T, RefineResult& r);

}  // namespace reglab::support
