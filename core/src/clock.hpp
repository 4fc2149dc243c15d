#pragma once
// Wall and process CPU time for the engines' records: the pipeline's stage
// timings, the study's cell times, the sequence's frame times (private to core/src).
#include <chrono>
#include <ctime>

namespace reglab::timing {

using Clock = std::chrono::steady_clock;
inline double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }
// process CPU time, all threads: wall time on a shared machine says little
inline double cpu_now() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

}  // namespace reglab::timing
