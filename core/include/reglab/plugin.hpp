#pragma once
// What a plugin library exports: one symbol, `reglab_plugin_info`, a function
// returning the PluginInfo below. The loader reads `abi` before anything else.
#include <functional>
#include <memory>
#include <string>

#include <boost/dll/alias.hpp>
#include <cstdint>
#include <pcl/pcl_config.h>

#include "reglab/interfaces.hpp"
#include "reglab/params.hpp"
#include "reglab/types.hpp"

namespace reglab {

// Bump whenever a type in core/include/reglab changes layout or a virtual.
// tests/registry pins abi_layout_signature() to this number: a layout change
// without a bump fails there.
constexpr int kAbiVersion = 6;  // 3: RefineResult's degeneracy fields; 4: the AbiKey; 5: RefineResult::verdict;
                                // 6: Filter::voxel_leaf, Refiner::correspondence_distance_m

namespace abi_detail {
constexpr std::uint32_t mix(std::uint32_t h, std::uint32_t v) { return (h ^ v) * 16777619u; }  // FNV-1a step
template <typename... T>
constexpr std::uint32_t layout_of() {
  std::uint32_t h = 2166136261u;
  ((h = mix(mix(h, static_cast<std::uint32_t>(sizeof(T))), static_cast<std::uint32_t>(alignof(T)))), ...);
  return h;
}
}  // namespace abi_detail

struct PluginInfo;

// The size and alignment of every type that crosses the plugin boundary, hashed.
// Computed in each translation unit that includes this header, so a plugin
// built with other Eigen alignment flags or another PCL carries its own value.
constexpr std::uint32_t abi_layout_signature() {
  return abi_detail::layout_of<Point, Cloud, CameraIntrinsics, Frame, Keypoints, Descriptors, Correspondence,
                               FeatureSet, AlignResult, RefineResult, Length, ParamValue, ParamSpec, ParamTable,
                               Params, std::string, std::shared_ptr<void>, std::function<void()>,
                               Eigen::Isometry3d, Eigen::Matrix<double, 6, 6>, Eigen::Matrix4f>();
}

// What a plugin library and the reglab loading it must agree on. Plain ints,
// first in PluginInfo: the loader reads `version` first (it has been the first
// int of every ABI), then, when that matches, the rest, before trusting any
// other member. Each field is compared; a difference names itself.
struct AbiKey {
  int version = kAbiVersion;
  int compiler = 0;        // 1 GCC, 2 Clang, 0 another
  int compiler_major = 0;
  int cxx11_abi = -1;      // libstdc++'s _GLIBCXX_USE_CXX11_ABI (std::string, std::list layout)
  int pcl_version = 0;     // PCL_VERSION, e.g. 101300 for 1.13.0
  int eigen_version = 0;   // world * 10000 + major * 100 + minor, e.g. 30407
  int eigen_max_align = 0; // EIGEN_MAX_STATIC_ALIGN_BYTES: fixed-size Eigen members' alignment
  std::uint32_t layout = 0;  // abi_layout_signature()
};

// The key of the code being compiled now (inline: evaluated in the plugin's own build).
inline AbiKey this_build_abi_key() {
  AbiKey k;
#if defined(__clang__)
  k.compiler = 2;
  k.compiler_major = __clang_major__;
#elif defined(__GNUC__)
  k.compiler = 1;
  k.compiler_major = __GNUC__;
#endif
#ifdef _GLIBCXX_USE_CXX11_ABI
  k.cxx11_abi = _GLIBCXX_USE_CXX11_ABI;
#endif
  k.pcl_version = PCL_VERSION;
  k.eigen_version = EIGEN_WORLD_VERSION * 10000 + EIGEN_MAJOR_VERSION * 100 + EIGEN_MINOR_VERSION;
  k.eigen_max_align = EIGEN_MAX_STATIC_ALIGN_BYTES;
  k.layout = abi_layout_signature();
  return k;
}

// "" when `plugin` matches `host`, else which parts differ, with both values
// ("PCL 1.12.1 vs 1.13.0; compiler clang 14 vs gcc 12").
std::string abi_key_difference(const AbiKey& plugin, const AbiKey& host);

struct PluginInfo {
  AbiKey abi = this_build_abi_key();  // first member: the loader reads it before trusting the rest
  Kind kind = Kind::Filter;
  std::string name, version, summary;
  ParamTable params;
  std::function<std::unique_ptr<PluginObject>(const Params&)> create;
};

using PluginInfoFn = const PluginInfo&();

}  // namespace reglab

#define REGLAB_PLUGIN_SYMBOL reglab_plugin_info

// REGLAB_PLUGIN(Class, "name", "version", "summary", table)
// Class derives from one interface (Detector, ...) and has a constructor taking
// `const reglab::Params&`; `table` is a ParamTable expression.
#define REGLAB_PLUGIN(CLASS, NAME, VERSION, SUMMARY, ...)                                   \
  namespace reglab_plugin_export {                                                          \
  const ::reglab::PluginInfo& info() {                                                      \
    static const ::reglab::PluginInfo instance = [] {                                       \
      ::reglab::PluginInfo i;                                                               \
      i.kind = CLASS::kind;                                                                 \
      i.name = NAME;                                                                        \
      i.version = VERSION;                                                                  \
      i.summary = SUMMARY;                                                                  \
      i.params = ::reglab::ParamTable(__VA_ARGS__);                                         \
      i.create = [](const ::reglab::Params& p) -> std::unique_ptr<::reglab::PluginObject> { \
        return std::make_unique<CLASS>(p);                                                  \
      };                                                                                    \
      return i;                                                                             \
    }();                                                                                    \
    return instance;                                                                        \
  }                                                                                         \
  }                                                                                         \
  BOOST_DLL_ALIAS(reglab_plugin_export::info, REGLAB_PLUGIN_SYMBOL)
