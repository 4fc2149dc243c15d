#pragma once
// What a plugin library exports: one symbol, `reglab_plugin_info`, a function
// returning the PluginInfo below. The loader reads `abi` before anything else.
#include <functional>
#include <memory>
#include <string>

#include <boost/dll/alias.hpp>

#include "reglab/interfaces.hpp"
#include "reglab/params.hpp"

namespace reglab {

// Bump whenever a type in core/include/reglab changes layout or a virtual.
constexpr int kAbiVersion = 3;  // 3: RefineResult's degeneracy fields

struct PluginInfo {
  int abi = kAbiVersion;  // first member: the loader reads it before trusting the rest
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
