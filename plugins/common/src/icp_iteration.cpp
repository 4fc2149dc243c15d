#include "reglab/support/icp_iteration.hpp"

#include <Eigen/SVD>
#include <spdlog/spdlog.h>

#include <cmath>

#include "reglab/input_output.hpp"
#include "reglab/support/parallel.hpp"

namespace reglab::support {

namespace {

// Per chunk of source points in one iteration.
struct IterationSums {
  IcpAccumulator a;  // a.pairs: pairs with a positive robust weight (the estimate's)
  double sum_d2 = 0;
  long pairs = 0;  // accepted pairs (their RMSE is the iteration's)
  IterationSums& operator+=(const IterationSums& o) {
    a += o.a;
    sum_d2 += o.sum_d2;
    pairs += o.pairs;
    return *this;
  }
};

IterationSums sum_pairs(const Correspondences& c, const IcpClouds& clouds, const IcpEstimator& estimator,
                        const Eigen::Isometry3d& T, int threads) {
  const Eigen::Vector3d& ref = clouds.reference;
  return chunked_reduce<IterationSums>(
      static_cast<long>(c.target.size()), threads, [&](long b, long e, IterationSums& acc) {
        for (long i = b; i < e; ++i) {
          const auto k = static_cast<size_t>(i);
          if (c.target[k] < 0) continue;
          const Point& q = (*clouds.target)[static_cast<size_t>(c.target[k])];
          const IcpPair pair{static_cast<int>(i), c.target[k], c.moved[k].cast<double>() - ref,
                             q.getVector3fMap().cast<double>() - ref, T};
          acc.sum_d2 += c.d2[k];
          ++acc.pairs;
          estimator.add(pair, 1.0, acc.a);
        }
      });
}

std::string too_few_pairs(long pairs, long need, double max_d, long it, const IcpEstimator& estimator) {
  return "only " + std::to_string(pairs) + " correspondences within max_correspondence_distance " + fmt_length_m(max_d) +
         " at iteration " + std::to_string(it) + " (" + estimator.name() + " needs " + std::to_string(need) + ")";
}

// Many products of rotations drift from orthonormal in the last bits.
void orthonormalise(Eigen::Isometry3d& T) {
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(T.linear(), Eigen::ComputeFullU | Eigen::ComputeFullV);
  T.linear() = svd.matrixU() * svd.matrixV().transpose();
}

}  // namespace

IcpIterations iterate(const CorrespondenceSearch& search, const IcpEstimator& estimator, const IcpOptions& o,
                      const Eigen::Isometry3d& T_init, const std::string& plugin) {
  IcpIterations out;
  out.T = T_init;
  Eigen::Isometry3d& T = out.T;
  const Eigen::Vector3d& c = search.clouds().reference;
  const long need = estimator.min_pairs();
  Correspondences pairs;
  double prev_rmse = -1, least_rmse = -1;
  long stalled = 0;
  for (long it = 0; it < o.criteria.max_iterations; ++it) {
    search.pair_up(T, pairs);
    estimator.prepare_targets(pairs.target);
    const IterationSums sums = sum_pairs(pairs, search.clouds(), estimator, T, std::max(1, o.threads));
    if (sums.a.pairs < need) {
      out.reason = too_few_pairs(sums.a.pairs, need, o.max_correspondence_distance, it, estimator);
      return out;
    }
    const double rmse = std::sqrt(sums.sum_d2 / static_cast<double>(sums.pairs));
    out.rmse_per_iteration.push_back(rmse);
    Eigen::Isometry3d step;
    if (!estimator.solve(sums.a, step)) {
      out.reason = std::string("degenerate geometry: the ") + estimator.name() +
                   " estimate is undetermined at iteration " + std::to_string(it);
      return out;
    }
    // The step is about the reference point c: back to target coordinates.
    Eigen::Isometry3d dT = step;
    dT.translation() = step.translation() + c - step.linear() * c;
    T = dT * T;
    out.iterations = static_cast<int>(it + 1);
    const double angle = Eigen::AngleAxisd(step.linear()).angle();
    spdlog::trace("{}: iteration {}: {} pairs, rmse {:.6f} m, step {:.3g} m / {:.3g} rad", plugin, it, sums.pairs, rmse,
                  step.translation().norm(), angle);
    const bool small_step = step.translation().squaredNorm() < o.criteria.transformation_epsilon &&
                            angle * angle < o.criteria.transformation_epsilon;
    const bool flat = prev_rmse >= 0 && std::abs(prev_rmse - rmse) <= o.criteria.relative_rmse * prev_rmse;
    prev_rmse = rmse;
    if (least_rmse >= 0 && rmse >= least_rmse * (1 - o.criteria.relative_rmse)) {
      ++stalled;
    } else {
      stalled = 0;
    }
    least_rmse = least_rmse < 0 ? rmse : std::min(least_rmse, rmse);
    const bool stall = o.criteria.stall_iterations > 0 && stalled >= o.criteria.stall_iterations;
    if (small_step || flat || stall) {
      out.criteria = true;
      break;
    }
  }
  orthonormalise(T);
  out.track = std::move(pairs.track);
  return out;
}

}  // namespace reglab::support
