#pragma once
// The arithmetic of bench/stage_floor.cpp (issue 20, "each stage against its
// floor"), header-only so that tests/aligners checks it on hand-computed cases:
// every number the table prints is one of these applied to measured times.
//
// Floors, each measured on the same machine in the same command as the stages:
//   preprocess, detect, describe  one k-d tree build over the cloud the stage sees
//                                 plus one neighbour query per point it computes at
//   align                         one hypothesis verification times the iterations
//                                 sample consensus needs at the measured inlier ratio,
//                                 over the threads the stage runs on
//   refine                        one k-d tree build over the target plus, per
//                                 iteration run, one correspondence search and one
//                                 6x6 solve
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "ransac_iterations.hpp"

namespace reglab::bench {

// Median of repeated timings (mean of the middle two for an even count); NaN when empty.
inline double median(std::vector<double> v) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// time / floor; NaN when the floor is not positive (nothing to compare with).
inline double ratio(double time_s, double floor_s) {
  if (!(floor_s > 0)) return std::numeric_limits<double>::quiet_NaN();
  return time_s / floor_s;
}

// A neighbourhood stage: tree build plus the batched queries (both measured).
inline double neighbour_floor(double build_s, double queries_s) { return build_s + queries_s; }

// The aligner: one verification times the iterations needed at the measured
// inlier ratio (inliers / correspondences), at most max_iterations (also when no
// finite count reaches the confidence).
inline long align_iterations(long inliers, long correspondences, int sample_size, double confidence,
                             long max_iterations) {
  if (correspondences <= 0) return 0;
  const auto n = ransac::iterations_needed(static_cast<double>(inliers) / static_cast<double>(correspondences),
                                           sample_size, confidence);
  return n ? std::min(*n, max_iterations) : max_iterations;
}
// Verifications are independent: on `threads` threads they take 1 / threads of the time.
inline double align_floor(double verify_s, long iterations, int threads) {
  return verify_s * static_cast<double>(iterations) / static_cast<double>(std::max(1, threads));
}

// The refiner: the target's tree once, then one search and one solve per iteration.
inline double refine_floor(double build_s, double search_s, double solve_s, int iterations) {
  return build_s + static_cast<double>(iterations) * (search_s + solve_s);
}

// One table row: "stage  time  floor  ratio" (ratio "-" without a floor).
inline std::string format_row(const std::string& label, double time_s, double floor_s) {
  char buf[160];
  const double r = ratio(time_s, floor_s);
  if (std::isnan(r))
    std::snprintf(buf, sizeof buf, "%-44s %9.4f %9s %7s", label.c_str(), time_s, "-", "-");
  else
    std::snprintf(buf, sizeof buf, "%-44s %9.4f %9.4f %6.2fx", label.c_str(), time_s, floor_s, r);
  return buf;
}

}  // namespace reglab::bench
