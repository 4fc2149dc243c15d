#pragma once
// What the benchmarks share: a registry of the build tree's plugins.
#include "reglab/registry.hpp"

namespace reglab::bench {

inline const Registry& registry() {
  static const Registry r = [] {
    Registry reg;
    reg.add_directory(REGLAB_BENCH_PLUGIN_DIR);
    return reg;
  }();
  return r;
}

}  // namespace reglab::bench
