#pragma once
// The options of the one ICP loop: one meaning for every estimator.
#include <string>

#include "reglab/params.hpp"
#include "reglab/types.hpp"

namespace reglab::support {

// One set of convergence criteria with one meaning for every estimator.
struct IcpCriteria {
  long max_iterations = 50;
  // Stop when the increment's squared translation (m^2) and squared rotation
  // angle (rad^2) are both below this.
  double transformation_epsilon = 1e-10;
  // Stop when the correspondences' RMSE changes by at most this fraction.
  double relative_rmse = 1e-6;
  // With n > 0: stop when n iterations in a row have not brought the RMSE below
  // its least value so far by more than relative_rmse (the estimate cycles
  // between poses of one RMSE, which neither test above ends). 0: off.
  long stall_iterations = 0;
  // Reaching max_iterations counts as converged unless this is set (as PCL).
  bool fail_after_max_iterations = false;
};

// The options of one registration: lengths in metres, the thread count resolved.
struct IcpOptions {
  double max_correspondence_distance = 0.03;  // m
  bool reciprocal = false;
  double max_normal_angle = 0;  // rad; 0 = no normal-compatibility test
  std::string kernel = "none";  // one of RobustKernel::names()
  double kernel_scale = 0.01;   // m (robust_kernel.hpp)
  IcpCriteria criteria;
  double min_fitness = 0.2;
  double degeneracy_threshold = 1e-2;
  // When the ratio is below the threshold: ICP is restarted from the result moved
  // this far (m of displacement at the pairs) either way along the weakest motion;
  // when both restarts come back to within a third of it, the pairs do fix that
  // motion (weakly, but to a single minimum) and the result stands. 0 = no probe.
  double degeneracy_probe = 0;
  int threads = 1;
};

// The shared parameters of every ICP refiner (icp_param_table()), read once when
// the plugin is built (issue 18.4: a misspelt name fails there, not on the branch
// that reads it). Lengths stay as given ("3res" too) and the thread count as
// requested, until options() resolves them for one registration.
struct IcpSettings {
  Length max_correspondence_distance;
  IcpCriteria criteria;
  bool reciprocal;
  double max_normal_angle;  // rad
  std::string kernel;
  Length kernel_scale;
  double min_fitness;
  double degeneracy_threshold;
  Length degeneracy_probe;
  long long threads;  // 0 = the calling thread's share of the budget

  explicit IcpSettings(const Params& p);
  // The options for registering `source` (lengths resolved against its
  // resolution, warning once below it; the thread count of the calling thread).
  IcpOptions options(const Frame& source, const std::string& plugin) const;
};

}  // namespace reglab::support
