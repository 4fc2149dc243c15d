#pragma once
// Reductions whose result does not depend on the thread count (issue 8.5): the
// items are cut into chunks of a fixed size, each chunk is summed by whichever
// thread takes it, and the chunk sums are combined in chunk order. Floating-point
// addition is not associative, so summing per thread (the usual OpenMP reduction)
// gives results that change in the last bits with the number of threads.
#include <algorithm>
#include <cstddef>
#include <vector>

namespace reglab::support {

// Items per chunk: large enough that the per-chunk overhead vanishes, small enough
// that two threads get work on a few thousand points.
constexpr long kReductionChunk = 2048;

// The cache line of the x86-64 and AArch64 cores reglab runs on (bytes).
constexpr size_t kCacheLine = 64;

// Calls body(begin, end, partial) for consecutive chunks [begin, end) of [0, n)
// in parallel, then adds the partials in chunk order into one Acc (which needs a
// default constructor giving zero and operator+=).
//
// Each partial sits on cache lines of its own: consecutive chunks go to
// different threads, and an accumulator is written once per item, so two
// partials sharing a line (ICP's 488-byte sums did) bounce it between the cores
// on every item (false sharing: perf gave ICP's pair sums 2.2x the CPU samples
// on two threads that they had on one).
template <class Acc, class Body>
Acc chunked_reduce(long n, int threads, Body&& body) {
  struct alignas(kCacheLine) Partial {
    Acc acc{};
  };
  const long chunks = n > 0 ? (n + kReductionChunk - 1) / kReductionChunk : 0;
  std::vector<Partial> partial(static_cast<size_t>(chunks));
#pragma omp parallel for num_threads(threads > 0 ? threads : 1) schedule(dynamic, 1)
  for (long c = 0; c < chunks; ++c)
    body(c * kReductionChunk, std::min(n, (c + 1) * kReductionChunk), partial[static_cast<size_t>(c)].acc);
  Acc total{};
  for (const Partial& p : partial) total += p.acc;
  return total;
}

}  // namespace reglab::support
