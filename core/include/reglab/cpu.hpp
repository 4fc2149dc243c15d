#pragma once
// What the CPU running reglab can do, for the kernels that carry an AVX2 copy
// beside their baseline one (core matching, ransac's scoring, fpfh's pair
// features, shot's neighbour passes): each copy gives the same bits, so the
// choice is speed only.

// For the lane functions such a kernel is made of: inlined into each copy, so
// that every copy compiles them for its own instruction set.
#if defined(__GNUC__)
#define REGLAB_ALWAYS_INLINE __attribute__((always_inline)) inline
#else
#define REGLAB_ALWAYS_INLINE inline
#endif

namespace reglab {

// True when this CPU executes AVX2 (x86-64; false elsewhere).
inline bool cpu_has_avx2() {
#if defined(__GNUC__) && defined(__x86_64__)
  return __builtin_cpu_supports("avx2");
#else
  return false;
#endif
}

namespace detail {
// Test hook: with false, the kernels that choose their copy at each call through
// use_avx2() (core matching, shot) run the baseline copy even where the CPU has
// AVX2, so that a test compares the two copies' bits on one machine.
void allow_wide_kernels(bool allowed);
bool wide_kernels_allowed();
}  // namespace detail

// The AVX2 copy, now: the CPU has AVX2 and the test hook allows it.
inline bool use_avx2() { return cpu_has_avx2() && detail::wide_kernels_allowed(); }

}  // namespace reglab
