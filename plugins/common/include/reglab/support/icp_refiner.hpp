#pragma once
// A refiner plugin over the one ICP loop: the plugin names an estimator
// (default-constructible, derived from IcpEstimator) and the loop does the rest,
// with the shared parameter table:
//
//   REGLAB_ICP_REFINER(MyEstimator, "my_icp", "1.0.0", "one line: method (reference)")
//
// An estimator with parameters of its own declares them and reads them in a
// constructor Estimator(const Params&, const Frame& source, const std::string& plugin)
// (lengths resolved against the source frame, as the shared ones):
//
//   REGLAB_ICP_REFINER_WITH(MyEstimator, "my_icp", "1.0.0", "summary", (ParamTable{p_int(...), ...}))
//
// A fresh estimator per registration: prepare() may keep per-point data, and
// concurrent refine() calls share nothing.
#include <string>
#include <type_traits>

#include "reglab/plugin.hpp"
#include "reglab/support/icp.hpp"

namespace reglab::support {

template <class Estimator>
class IcpRefiner : public Refiner {
 public:
  IcpRefiner(const Params& p, std::string name) : p_(p), name_(std::move(name)) {}

  RefineResult refine(const Frame& source, const Frame& target, const Eigen::Isometry3d& T_init) const override {
    if constexpr (std::is_constructible_v<Estimator, const Params&, const Frame&, const std::string&>) {
      Estimator estimator(p_, source, name_);
      return run_icp(source, target, T_init, estimator, icp_options(p_, source, name_), name_);
    } else {
      Estimator estimator;
      return run_icp(source, target, T_init, estimator, icp_options(p_, source, name_), name_);
    }
  }

 private:
  Params p_;
  std::string name_;
};

}  // namespace reglab::support

#define REGLAB_ICP_REFINER(ESTIMATOR, NAME, VERSION, SUMMARY)                                         \
  namespace reglab_plugin_export {                                                                    \
  struct IcpPlugin : ::reglab::support::IcpRefiner<ESTIMATOR> {                                       \
    explicit IcpPlugin(const ::reglab::Params& p) : ::reglab::support::IcpRefiner<ESTIMATOR>(p, NAME) {} \
  };                                                                                                  \
  }                                                                                                   \
  REGLAB_PLUGIN(reglab_plugin_export::IcpPlugin, NAME, VERSION, SUMMARY, ::reglab::support::icp_param_table())

// The same, for an estimator with parameters of its own (`OWN`, a ParamTable in
// parentheses), listed before the shared ones.
#define REGLAB_ICP_REFINER_WITH(ESTIMATOR, NAME, VERSION, SUMMARY, OWN)                               \
  namespace reglab_plugin_export {                                                                    \
  struct IcpPlugin : ::reglab::support::IcpRefiner<ESTIMATOR> {                                       \
    explicit IcpPlugin(const ::reglab::Params& p) : ::reglab::support::IcpRefiner<ESTIMATOR>(p, NAME) {} \
  };                                                                                                  \
  }                                                                                                   \
  REGLAB_PLUGIN(reglab_plugin_export::IcpPlugin, NAME, VERSION, SUMMARY, ::reglab::support::icp_param_table OWN)
