// The arithmetic behind RANSAC's early exit and bench/stage_floor's table, on
// hand-computed cases (issue 20: every number the table prints is computed by
// code checked here).
#include <cmath>

#include "ransac_iterations.hpp"
#include "stage_floor.hpp"
#include "test_support.hpp"

using reglab::ransac::iterations_needed;

TEST_CASE("ransac iterations: ceil(log(1 - p) / log(1 - w^s)) on hand-computed cases", "[ransac][stage_floor]") {
  // w = 0.5, s = 3: w^s = 0.125, log(0.01) / log(0.875) = 34.49
  CHECK(iterations_needed(0.5, 3, 0.99) == 35L);
  // w = 0.1, s = 3: w^s = 0.001, log(0.001) / log(0.999) = 6904.3
  CHECK(iterations_needed(0.1, 3, 0.999) == 6905L);
  // w = 0.2, s = 3: w^s = 0.008, log(0.001) / log(0.992) = 860.01
  CHECK(iterations_needed(0.2, 3, 0.999) == 861L);
  // w = 0.9, s = 4: w^s = 0.6561, log(0.05) / log(0.3439) = 2.81
  CHECK(iterations_needed(0.9, 4, 0.95) == 3L);
}

TEST_CASE("ransac iterations: the limits", "[ransac][stage_floor]") {
  CHECK(iterations_needed(1.0, 3, 0.999) == 0L);  // every sample is good
  CHECK(iterations_needed(1.5, 3, 0.999) == 0L);  // a ratio above 1 counts as 1
  CHECK(iterations_needed(0.5, 3, 0.0) == 0L);    // no confidence asked for
  CHECK_FALSE(iterations_needed(0.0, 3, 0.999));  // no inlier: no finite count
  CHECK_FALSE(iterations_needed(-0.1, 3, 0.999));
  CHECK_FALSE(iterations_needed(0.5, 3, 1.0));    // certainty: never reached
  CHECK_FALSE(iterations_needed(1e-7, 3, 0.999)); // 1 - 1e-21 == 1 in double
  CHECK_FALSE(iterations_needed(std::nan(""), 3, 0.999));
}

TEST_CASE("stage floor: ratio, median and the floors' sums on hand-computed cases", "[stage_floor]") {
  using namespace reglab::bench;
  CHECK(ratio(0.3, 0.1) == Approx(3.0));
  CHECK(std::isnan(ratio(0.3, 0.0)));
  CHECK(std::isnan(ratio(0.3, -1.0)));
  CHECK(median({3.0, 1.0, 2.0}) == 2.0);
  CHECK(median({4.0, 1.0, 3.0, 2.0}) == 2.5);
  CHECK(std::isnan(median({})));
  CHECK(neighbour_floor(0.01, 0.04) == Approx(0.05));
  // 2 ms build, 20 iterations of (3 ms search + 0.01 ms solve) = 62.2 ms
  CHECK(refine_floor(0.002, 0.003, 0.00001, 20) == Approx(0.0622));
  // 100 inliers of 1000 correspondences, s = 3, p = 0.999: 6905 iterations
  CHECK(align_iterations(100, 1000, 3, 0.999, 50000) == 6905);
  CHECK(align_iterations(100, 1000, 3, 0.999, 5000) == 5000);  // capped at max_iterations
  CHECK(align_iterations(0, 1000, 3, 0.999, 5000) == 5000);    // no inlier: every iteration
  CHECK(align_iterations(0, 0, 3, 0.999, 5000) == 0);          // nothing to verify
  CHECK(align_floor(2e-6, 6905, 1) == Approx(0.01381));
  CHECK(align_floor(2e-6, 6905, 2) == Approx(0.006905));  // verifications split over two threads
  CHECK(align_floor(2e-6, 6905, 0) == Approx(0.01381));   // no thread count: one
  CHECK(format_row("refine", 0.5, 0.25) ==
        "refine                                          0.5000    0.2500   2.00x");
  CHECK(format_row("refine", 0.5, 0) ==
        "refine                                          0.5000         -       -");
}
