// Graduated non-convexity with a truncated least squares cost (Yang, Antonante,
// Tzoumas, Carlone, "Graduated Non-Convexity for Robust Spatial Perception: From
// Non-Minimal Solvers to Global Outlier Rejection", RA-L 2020), on the mutual
// nearest neighbours in feature space. Each iteration solves the weighted
// registration in closed form (Horn / Umeyama, weighted) and updates the TLS
// weights in closed form for the current mu; mu starts at 1 / (2 r_max^2 / c^2 - 1)
// and grows by `gnc_factor` (1.4, as the paper and TEASER++) until the weights are
// binary or the cost stops changing.
//
// Optionally (max_clique, default on) a TEASER++-style pre-filter first keeps the
// maximum clique of the pairwise-consistency graph; it is bounded by
// max_clique_correspondences and max_clique_time_s, and when either bound is hit
// the alignment is reported as not converged with the reason: on feature matches
// with more outliers than GNC alone tolerates (about 70-80 %), its result would
// too often be a wrong pose reported as right.
#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <optional>

#include "max_clique.hpp"
#include "reglab/plugin.hpp"
#include "reglab/support/feature_pairs.hpp"
#include "reglab/support/support.hpp"

#include <spdlog/spdlog.h>

namespace {

using Vec3 = Eigen::Vector3d;

// The parameters, read once (issue 18.4): a misspelt name fails when the plugin is built.
struct Settings {
  reglab::Length noise_bound;  // resolved against the source frame per call
  double gnc_factor;
  long max_iterations;
  double cost_threshold;
  bool reciprocity;
  reglab::support::FeatureSearch search;
  bool max_clique;
  long long max_clique_correspondences;
  double max_clique_time_s;
  long min_inliers;
  long long threads;
  explicit Settings(const reglab::Params& p)
      : noise_bound(p.length("noise_bound")),
        gnc_factor(p.real("gnc_factor")),
        max_iterations(static_cast<long>(p.integer("max_iterations"))),
        cost_threshold(p.real("cost_threshold")),
        reciprocity(p.boolean("reciprocity")),
        search(p.str("feature_search") == "kdtree" ? reglab::support::FeatureSearch::KdTree
                                                   : reglab::support::FeatureSearch::BruteForce),
        max_clique(p.boolean("max_clique")),
        max_clique_correspondences(p.integer("max_clique_correspondences")),
        max_clique_time_s(p.real("max_clique_time_s")),
        min_inliers(static_cast<long>(p.integer("min_inliers"))),
        threads(p.integer("threads")) {}
};

// argmin_T sum w_i |T p_i - q_i|^2 over rigid T (Horn 1987 / Umeyama 1991).
std::optional<Eigen::Isometry3d> weighted_rigid(const std::vector<Vec3>& p, const std::vector<Vec3>& q,
                                                const std::vector<double>& w) {
  double total = 0;
  Vec3 mp = Vec3::Zero(), mq = Vec3::Zero();
  for (size_t i = 0; i < p.size(); ++i) total += w[i], mp += w[i] * p[i], mq += w[i] * q[i];
  if (!(total > 0)) return std::nullopt;
  mp /= total;
  mq /= total;
  Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
  for (size_t i = 0; i < p.size(); ++i)
    if (w[i] > 0) H.noalias() += w[i] * (p[i] - mp) * (q[i] - mq).transpose();
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d S = Eigen::Matrix3d::Identity();
  if ((svd.matrixV() * svd.matrixU().transpose()).determinant() < 0) S(2, 2) = -1;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = svd.matrixV() * S * svd.matrixU().transpose();
  T.translation() = mq - T.linear() * mp;
  if (!T.matrix().allFinite()) return std::nullopt;
  return T;
}

struct GncResult {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  int iterations = 0;
  bool ok = false;
};

struct GncOptions {
  double noise_bound2 = 0;  // c^2
  double factor = 1.4;
  long max_iterations = 100;
  double cost_threshold = 1e-6;  // relative to c^2 and the correspondence count
};

// GNC-TLS (Yang 2020, Algorithm 1 with the TLS weight update of its eq. 14).
GncResult gnc_tls(const std::vector<Vec3>& p, const std::vector<Vec3>& q, const GncOptions& o) {
  GncResult r;
  const size_t n = p.size();
  std::vector<double> w(n, 1.0), r2(n);
  double mu = 0, previous_cost = std::numeric_limits<double>::infinity();
  const double tolerance = o.cost_threshold * o.noise_bound2 * static_cast<double>(std::max<size_t>(n, 1));
  for (long it = 0; it < o.max_iterations; ++it) {
    const auto T = weighted_rigid(p, q, w);
    if (!T) return r;  // every weight is zero
    r.T = *T;
    r.ok = true;
    r.iterations = static_cast<int>(it + 1);
    for (size_t i = 0; i < n; ++i) r2[i] = (r.T * p[i] - q[i]).squaredNorm();
    if (it == 0) {
      const double max_r2 = *std::max_element(r2.begin(), r2.end());
      mu = 1.0 / (2.0 * max_r2 / o.noise_bound2 - 1.0);
      if (mu <= 0) break;  // every residual within the bound: the least-squares fit is the answer
    }
    const double upper = (mu + 1) / mu * o.noise_bound2, lower = mu / (mu + 1) * o.noise_bound2;
    double cost = 0;
    bool binary = true;
    for (size_t i = 0; i < n; ++i) {
      if (r2[i] >= upper) {
        w[i] = 0;
      } else if (r2[i] <= lower) {
        w[i] = 1;
      } else {
        w[i] = std::sqrt(o.noise_bound2 * mu * (mu + 1) / r2[i]) - mu;
        binary = false;
      }
      cost += w[i] * r2[i];
    }
    const bool settled = std::abs(cost - previous_cost) < tolerance;
    previous_cost = cost;
    mu *= o.factor;
    if (binary && settled) {
      // the weights are final: solve once more with them
      if (const auto last = weighted_rigid(p, q, w)) r.T = *last;
      break;
    }
  }
  return r;
}

class GncTls : public reglab::Aligner {
 public:
  explicit GncTls(const reglab::Params& p) : s_(p) {}

  reglab::AlignResult align(const reglab::FeatureSet& source, const reglab::FeatureSet& target) const override {
    reglab::AlignResult r;
    if (source.descriptors->dim() != target.descriptors->dim()) {
      throw reglab::InputError("gnc_tls: source and target descriptors differ in size (" +
                               std::to_string(source.descriptors->dim()) + " vs " +
                               std::to_string(target.descriptors->dim()) + ")",
                               "describe both frames with the same descriptor");
    }
    const int nthreads = reglab::support::threads(s_.threads);
    const long min_inliers = s_.min_inliers;
    const double bound = reglab::support::length_m(s_.noise_bound, "noise_bound", *source.frame, "gnc_tls");
    r.correspondences =
        reglab::support::nearest_feature_pairs(*source.descriptors, *target.descriptors, s_.reciprocity, nthreads,
                                               s_.search);
    const size_t n = r.correspondences.size();
    if (static_cast<long>(n) < min_inliers) {
      r.reason = "only " + std::to_string(n) + " correspondences from feature matching (min_inliers " +
                 std::to_string(min_inliers) + ")";
      return r;
    }
    std::vector<Vec3> p(n), q(n);
    for (size_t i = 0; i < n; ++i) {
      p[i] = source.keypoints->positions[static_cast<size_t>(r.correspondences[i].source)].cast<double>();
      q[i] = target.keypoints->positions[static_cast<size_t>(r.correspondences[i].target)].cast<double>();
    }
    std::vector<size_t> kept(n);
    for (size_t i = 0; i < n; ++i) kept[i] = i;
    if (s_.max_clique) {
      const auto clique = gnc_tls::max_consistent_clique(p, q, 2 * bound, s_.max_clique_correspondences,
                                                         s_.max_clique_time_s, nthreads);
      if (!clique.complete) {
        spdlog::warn("gnc_tls: {}", clique.reason);
        r.reason = clique.reason + "; raise the bound, or set max_clique: false to run GNC-TLS on all correspondences";
        return r;
      }
      spdlog::debug("gnc_tls: maximum clique of {} of {} correspondences ({} edges, {} search nodes)",
                    clique.clique.size(), n, clique.edges, clique.nodes);
      if (static_cast<long>(clique.clique.size()) < min_inliers) {
        r.reason = "the largest set of mutually consistent correspondences has " + std::to_string(clique.clique.size()) +
                   " of " + std::to_string(n) + " (min_inliers " + std::to_string(min_inliers) + ")";
        return r;
      }
      kept.assign(clique.clique.begin(), clique.clique.end());
    }
    std::vector<Vec3> kp(kept.size()), kq(kept.size());
    for (size_t i = 0; i < kept.size(); ++i) kp[i] = p[kept[i]], kq[i] = q[kept[i]];
    GncOptions o;
    o.noise_bound2 = bound * bound;
    o.factor = s_.gnc_factor;
    o.max_iterations = s_.max_iterations;
    o.cost_threshold = s_.cost_threshold;
    const GncResult g = gnc_tls(kp, kq, o);
    r.iterations = g.iterations;
    if (!g.ok) {
      r.reason = "GNC-TLS found no pose: every correspondence was weighted out";
      return r;
    }
    r.T_target_source = g.T;
    for (size_t i = 0; i < kept.size(); ++i)
      if ((g.T * kp[i] - kq[i]).norm() <= bound) r.inliers.push_back(r.correspondences[kept[i]]);
    if (static_cast<long>(r.inliers.size()) < min_inliers) {
      r.reason = "only " + std::to_string(r.inliers.size()) + " correspondences lie within noise_bound (" +
                 std::to_string(bound) + " m) of the final pose (min_inliers " + std::to_string(min_inliers) + ")";
    } else {
      r.converged = true;
    }
    return r;
  }

 private:
  Settings s_;
};

}  // namespace

REGLAB_PLUGIN(
    GncTls, "gnc_tls", "1.0.0",
    "Graduated non-convexity with truncated least squares (Yang 2020), optional TEASER++ max-clique pre-filter",
    {reglab::p_length("noise_bound", "2.5res", 1e-5, 10.0,
                      "largest residual of an inlier correspondence (TLS threshold c; TEASER++ noise_bound)"),
     reglab::p_double("gnc_factor", 1.4, 1.0001, 100.0, "mu is multiplied by this every iteration (paper, TEASER++: 1.4)"),
     reglab::p_int("max_iterations", 100, 1, 100000, "GNC iterations at most (TEASER++: 100)"),
     reglab::p_double("cost_threshold", 1e-6, 0.0, 1.0,
                      "stop once the weights are binary and the TLS cost changes by less than this x noise_bound^2 x "
                      "correspondences"),
     reglab::p_bool("reciprocity", true, "keep only mutual nearest neighbours in feature space"),
     reglab::p_enum("feature_search", "brute_force", {"brute_force", "kdtree"},
                    "exact nearest descriptors: core matching's distance kernel (reglab::match), or a FLANN k-d tree "
                    "per direction (Open3D's way; slower on FPFH: see the README)"),
     reglab::p_bool("max_clique", true,
                    "keep only the maximum clique of the pairwise-consistency graph first (TEASER++); over a bound the "
                    "alignment is not converged"),
     reglab::p_int("max_clique_correspondences", 8000, 3, 50000,
                   "more correspondences than this and the max-clique pre-filter gives up (memory n^2/8 bytes)"),
     reglab::p_double("max_clique_time_s", 2.0, 0.001, 3600.0, "time budget of the max-clique pre-filter", "s"),
     reglab::p_int("min_inliers", 5, 3, 1e9, "fewer inliers than this is a failed alignment"),
     reglab::p_int("threads", 0, 0, 1024,
                   "OpenMP threads of the feature search and the graph (0 = this run's share of the thread budget)")})
