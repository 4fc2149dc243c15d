// Sample consensus with pre-rejection (Buch et al. 2013, as PCL's
// SampleConsensusPrerejective): draw `sample_size` source key points, pair each
// with one of its `correspondence_randomness` nearest target descriptors, reject
// the sample unless its edge lengths agree (similarity_threshold), fit a rigid
// transform and score it by the correspondences it explains.
//
// Unlike PCL it draws from a seeded std::mt19937 per iteration (no std::rand, no
// process-wide state), so the same seed gives the same result whatever the
// thread count, and it stops early once `confidence` is reached.
#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>

#ifdef _OPENMP
#include <omp.h>
#endif

#include "reglab/matching.hpp"
#include "reglab/plugin.hpp"
#include "reglab/support/support.hpp"

namespace {

struct Hypothesis {
  long inliers = -1;
  double error = 0;  // sum of squared residuals of the inliers
  long iteration = -1;
  Eigen::Matrix4f T = Eigen::Matrix4f::Identity();
  bool better_than(const Hypothesis& o) const {
    if (inliers != o.inliers) return inliers > o.inliers;
    if (error != o.error) return error < o.error;
    return iteration < o.iteration;  // deterministic tie-break
  }
};

class Ransac : public reglab::Aligner {
 public:
  explicit Ransac(const reglab::Params& p) : p_(p) {}

  reglab::AlignResult align(const reglab::FeatureSet& source, const reglab::FeatureSet& target) const override {
    reglab::AlignResult r;
    const int s = static_cast<int>(p_.integer("sample_size"));
    const int k = static_cast<int>(p_.integer("correspondence_randomness"));
    const int nthreads = reglab::support::threads(p_.integer("threads"));
    if (source.descriptors->dim() != target.descriptors->dim()) {
      throw reglab::InputError("ransac: source and target descriptors differ in size (" +
                               std::to_string(source.descriptors->dim()) + " vs " +
                               std::to_string(target.descriptors->dim()) + ")",
                               "describe both frames with the same descriptor");
    }
    const double threshold = reglab::support::length_m(p_, "inlier_threshold", *source.frame, "ransac");
    const float thr2 = static_cast<float>(threshold * threshold);

    // Candidate correspondences: for each source key point its k nearest target descriptors.
    const auto knn = reglab::knn_match(*source.descriptors, *target.descriptors, k, nthreads);
    std::vector<int> sources;  // source key points that have candidates
    for (size_t i = 0; i < knn.size(); ++i)
      if (!knn[i].empty()) sources.push_back(static_cast<int>(i));
    for (const auto& list : knn) r.correspondences.insert(r.correspondences.end(), list.begin(), list.end());
    if (static_cast<int>(sources.size()) < s) {
      r.reason = "only " + std::to_string(sources.size()) + " key points have a valid descriptor match (need " +
                 std::to_string(s) + ")";
      return r;
    }
    const auto& P = source.keypoints->positions;
    const auto& Q = target.keypoints->positions;
    const size_t n_corr = r.correspondences.size();
    Eigen::Matrix3Xf src(3, static_cast<long>(n_corr)), dst(3, static_cast<long>(n_corr));
    for (size_t c = 0; c < n_corr; ++c) {
      src.col(static_cast<long>(c)) = P[static_cast<size_t>(r.correspondences[c].source)];
      dst.col(static_cast<long>(c)) = Q[static_cast<size_t>(r.correspondences[c].target)];
    }
    // Score: number of source key points with at least one candidate within the threshold.
    auto score = [&](const Eigen::Matrix4f& T, Hypothesis& h) {
      const Eigen::Matrix3f R = T.topLeftCorner<3, 3>();
      const Eigen::Vector3f t = T.topRightCorner<3, 1>();
      long count = 0;
      double err = 0;
      int last_source = -1;
      for (size_t c = 0; c < n_corr; ++c) {
        const float d2 = (R * src.col(static_cast<long>(c)) + t - dst.col(static_cast<long>(c))).squaredNorm();
        if (d2 < thr2 && r.correspondences[c].source != last_source) {
          ++count;
          err += d2;
          last_source = r.correspondences[c].source;
        }
      }
      h.inliers = count;
      h.error = err;
    };

    const long max_iter = p_.integer("max_iterations");
    const double sim = p_.real("similarity_threshold");
    const double confidence = p_.real("confidence");
    const auto seed = static_cast<uint64_t>(p_.integer("seed"));
    const long batch = 256;
    Hypothesis best;
    long done = 0, needed = max_iter;
    while (done < std::min(max_iter, needed)) {
      const long end = std::min({done + batch, max_iter});
      std::vector<Hypothesis> local(static_cast<size_t>(nthreads));
#pragma omp parallel for num_threads(nthreads) schedule(static)
      for (long it = done; it < end; ++it) {
        // per-iteration generator: results do not depend on the thread count
        std::mt19937_64 rng(seed * 0x9E3779B97F4A7C15ull + static_cast<uint64_t>(it));
        Eigen::Matrix3Xd a(3, s), b(3, s);
        std::vector<int> picked;
        std::uniform_int_distribution<size_t> pick(0, sources.size() - 1);
        int guard = 0;
        while (static_cast<int>(picked.size()) < s && guard++ < 100 * s) {
          const int i = sources[pick(rng)];
          if (std::find(picked.begin(), picked.end(), i) == picked.end()) picked.push_back(i);
        }
        if (static_cast<int>(picked.size()) < s) continue;
        for (int m = 0; m < s; ++m) {
          const auto& list = knn[static_cast<size_t>(picked[static_cast<size_t>(m)])];
          std::uniform_int_distribution<size_t> choose(0, list.size() - 1);
          const auto& c = list[choose(rng)];
          a.col(m) = P[static_cast<size_t>(c.source)].cast<double>();
          b.col(m) = Q[static_cast<size_t>(c.target)].cast<double>();
        }
        // pre-rejection: a rigid motion preserves edge lengths
        bool ok = true;
        for (int m = 0; m < s && ok; ++m) {
          const int n = (m + 1) % s;
          const double la = (a.col(m) - a.col(n)).norm(), lb = (b.col(m) - b.col(n)).norm();
          const double lo = std::min(la, lb), hi = std::max(la, lb);
          if (hi <= 0 || lo / hi < sim || la < 2 * threshold) ok = false;
        }
        if (!ok) continue;
        Hypothesis h;
        h.T = Eigen::umeyama(a, b, false).cast<float>();
        if (!h.T.allFinite()) continue;
        score(h.T, h);
        h.iteration = it;
#ifdef _OPENMP
        auto& mine = local[static_cast<size_t>(omp_get_thread_num())];
#else
        auto& mine = local[0];
#endif
        if (h.better_than(mine)) mine = h;
      }
      for (const auto& h : local)
        if (h.better_than(best)) best = h;
      done = end;
      if (confidence < 1.0 && best.inliers > 0) {
        const double w = std::min(1.0, static_cast<double>(best.inliers) / static_cast<double>(n_corr));
        const double p_good = std::pow(w, s);
        if (p_good >= 1.0) {
          needed = done;
        } else if (p_good > 0) {
          needed = static_cast<long>(std::ceil(std::log(1.0 - confidence) / std::log(1.0 - p_good)));
        }
      }
    }
    r.iterations = static_cast<int>(done);
    if (best.inliers < 0) {
      r.reason = "no sample passed the pre-rejection test in " + std::to_string(done) +
                 " iterations (similarity_threshold " + std::to_string(sim) + ")";
      return r;
    }
    // The inliers of T: for each source key point its one candidate with the
    // smallest residual under T, when within the threshold. One per key point, as
    // the score counts them: a second candidate that happens to land within the
    // threshold (a neighbour of the true match) is a wrong pair and would bias the
    // refit (on a frame registered onto itself, by 0.15 mm and 0.005 deg).
    auto inliers_of = [&](const Eigen::Matrix4f& T) {
      const Eigen::Matrix3f R = T.topLeftCorner<3, 3>();
      const Eigen::Vector3f t = T.topRightCorner<3, 1>();
      std::vector<long> in;
      float best_d2 = 0;
      for (size_t c = 0; c < n_corr; ++c) {
        const float d2 = (R * src.col(static_cast<long>(c)) + t - dst.col(static_cast<long>(c))).squaredNorm();
        if (!(d2 < thr2)) continue;
        // candidates of one source key point are consecutive (knn lists in order)
        if (!in.empty() && r.correspondences[static_cast<size_t>(in.back())].source == r.correspondences[c].source) {
          if (d2 < best_d2) in.back() = static_cast<long>(c), best_d2 = d2;
          continue;
        }
        in.push_back(static_cast<long>(c));
        best_d2 = d2;
      }
      return in;
    };
    // Refit on all inliers, keep the refit while it explains at least as much.
    for (int round = 0; round < 3; ++round) {
      const std::vector<long> in = inliers_of(best.T);
      if (static_cast<int>(in.size()) < s) break;
      Eigen::Matrix3Xd a(3, static_cast<long>(in.size())), b(3, static_cast<long>(in.size()));
      for (size_t m = 0; m < in.size(); ++m) {
        a.col(static_cast<long>(m)) = src.col(in[m]).cast<double>();
        b.col(static_cast<long>(m)) = dst.col(in[m]).cast<double>();
      }
      Hypothesis h;
      h.T = Eigen::umeyama(a, b, false).cast<float>();
      score(h.T, h);
      h.iteration = best.iteration;
      if (!h.T.allFinite() || h.inliers < best.inliers) break;
      best = h;
    }
    for (long c : inliers_of(best.T)) r.inliers.push_back(r.correspondences[static_cast<size_t>(c)]);
    // the hypothesis is single precision: re-orthonormalise its rotation
    const Eigen::Matrix3d Rd = best.T.topLeftCorner<3, 3>().cast<double>();
    Eigen::JacobiSVD<Eigen::Matrix3d> svd(Rd, Eigen::ComputeFullU | Eigen::ComputeFullV);
    r.T_target_source.linear() = svd.matrixU() * svd.matrixV().transpose();
    r.T_target_source.translation() = best.T.topRightCorner<3, 1>().cast<double>();
    const double fraction = static_cast<double>(best.inliers) / static_cast<double>(sources.size());
    const long min_inliers = p_.integer("min_inliers");
    if (best.inliers < min_inliers) {
      r.reason = "best hypothesis explains only " + std::to_string(best.inliers) + " key points (min_inliers " +
                 std::to_string(min_inliers) + ")";
    } else if (fraction < p_.real("inlier_fraction")) {
      r.reason = "inlier fraction " + std::to_string(fraction) + " is below inlier_fraction " + p_.value_str("inlier_fraction");
    } else {
      r.converged = true;
    }
    return r;
  }

 private:
  reglab::Params p_;
};

}  // namespace

REGLAB_PLUGIN(
    Ransac, "ransac", "1.0.0",
    "Sample consensus initial alignment with pre-rejection (Buch 2013, as PCL SampleConsensusPrerejective)",
    {reglab::p_int("sample_size", 3, 3, 10, "correspondences per hypothesis (PCL nr_samples)"),
     reglab::p_int("correspondence_randomness", 2, 1, 100, "nearest descriptors to choose from per key point (PCL k)"),
     reglab::p_double("similarity_threshold", 0.6, 0.0, 1.0, "edge length ratio a sample must reach (PCL: 0.6)"),
     reglab::p_length("inlier_threshold", "2.5res", 1e-5, 10.0, "distance under which a correspondence is an inlier"),
     reglab::p_double("inlier_fraction", 0.0, 0.0, 1.0, "fraction of matched key points that must be inliers"),
     reglab::p_int("min_inliers", 5, 3, 1e9, "fewer inliers than this is a failed alignment"),
     reglab::p_int("max_iterations", 50000, 1, 1e9,
                   "hypotheses to draw (PCL's default 5000 often misses at Kinect scale; its tutorial uses 50000)"),
     reglab::p_double("confidence", 0.999, 0.0, 1.0, "stop once this probability of an all-inlier sample is reached (1 = never)"),
     reglab::p_int("seed", 42, 0, 9.2e18, "random seed: the same seed gives the same result"),
     reglab::p_int("threads", 0, 0, 1024, "OpenMP threads (0 = this run's share of the thread budget)")})
