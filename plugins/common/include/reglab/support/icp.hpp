#pragma once
// The one ICP loop (issue 8.3, issue 19.1) behind every refiner plugin: a plugin
// chooses an estimator, the loop does everything else the same way for all of
// them, so that comparing refiners compares the estimators only. Its units:
//   icp_estimator.hpp        the estimator strategy (prepare, add, the shared 6x6 solve)
//   robust_kernel.hpp        the robust kernels, wrapping any estimator
//   icp_correspondences.hpp  the clouds, the correspondence search and its rejectors
//   icp_iteration.hpp        the iteration and its criteria
//   icp_evaluation.hpp       the final pairs: fitness, inlier RMSE, information matrix
//   icp_credibility.hpp      fitness floor, degeneracy, probe
//   icp_refiner.hpp          a refiner plugin over an estimator, in a few lines
#include <Eigen/Geometry>
#include <string>

#include "reglab/params.hpp"
#include "reglab/support/icp_credibility.hpp"
#include "reglab/support/icp_estimator.hpp"
#include "reglab/support/icp_options.hpp"
#include "reglab/support/robust_kernel.hpp"
#include "reglab/types.hpp"

namespace reglab::support {

// The parameter table every ICP refiner plugin declares (one table, one meaning).
ParamTable icp_param_table();
// A refiner's own parameters (its estimator's), then the shared table.
ParamTable icp_param_table(const ParamTable& own);

// Registers source onto target from T_init: prepares `estimator` for this
// registration's clouds, iterates, evaluates the final pairs and checks the
// result's credibility. `estimator` is the plugin's, for this registration only.
RefineResult run_icp(const Frame& source, const Frame& target, const Eigen::Isometry3d& T_init,
                     IcpEstimator& estimator, const IcpOptions& options, const std::string& plugin);

}  // namespace reglab::support
