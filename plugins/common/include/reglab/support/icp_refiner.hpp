#pragma once
// A refiner plugin over the one ICP loop: the plugin names an estimator
// (default-constructible, derived from IcpEstimator) and the loop does the rest,
// with the shared parameter table:
//
//   REGLAB_ICP_REFINER(MyEstimator, "my_icp", "1.0.0", "one line: method (reference)")
//
// An estimator with parameters of its own declares them, and a nested
// `Settings` type reading them (constructor Settings(const Params&), called once
// when the plugin is built, with the shared IcpSettings: a misspelt name fails
// there); a fresh estimator per registration is then built as
// Estimator(const Settings&, const IcpOptions&) (the registration's resolved
// options: lengths in metres, the thread count):
//
//   REGLAB_ICP_REFINER_WITH(MyEstimator, "my_icp", "1.0.0", "summary", (ParamTable{p_int(...), ...}))
//
// A fresh estimator per registration: prepare() may keep per-point data, and
// concurrent refine() calls share nothing.
#include <optional>
#include <string>
#include <type_traits>
#include <utility>

#include "reglab/plugin.hpp"
#include "reglab/support/icp.hpp"

namespace reglab::support {

namespace icp_detail {
struct NoSettings {
  explicit NoSettings(const Params& /*p*/) {}
};
template <class E, class = void>
struct SettingsOf {
  using type = NoSettings;
};
template <class E>
struct SettingsOf<E, std::void_t<typename E::Settings>> {
  using type = typename E::Settings;
};
}  // namespace icp_detail

template <class Estimator>
class IcpRefiner : public Refiner {
 public:
  using OwnSettings = typename icp_detail::SettingsOf<Estimator>::type;

  IcpRefiner(const Params& p, std::string name) : shared_(p), own_(p), name_(std::move(name)) {}

  RefineResult refine(const Frame& source, const Frame& target, const Eigen::Isometry3d& T_init) const override {
    const IcpOptions o = shared_.options(source, name_);
    if constexpr (std::is_same_v<OwnSettings, icp_detail::NoSettings>) {
      Estimator estimator;
      return run_icp(source, target, T_init, estimator, o, name_);
    } else {
      Estimator estimator(own_, o);
      return run_icp(source, target, T_init, estimator, o, name_);
    }
  }

  std::optional<double> correspondence_distance_m(double resolution) const override {
    return shared_.max_correspondence_distance.metres(resolution);
  }

 private:
  IcpSettings shared_;
  OwnSettings own_;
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
