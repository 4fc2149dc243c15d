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
  // The estimator's further constraint rows (IcpEstimator::add_constraint_rows):
  // row k is [row_q[k] x row_g[k] ; row_g[k]] (target coordinates); none by default.
  std::vector<Eigen::Vector3d> row_q, row_g;
};

// Sets r.fitness, r.inlier_rmse, r.correspondences and r.information for the
// estimate T; with `estimator`, its constraint rows at the final pairs are
// collected and added to r.information. `track`: the loop's searches
// (IcpIterations::track, moved in: the evaluation is its last use), which make
// the search cheap, not different.
FinalPairs evaluate(const CorrespondenceSearch& search, const Eigen::Isometry3d& T, RefineResult& r,
                    const IcpEstimator* estimator = nullptr, NearestTrack track = {});

}  // namespace reglab::support
