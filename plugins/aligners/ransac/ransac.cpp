// Sample consensus with pre-rejection (Buch et al. 2013, as PCL's
// SampleConsensusPrerejective): draw `sample_size` source key points, pair each
// with one of its `correspondence_randomness` nearest target descriptors, reject
// the sample unless its edge lengths agree (similarity_threshold), fit a rigid
// transform and score it by the correspondences it explains.
//
// Unlike PCL it draws from a seeded std::mt19937_64 per iteration (no std::rand,
// no process-wide state; ransac_draws.hpp computes its first numbers without its
// whole state), so the same seed gives the same result whatever the thread
// count, and it stops early once `confidence` is reached.
//
// Verification: counting key-point inliers cannot tell a symmetric scene from
// its 180-degree flip when few key points lie in the overlap (ISS3D on a tabletop
// scene, a 30 % overlap pair): both poses explain about as many correspondences.
// So the `verify` best distinct hypotheses are refit and re-scored on the frames
// themselves (fraction of source points with a target point within
// inlier_threshold, Open3D's fitness), and the best of them wins.
#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <algorithm>
#include <array>
#include <cmath>
#include <numeric>
#include <random>

#ifdef _OPENMP
#include <omp.h>
#endif

#include "reglab/matching.hpp"
#include "reglab/nearest.hpp"
#include "reglab/plugin.hpp"
#include "reglab/support/support.hpp"
#include "ransac_draws.hpp"
#include "ransac_iterations.hpp"
#include "ransac_score.hpp"
#include "rigid_fit.hpp"

#include <spdlog/spdlog.h>

namespace {

// sample_size's upper bound (its parameter range, below), so that a sample fits
// on the stack
constexpr int kMaxSample = 10;
using Sample = Eigen::Matrix<double, 3, Eigen::Dynamic, 0, 3, kMaxSample>;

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

// Two hypotheses are the same pose when they move the key points' centroid by
// less than `tolerance` apart and differ in rotation by less than 2 degrees.
bool same_pose(const Eigen::Matrix4f& a, const Eigen::Matrix4f& b, const Eigen::Vector3f& centroid, float tolerance) {
  const Eigen::Matrix3f dR = a.topLeftCorner<3, 3>().transpose() * b.topLeftCorner<3, 3>();
  const float cos_angle = std::clamp((dR.trace() - 1.0f) / 2.0f, -1.0f, 1.0f);
  const Eigen::Vector3f pa = a.topLeftCorner<3, 3>() * centroid + a.topRightCorner<3, 1>();
  const Eigen::Vector3f pb = b.topLeftCorner<3, 3>() * centroid + b.topRightCorner<3, 1>();
  return cos_angle > std::cos(2.0f * static_cast<float>(EIGEN_PI) / 180.0f) && (pa - pb).norm() < tolerance;
}

// The `capacity` best hypotheses that are distinct poses, best first. Offered in
// iteration order, so the list does not depend on the thread count.
class TopHypotheses {
 public:
  TopHypotheses(size_t capacity, Eigen::Vector3f centroid, float tolerance)
      : capacity_(capacity), centroid_(std::move(centroid)), tolerance_(tolerance) {}
  void offer(const Hypothesis& h) {
    if (h.inliers < 0) return;
    // not better than the worst kept, so than none: it changes nothing, and
    // needs no pose comparison
    if (list_.size() == capacity_ && !h.better_than(list_.back())) return;
    for (auto& kept : list_)
      if (same_pose(kept.T, h.T, centroid_, tolerance_)) {
        if (h.better_than(kept)) kept = h, sort();
        return;
      }
    if (list_.size() < capacity_) {
      list_.push_back(h);
    } else if (h.better_than(list_.back())) {
      list_.back() = h;
    } else {
      return;
    }
    sort();
  }
  const std::vector<Hypothesis>& list() const { return list_; }

 private:
  void sort() {
    std::sort(list_.begin(), list_.end(), [](const Hypothesis& a, const Hypothesis& b) { return a.better_than(b); });
  }
  size_t capacity_;
  Eigen::Vector3f centroid_;
  float tolerance_;
  std::vector<Hypothesis> list_;
};

// The parameters, read once (issue 18.4): a misspelt name fails when the plugin is built.
struct Settings {
  int sample_size;
  int correspondence_randomness;
  double similarity_threshold;
  reglab::Length inlier_threshold;  // resolved against the source frame per call
  double inlier_fraction;
  std::string inlier_fraction_text;  // as the user gave it, for the failure reason
  long min_inliers;
  long max_iterations;
  double confidence;
  size_t verify;
  uint64_t seed;
  long long threads;
  explicit Settings(const reglab::Params& p)
      : sample_size(static_cast<int>(p.integer("sample_size"))),
        correspondence_randomness(static_cast<int>(p.integer("correspondence_randomness"))),
        similarity_threshold(p.real("similarity_threshold")),
        inlier_threshold(p.length("inlier_threshold")),
        inlier_fraction(p.real("inlier_fraction")),
        inlier_fraction_text(p.value_str("inlier_fraction")),
        min_inliers(static_cast<long>(p.integer("min_inliers"))),
        max_iterations(static_cast<long>(p.integer("max_iterations"))),
        confidence(p.real("confidence")),
        verify(static_cast<size_t>(p.integer("verify"))),
        seed(static_cast<uint64_t>(p.integer("seed"))),
        threads(p.integer("threads")) {}
};

// The candidate correspondences of one alignment: for each source key point its
// k nearest target descriptors (in knn order: the candidates of one source key
// point are consecutive), with their key points' positions.
struct Candidates {
  std::vector<std::vector<reglab::Correspondence>> knn;  // per source key point
  std::vector<int> sources;                             // source key points that have candidates
  std::vector<reglab::Correspondence> all;              // the knn lists, concatenated
  Eigen::Matrix3Xf src, dst;                            // column c: the positions of all[c]
  float thr2 = 0;                                       // the inlier threshold, squared

  reglab::ransac::Residuals residuals;                  // the same positions, for the scoring loop

  // Score: number of source key points with at least one candidate within the threshold.
  void score(const Eigen::Matrix4f& T, Hypothesis& h) const {
    residuals.score(T.topLeftCorner<3, 3>(), T.topRightCorner<3, 1>(), all, thr2, h.inliers, h.error);
  }

  // The inliers of T: for each source key point its one candidate with the
  // smallest residual under T, when within the threshold. One per key point, as
  // the score counts them: a second candidate that happens to land within the
  // threshold (a neighbour of the true match) is a wrong pair and would bias the
  // refit (on a frame registered onto itself, by 0.15 mm and 0.005 deg).
  std::vector<long> inliers_of(const Eigen::Matrix4f& T) const {
    const std::vector<float>& d2 = squared(T);
    std::vector<long> in;
    float best_d2 = 0;
    for (size_t c = 0; c < all.size(); ++c) {
      if (!(d2[c] < thr2)) continue;
      // candidates of one source key point are consecutive (knn lists in order)
      if (!in.empty() && all[static_cast<size_t>(in.back())].source == all[c].source) {
        if (d2[c] < best_d2) in.back() = static_cast<long>(c), best_d2 = d2[c];
        continue;
      }
      in.push_back(static_cast<long>(c));
      best_d2 = d2[c];
    }
    return in;
  }

 private:
  // The squared residuals under T, in a buffer of the calling thread's own.
  const std::vector<float>& squared(const Eigen::Matrix4f& T) const {
    thread_local std::vector<float> d2;
    residuals.squared(T.topLeftCorner<3, 3>(), T.topRightCorner<3, 1>(), d2);
    return d2;
  }
};

class Ransac : public reglab::Aligner {
 public:
  explicit Ransac(const reglab::Params& p) : s_(p) {}

  reglab::AlignResult align(const reglab::FeatureSet& source, const reglab::FeatureSet& target) const override {
    reglab::AlignResult r;
    const int nthreads = reglab::support::threads(s_.threads);
    if (source.descriptors->dim() != target.descriptors->dim()) {
      throw reglab::InputError("ransac: source and target descriptors differ in size (" +
                               std::to_string(source.descriptors->dim()) + " vs " +
                               std::to_string(target.descriptors->dim()) + ")",
                               "describe both frames with the same descriptor");
    }
    const double threshold = reglab::support::length_m(s_.inlier_threshold, "inlier_threshold", *source.frame, "ransac");
    const Candidates c = candidates(source, target, threshold, nthreads);
    r.correspondences = c.all;
    if (static_cast<int>(c.sources.size()) < s_.sample_size) {
      r.reason = "only " + std::to_string(c.sources.size()) + " key points have a valid descriptor match (need " +
                 std::to_string(s_.sample_size) + ")";
      return r;
    }
    long done = 0;
    const TopHypotheses top = hypotheses(c, source, target, threshold, nthreads, done);
    r.iterations = static_cast<int>(done);
    if (top.list().empty()) {
      r.reason = "no sample passed the pre-rejection test in " + std::to_string(done) +
                 " iterations (similarity_threshold " + std::to_string(s_.similarity_threshold) + ")";
      return r;
    }
    conclude(c, top, source, target, threshold, nthreads, r);
    return r;
  }

 private:
  // For each source key point its k nearest target descriptors, and the
  // candidates' key point positions.
  Candidates candidates(const reglab::FeatureSet& source, const reglab::FeatureSet& target, double threshold,
                        int nthreads) const {
    Candidates c;
    c.thr2 = static_cast<float>(threshold * threshold);
    c.knn = reglab::knn_match(*source.descriptors, *target.descriptors, s_.correspondence_randomness, nthreads);
    for (size_t i = 0; i < c.knn.size(); ++i)
      if (!c.knn[i].empty()) c.sources.push_back(static_cast<int>(i));
    for (const auto& list : c.knn) c.all.insert(c.all.end(), list.begin(), list.end());
    const auto& P = source.keypoints->positions;
    const auto& Q = target.keypoints->positions;
    const size_t n_corr = c.all.size();
    c.src.resize(3, static_cast<long>(n_corr));
    c.dst.resize(3, static_cast<long>(n_corr));
    for (size_t m = 0; m < n_corr; ++m) {
      c.src.col(static_cast<long>(m)) = P[static_cast<size_t>(c.all[m].source)];
      c.dst.col(static_cast<long>(m)) = Q[static_cast<size_t>(c.all[m].target)];
    }
    c.residuals = reglab::ransac::Residuals(c.src, c.dst);
    return c;
  }

  // The seed of iteration `it`'s generator, its own: the result does not depend
  // on the thread count or on which thread draws it.
  uint64_t seed_of(long it) const { return s_.seed * 0x9E3779B97F4A7C15ull + static_cast<uint64_t>(it); }

  // Hypothesis `it`, drawn from the generator of seed_of(it) (`rng`). inliers < 0 when the
  // sample is rejected. The sample lives on the stack (sample_size is at most
  // kMaxSample): no allocation per iteration.
  Hypothesis draw(const Candidates& c, const reglab::FeatureSet& source, const reglab::FeatureSet& target,
                  double threshold, long it, reglab::ransac::FirstDraws& rng) const {
    const int s = s_.sample_size;
    const auto& P = source.keypoints->positions;
    const auto& Q = target.keypoints->positions;
    Hypothesis h;
    Sample a(3, s), b(3, s);
    std::array<int, kMaxSample> picked{};
    int n_picked = 0;
    std::uniform_int_distribution<size_t> pick(0, c.sources.size() - 1);
    int guard = 0;
    while (n_picked < s && guard++ < 100 * s) {
      const int i = c.sources[pick(rng)];
      if (std::find(picked.begin(), picked.begin() + n_picked, i) == picked.begin() + n_picked) picked[n_picked++] = i;
    }
    if (n_picked < s) return h;
    for (int m = 0; m < s; ++m) {
      const auto& list = c.knn[static_cast<size_t>(picked[static_cast<size_t>(m)])];
      std::uniform_int_distribution<size_t> choose(0, list.size() - 1);
      const auto& pair = list[choose(rng)];
      a.col(m) = P[static_cast<size_t>(pair.source)].cast<double>();
      b.col(m) = Q[static_cast<size_t>(pair.target)].cast<double>();
    }
    // pre-rejection: a rigid motion preserves edge lengths
    for (int m = 0; m < s; ++m) {
      const int n = (m + 1) % s;
      const double la = (a.col(m) - a.col(n)).norm(), lb = (b.col(m) - b.col(n)).norm();
      const double lo = std::min(la, lb), hi = std::max(la, lb);
      if (hi <= 0 || lo / hi < s_.similarity_threshold || la < 2 * threshold) return h;
    }
    Hypothesis fit;
    Eigen::Matrix4d T;  // Horn's closed form; Umeyama's SVD where it is ill-posed (collinear samples)
    fit.T = (reglab::ransac::fit_rigid(a, b, T) ? T : Eigen::umeyama(a, b, false)).cast<float>();
    if (!fit.T.allFinite()) return h;
    c.score(fit.T, fit);
    fit.iteration = it;
    return fit;
  }

  // The hypothesis loop: the `verify` best distinct hypotheses; `done` receives
  // the iterations offered. Iterations are drawn in parallel chunks (256 at
  // first, doubling up to 8192: one parallel region per 256 iterations spent
  // most of a small pair's time in OpenMP barriers on a loaded machine, and no
  // further than the iterations needed so far) and offered in iteration order;
  // the confidence is checked after every iteration offered (PCL's and Open3D's
  // rule; issue 20: it was every 256, 768 draws where learn17 needs 631), so
  // where it stops, and with what, does not depend on the chunks or the thread
  // count. Iterations drawn past the stop are discarded.
  TopHypotheses hypotheses(const Candidates& c, const reglab::FeatureSet& source, const reglab::FeatureSet& target,
                           double threshold, int nthreads, long& done) const {
    const auto& P = source.keypoints->positions;
    const long max_iter = s_.max_iterations;
    const long batch = 256;
    Eigen::Vector3f centroid = Eigen::Vector3f::Zero();
    for (const int i : c.sources) centroid += P[static_cast<size_t>(i)];
    centroid /= static_cast<float>(c.sources.size());
    TopHypotheses top(std::max<size_t>(s_.verify, 1), centroid, static_cast<float>(2 * threshold));
    done = 0;
    long needed = max_iter, chunk = batch;
    std::vector<Hypothesis> drawn;
    while (done < std::min(max_iter, needed)) {
      // not past the iterations needed so far: they only fall as better
      // hypotheses come, so nothing drawn here goes unoffered then
      const long first = done, last = std::min({done + chunk, max_iter, needed});
      // every entry of [first, last) is written by its draw below: the buffer only grows
      if (drawn.size() < static_cast<size_t>(last - first)) drawn.resize(static_cast<size_t>(last - first));
      // kTogether iterations at a time, their generators seeded side by side (for
      // the 2 * sample_size numbers a draw usually takes): one generator's seeding
      // was a third of a small pair's hypothesis loop, a chain of dependent
      // multiplications (issue 20); eight chains keep the multiplier busy where
      // four waited on their latency
      constexpr long kTogether = 8;
      const long groups = (last - first + kTogether - 1) / kTogether;
#pragma omp parallel for num_threads(nthreads) schedule(dynamic, 4)
      for (long g = 0; g < groups; ++g) {
        const long it0 = first + kTogether * g;
        thread_local std::array<reglab::ransac::FirstDraws, kTogether> rng;  // 40 KB: reset, not rebuilt
        std::array<reglab::ransac::FirstDraws*, kTogether> together;
        for (size_t j = 0; j < together.size(); ++j)
          rng[j].reset(seed_of(it0 + static_cast<long>(j))), together[j] = &rng[j];
        reglab::ransac::FirstDraws::seed_together(together, 2 * static_cast<size_t>(s_.sample_size));
        for (long it = it0; it < std::min(last, it0 + kTogether); ++it)
          drawn[static_cast<size_t>(it - first)] = draw(c, source, target, threshold, it, rng[static_cast<size_t>(it - it0)]);
      }
      long best_inliers = top.list().empty() ? 0 : top.list().front().inliers;
      for (; done < last && done < needed; ++done) {
        top.offer(drawn[static_cast<size_t>(done - first)]);
        const long now = top.list().empty() ? 0 : top.list().front().inliers;
        if (now == best_inliers) continue;  // the count needed moves with the best inlier count only
        best_inliers = now;
        const double w = static_cast<double>(best_inliers) / static_cast<double>(c.all.size());
        if (const auto n = reglab::ransac::iterations_needed(w, s_.sample_size, s_.confidence)) needed = *n;
      }
      chunk = std::min(2 * chunk, 32 * batch);
    }
    return top;
  }

  // Refit on all inliers, keep the refit while it explains at least as much.
  Hypothesis refit(const Candidates& c, Hypothesis best) const {
    for (int round = 0; round < 3; ++round) {
      const std::vector<long> in = c.inliers_of(best.T);
      if (static_cast<int>(in.size()) < s_.sample_size) break;
      Eigen::Matrix3Xd a(3, static_cast<long>(in.size())), b(3, static_cast<long>(in.size()));
      for (size_t m = 0; m < in.size(); ++m) {
        a.col(static_cast<long>(m)) = c.src.col(in[m]).cast<double>();
        b.col(static_cast<long>(m)) = c.dst.col(in[m]).cast<double>();
      }
      Hypothesis h;
      h.T = Eigen::umeyama(a, b, false).cast<float>();
      c.score(h.T, h);
      h.iteration = best.iteration;
      if (!h.T.allFinite() || h.inliers < best.inliers) break;
      best = h;
    }
    return best;
  }

  // The final refit (and verification) of the best hypotheses, the pose, its
  // inliers and the verdict.
  void conclude(const Candidates& c, const TopHypotheses& top, const reglab::FeatureSet& source,
                const reglab::FeatureSet& target, double threshold, int nthreads, reglab::AlignResult& r) const {
    const auto refit_one = [&](const Hypothesis& h) { return refit(c, h); };
    Hypothesis best = refit_one(top.list().front());
    if (s_.verify > 1 && top.list().size() > 1)
      best = verified(top.list(), refit_one, source, target, threshold, nthreads);
    for (long m : c.inliers_of(best.T)) r.inliers.push_back(c.all[static_cast<size_t>(m)]);
    // the hypothesis is single precision: re-orthonormalise its rotation
    const Eigen::Matrix3d Rd = best.T.topLeftCorner<3, 3>().cast<double>();
    Eigen::JacobiSVD<Eigen::Matrix3d> svd(Rd, Eigen::ComputeFullU | Eigen::ComputeFullV);
    r.T_target_source.linear() = svd.matrixU() * svd.matrixV().transpose();
    r.T_target_source.translation() = best.T.topRightCorner<3, 1>().cast<double>();
    const double fraction = static_cast<double>(best.inliers) / static_cast<double>(c.sources.size());
    if (best.inliers < s_.min_inliers) {
      r.reason = "best hypothesis explains only " + std::to_string(best.inliers) + " key points (min_inliers " +
                 std::to_string(s_.min_inliers) + ")";
    } else if (fraction < s_.inlier_fraction) {
      r.reason = "inlier fraction " + std::to_string(fraction) + " is below inlier_fraction " + s_.inlier_fraction_text;
    } else {
      r.converged = true;
    }
  }

  // Refits every candidate and keeps the one whose dense fitness (fraction of
  // source points, at most 4000 taken at a fixed stride, with a target point within
  // the inlier threshold) is highest; key-point inliers break ties.
  template <class Refit>
  static Hypothesis verified(const std::vector<Hypothesis>& candidates, Refit refit, const reglab::FeatureSet& source,
                             const reglab::FeatureSet& target, double threshold, int nthreads) {
    std::vector<Eigen::Vector3f> sample;
    const auto& cloud = *source.frame->cloud;
    const size_t finite = reglab::count_finite(cloud);
    const size_t stride = std::max<size_t>(1, finite / 4000);
    size_t k = 0;
    for (const auto& p : cloud)
      if (reglab::is_finite(p) && k++ % stride == 0) sample.push_back(p.getVector3fMap());
    const reglab::NearestNeighbours index(*target.frame->cloud);
    if (sample.empty() || index.size() == 0) return refit(candidates.front());
    // Samples are counted in blocks; a candidate stops once the samples left
    // cannot lift it above the best so far (which it must beat strictly): the
    // same winner and fitness, and a wrong pose is done after a fraction of the
    // samples (issue 20: the 8 verifications were half of a small pair's align).
    constexpr size_t kBlock = 512;
    const size_t n = sample.size();
    Hypothesis best;
    long best_hits = -1;
    std::vector<Eigen::Vector3f> moved;
    for (const auto& c : candidates) {
      if (best_hits == static_cast<long>(n)) {  // every sample explained: no candidate can beat it, none is refit
        spdlog::debug("ransac: the other candidates are not scored: the best explains every sample");
        break;
      }
      const Hypothesis h = refit(c);
      const Eigen::Matrix3f R = h.T.topLeftCorner<3, 3>();
      const Eigen::Vector3f t = h.T.topRightCorner<3, 1>();
      long hits = 0;
      size_t done = 0;
      while (done < n && (best_hits < 0 || hits + static_cast<long>(n - done) > best_hits)) {
        const size_t len = std::min(kBlock, n - done);
        moved.resize(len);
        for (size_t i = 0; i < len; ++i) moved[i] = R * sample[done + i] + t;
        hits += static_cast<long>(index.count_within(moved, static_cast<float>(threshold), nthreads));
        done += len;
      }
      if (done < n) {
        spdlog::debug("ransac: candidate from iteration {}: {} key-point inliers, dense fitness at most {:.3f} (stopped "
                      "after {} of {} samples)",
                      h.iteration, h.inliers, static_cast<double>(hits + static_cast<long>(n - done)) / n, done, n);
        continue;
      }
      spdlog::debug("ransac: candidate from iteration {}: {} key-point inliers, dense fitness {:.3f}", h.iteration,
                    h.inliers, static_cast<double>(hits) / n);
      if (hits > best_hits) best = h, best_hits = hits;  // candidates come best first: ties keep it
    }
    return best;
  }

  Settings s_;
};

}  // namespace

REGLAB_PLUGIN(
    Ransac, "ransac", "1.0.0",
    "Sample consensus initial alignment with pre-rejection (Buch 2013, as PCL SampleConsensusPrerejective)",
    {reglab::p_int("sample_size", 3, 3, kMaxSample, "correspondences per hypothesis (PCL nr_samples)"),
     reglab::p_int("correspondence_randomness", 2, 1, 100, "nearest descriptors to choose from per key point (PCL k)"),
     reglab::p_double("similarity_threshold", 0.6, 0.0, 1.0, "edge length ratio a sample must reach (PCL: 0.6)"),
     reglab::p_length("inlier_threshold", "2.5res", 1e-5, 10.0, "distance under which a correspondence is an inlier"),
     reglab::p_double("inlier_fraction", 0.0, 0.0, 1.0, "fraction of matched key points that must be inliers"),
     reglab::p_int("min_inliers", 5, 3, 1e9, "fewer inliers than this is a failed alignment"),
     reglab::p_int("max_iterations", 50000, 1, 1e9,
                   "hypotheses to draw (PCL's default 5000 often misses at Kinect scale; its tutorial uses 50000)"),
     reglab::p_double("confidence", 0.999, 0.0, 1.0, "stop once this probability of an all-inlier sample is reached (1 = never)"),
     reglab::p_int("verify", 8, 0, 1000,
                   "best distinct hypotheses re-scored on the whole frames (dense fitness); 0 or 1 = key-point "
                   "inliers only, as PCL"),
     reglab::p_int("seed", 42, 0, 9.2e18, "random seed: the same seed gives the same result"),
     reglab::p_int("threads", 0, 0, 1024, "OpenMP threads (0 = this run's share of the thread budget)")})
