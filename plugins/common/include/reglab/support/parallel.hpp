#pragma once
// Reductions whose result does not depend on the thread count (issue 8.5): the
// items are cut into chunks of a fixed size, each chunk is summed by whichever
// thread takes it, and the chunk sums are combined in chunk order. Floating-point
// addition is not associative, so summing per thread (the usual OpenMP reduction)
// gives results that change in the last bits with the number of threads.
#include <algorithm>
#include <vector>

namespace reglab::support {

// Items per chunk: large enough that the per-chunk overhead vanishes, small enough
// that two threads get work on a few thousand points.
constexpr long kReductionChunk = 2048;

// Calls body(begin, end, partial) for consecutive chunks [begin, end) of [0, n)
// in parallel, then adds the partials in chunk order into one Acc (which needs a
// default constructor giving zero and operator+=).
template <class Acc, class Body>
Acc chunked_reduce(long n, int threads, Body&& body) {
  const long chunks = n > 0 ? (n + kReductionChunk - 1) / kReductionChunk : 0;
  std::vector<Acc> partial(static_cast<size_t>(chunks));
#pragma omp parallel for num_threads(threads > 0 ? threads : 1) schedule(dynamic, 1)
  for (long c = 0; c < chunks; ++c)
    body(c * kReductionChunk, std::min(n, (c + 1) * kReductionChunk), partial[static_cast<size_t>(c)]);
  Acc total{};
  for (const Acc& p : partial) total += p;
  return total;
}

}  // namespace reglab::support
