// A valid filter plugin built with another ABI key: CMake compiles this file with
// EIGEN_MAX_STATIC_ALIGN_BYTES=0 (as a plugin built with other Eigen alignment
// flags would be), so fixed-size Eigen members of Frame and the results have
// another alignment. Same kAbiVersion: only the key can catch it.
#include "reglab/plugin.hpp"

namespace {
class OtherKey : public reglab::Filter {
 public:
  explicit OtherKey(const reglab::Params&) {}
  reglab::Frame apply(const reglab::Frame& f) const override { return f; }
};
}  // namespace

REGLAB_PLUGIN(OtherKey, "test_other_key", "0.1.0", "test filter built with another Eigen alignment", {})
