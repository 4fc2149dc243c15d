#pragma once
// The iteration of the one ICP loop: pair up at the current estimate, sum the
// estimator over the pairs in fixed chunks (bit-identical for any thread count,
// support/parallel.hpp), solve for the increment, apply it on the left, and test
// the criteria (IcpCriteria).
#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "reglab/support/icp_correspondences.hpp"

namespace reglab::support {

struct IcpIterations {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();  // the estimate (rotation re-orthonormalised when the loop ran to its end)
  int iterations = 0;
  std::vector<double> rmse_per_iteration;  // RMSE of each iteration's accepted pairs, before its update
  bool criteria = false;                   // the convergence criteria were met
  std::string reason;                      // why the loop stopped early (too few pairs, undetermined estimate)
  NearestTrack track;                      // the searches' state (the final evaluation continues it)
};

// Iterates from T_init. `estimator` has been prepared with the search's clouds.
IcpIterations iterate(const CorrespondenceSearch& search, const IcpEstimator& estimator, const IcpOptions& o,
                      const Eigen::Isometry3d& T_init, const std::string& plugin);

}  // namespace reglab::support
