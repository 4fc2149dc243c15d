#pragma once
// The sample-consensus iteration count (Fischler & Bolles 1981): draws needed to
// pick, with probability `confidence`, at least one sample of `sample_size`
// correspondences that are all inliers, when a fraction `inlier_ratio` of the
// correspondences are inliers:  N = ceil(log(1 - confidence) / log(1 - w^s)).
// Header-only: the ransac plugin stops on it, bench/stage_floor counts the
// aligner's floor with it, tests/aligners checks it on hand-computed cases.
#include <cmath>
#include <limits>
#include <optional>

namespace reglab::ransac {

// N as above; 0 when every correspondence is an inlier (w >= 1: any sample is
// good, nothing more to draw); nullopt when no finite count reaches the
// confidence (w <= 0, confidence >= 1, or w^s too small for 1 - w^s to differ
// from 1 in double precision).
inline std::optional<long> iterations_needed(double inlier_ratio, int sample_size, double confidence) {
  if (!(inlier_ratio > 0) || !(confidence < 1)) return std::nullopt;
  const double w = std::min(1.0, inlier_ratio);
  const double p_good = std::pow(w, sample_size);
  if (p_good >= 1.0) return 0L;
  const double n = std::ceil(std::log(1.0 - confidence) / std::log(1.0 - p_good));
  if (!std::isfinite(n) || n > static_cast<double>(std::numeric_limits<long>::max() / 2)) return std::nullopt;
  return static_cast<long>(std::max(0.0, n));
}

}  // namespace reglab::ransac
