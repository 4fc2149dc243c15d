#include "reglab/cpu.hpp"

#include <atomic>

namespace reglab::detail {
namespace {
std::atomic<bool> wide_allowed{true};
}
void allow_wide_kernels(bool allowed) { wide_allowed.store(allowed); }
bool wide_kernels_allowed() { return wide_allowed.load(std::memory_order_relaxed); }
}  // namespace reglab::detail
