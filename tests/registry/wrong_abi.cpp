// Exports the plugin symbol, but claims another ABI: the loader must refuse it
// after reading only the first int.
#include <boost/dll/alias.hpp>

#include "reglab/plugin.hpp"

namespace wrong_abi {
struct FuturePluginInfo {
  int abi = reglab::kAbiVersion + 100;
  double something_else[4] = {1, 2, 3, 4};
};
const reglab::PluginInfo& info() {
  static const FuturePluginInfo instance;
  return *reinterpret_cast<const reglab::PluginInfo*>(&instance);
}
}  // namespace wrong_abi
BOOST_DLL_ALIAS(wrong_abi::info, REGLAB_PLUGIN_SYMBOL)
