#include "reglab/support/icp.hpp"

#include <stdexcept>
#include <utility>
#include <vector>

#include "reglab/support/icp_iteration.hpp"
#include "reglab/support/support.hpp"

namespace reglab::support {

namespace {

std::string kernel_doc() {
  std::string s = "weight of a pair by its residual (robust_kernel.hpp):";
  for (const auto& k : RobustKernel::names()) s += (k == "none" ? " " : ", ") + k;
  return s;
}

// ICP from `start` on the search's clouds, up to the verdict of the criteria;
// `final_pairs` receives the pairs of the final evaluation.
RefineResult refine_from(const CorrespondenceSearch& search, const IcpEstimator& estimator, const IcpOptions& o,
                         const Eigen::Isometry3d& start, const std::string& plugin, FinalPairs& final_pairs) {
  RefineResult r;
  IcpIterations it = iterate(search, estimator, o, start, plugin);
  r.T_target_source = it.T;
  r.iterations = it.iterations;
  r.rmse_per_iteration = std::move(it.rmse_per_iteration);
  r.reason = std::move(it.reason);
  if (!r.reason.empty()) return r;
  final_pairs = evaluate(search, r.T_target_source, r, &estimator, std::move(it.track));
  r.converged = it.criteria || !o.criteria.fail_after_max_iterations;
  r.verdict = r.converged ? Verdict::ok : Verdict::failed;
  if (!r.converged)
    r.reason = "reached max_iterations (" + std::to_string(o.criteria.max_iterations) +
               ") without meeting the convergence criteria";
  return r;
}

}  // namespace

ParamTable icp_param_table() {
  return ParamTable{
      p_length("max_correspondence_distance", "3res", 1e-5, 100.0,
               "pairs farther apart are ignored (PCL's default is unbounded)"),
      p_int("max_iterations", 50, 1, 100000, "iteration limit"),
      p_double("transformation_epsilon", 1e-10, 0.0, 1.0,
               "stop when the step's squared translation (m^2) and squared rotation angle (rad^2) are both below this"),
      p_double("relative_rmse", 1e-6, 0.0, 1.0,
               "stop when the correspondences' RMSE changes by at most this fraction between iterations"),
      p_bool("fail_after_max_iterations", false, "report not converged when max_iterations is reached"),
      p_bool("use_reciprocal_correspondences", false,
             "keep a pair only when each point is the other's nearest neighbour"),
      p_angle("max_normal_angle", "0deg", 0.0, 180.0,
              "reject pairs whose normals are further apart than this (0 = off; needs normals on both sides)"),
      p_enum("robust_kernel", "none", RobustKernel::names(), kernel_doc()),
      p_length("kernel_scale", "1res", 1e-6, 10.0,
               "the kernel's scale k: where huber starts to down-weight, where tukey cuts off, the residual "
               "cauchy, geman_mcclure and welsch weigh against"),
      p_double("min_fitness", 0.2, 0.0, 1.0,
               "below this fraction of source points with a target point within max_correspondence_distance the "
               "result fails"),
      p_double("degeneracy_threshold", 1e-2, 0.0, 1.0,
               "below this smallest / largest eigenvalue of the final pairs' point-to-plane normal equations the "
               "verdict is weak, naming the least constrained motion (0 = off), unless the probe below finds one "
               "minimum"),
      p_length("degeneracy_probe", "0", 0.0, 10.0,
               "below degeneracy_threshold, ICP restarts from the result moved this far either way along the least "
               "constrained motion; when both come back to within a third of it the verdict is ok (0 = no probe; "
               "`reglab reconstruct` sets 1.5res: a wrong alignment can have a minimum of its own)"),
      p_int("threads", 0, 0, 1024, "OpenMP threads (0 = this run's share of the thread budget)")};
}

namespace {

// core's ParamTable is built from an initializer list only: the joined specs
// are spelled out as one, for the sizes a refiner's table can have.
constexpr size_t kMaxIcpParams = 48;

template <size_t... I>
ParamTable table_of(const std::vector<ParamSpec>& s, std::index_sequence<I...>) {
  return ParamTable{s[I]...};
}

template <size_t N = 0>
ParamTable table_of(const std::vector<ParamSpec>& s) {
  if constexpr (N > kMaxIcpParams) {
    throw std::logic_error("icp_param_table: more than " + std::to_string(kMaxIcpParams) + " parameters");
  } else {
    if (s.size() == N) return table_of(s, std::make_index_sequence<N>{});
    return table_of<N + 1>(s);
  }
}

}  // namespace

ParamTable icp_param_table(const ParamTable& own) {
  std::vector<ParamSpec> specs = own.specs();
  const ParamTable shared = icp_param_table();
  for (const ParamSpec& s : shared.specs()) specs.push_back(s);
  return table_of(specs);
}

IcpSettings::IcpSettings(const Params& p)
    : max_correspondence_distance(p.length("max_correspondence_distance")),
      reciprocal(p.boolean("use_reciprocal_correspondences")),
      max_normal_angle(p.angle("max_normal_angle")),
      kernel(p.str("robust_kernel")),
      kernel_scale(p.length("kernel_scale")),
      min_fitness(p.real("min_fitness")),
      degeneracy_threshold(p.real("degeneracy_threshold")),
      degeneracy_probe(p.length("degeneracy_probe")),
      threads(p.integer("threads")) {
  criteria.max_iterations = static_cast<long>(p.integer("max_iterations"));
  criteria.transformation_epsilon = p.real("transformation_epsilon");
  criteria.relative_rmse = p.real("relative_rmse");
  criteria.fail_after_max_iterations = p.boolean("fail_after_max_iterations");
}

IcpOptions IcpSettings::options(const Frame& source, const std::string& plugin) const {
  IcpOptions o;
  o.max_correspondence_distance = length_m(max_correspondence_distance, "max_correspondence_distance", source, plugin);
  o.criteria = criteria;
  o.reciprocal = reciprocal;
  o.max_normal_angle = max_normal_angle;
  o.kernel = kernel;
  o.kernel_scale = length_m(kernel_scale, "kernel_scale", source, plugin);
  o.min_fitness = min_fitness;
  o.degeneracy_threshold = degeneracy_threshold;
  o.degeneracy_probe = length_m(degeneracy_probe, "degeneracy_probe", source, plugin);
  o.threads = support::threads(threads);
  return o;
}

RefineResult run_icp(const Frame& source, const Frame& target, const Eigen::Isometry3d& T_init,
                     IcpEstimator& estimator, const IcpOptions& o, const std::string& plugin) {
  require_points(source, 1, plugin);
  require_points(target, 1, plugin);
  RobustEstimator robust(estimator, RobustKernel(o.kernel, o.kernel_scale));
  RefineResult r;
  r.T_target_source = T_init;
  const IcpClouds clouds = icp_clouds(source, target, robust, o, plugin, r.reason);
  if (!r.reason.empty()) return r;
  robust.prepare(*clouds.source, *clouds.target);
  const CorrespondenceSearch search(clouds, o);
  FinalPairs final_pairs;
  r = refine_from(search, robust, o, T_init, plugin, final_pairs);
  if (!r.converged) return r;
  const IcpRestart restart = [&](const Eigen::Isometry3d& start) {
    FinalPairs unused;
    RefineResult p = refine_from(search, robust, o, start, plugin, unused);
    if (p.converged) check_fitness(p, o);
    return p;
  };
  check_credibility(r, final_pairs, T_init, o, restart, plugin);
  return r;
}

}  // namespace reglab::support
