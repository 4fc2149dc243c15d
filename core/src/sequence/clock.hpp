#pragma once
// Wall and process CPU time for the sequence engine's records (private).
#include <chrono>
#include <ctime>

namespace reglab::sequence_clock {

using Clock = std::chrono::steady_clock;
inline double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }
// process CPU time, all threads: wall time on a shared machine says little
inline double cpu_now() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

}  // namespace reglab::sequence_clock
