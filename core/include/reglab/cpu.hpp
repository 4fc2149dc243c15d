#pragma once
// What the CPU running reglab can do, for the kernels that carry an AVX2 copy
// beside their baseline one (core matching, ransac's scoring, fpfh's pair
// features): each copy gives the same bits, so the choice is speed only.
namespace reglab {

// True when this CPU executes AVX2 (x86-64; false elsewhere).
inline bool cpu_has_avx2() {
#if defined(__GNUC__) && defined(__x86_64__)
  return __builtin_cpu_supports("avx2");
#else
  return false;
#endif
}

}  // namespace reglab
