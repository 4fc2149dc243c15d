// Fast Global Registration (Zhou, Park, Koltun, ECCV 2016; the method of Open3D's
// registration_fgr_based_on_feature_matching): correspondences are the mutual
// nearest neighbours in feature space (reciprocity test) that pass the tuple test;
// the pose minimises the Geman-McClure objective sum mu r^2 / (mu + r^2) over
// them, by Gauss-Newton steps on the 6-dof pose with line-process weights
// (mu / (mu + r^2))^2, and graduated non-convexity: mu starts at D^2 (D the extent
// of the key points) and is divided by `decrease_factor` every 4 iterations until
// it reaches maximum_correspondence_distance^2.
//
// Unlike Open3D it works in metres (no normalisation to the unit sphere: the
// distance parameter is a length like every other in reglab), draws tuples from a
// seeded std::mt19937_64 (no std::rand), refits the final pose on its inliers
// (closed form) and reports a pose with too few inliers as not converged.
#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdint>

#include "reglab/plugin.hpp"
#include "reglab/support/feature_pairs.hpp"
#include "reglab/support/support.hpp"

#include <spdlog/spdlog.h>

namespace {

using Vec3 = Eigen::Vector3d;

// The parameters, read once (issue 18.4): a misspelt name fails when the plugin is built.
struct Settings {
  reglab::Length distance;  // maximum_correspondence_distance, resolved against the source frame per call
  long iterations;
  double decrease_factor;
  bool reciprocity;
  reglab::support::FeatureSearch search;
  bool tuple_test;
  double tuple_scale;
  long max_tuple_count;
  long min_inliers;
  uint64_t seed;
  long long threads;
  explicit Settings(const reglab::Params& p)
      : distance(p.length("maximum_correspondence_distance")),
        iterations(static_cast<long>(p.integer("iteration_number"))),
        decrease_factor(p.real("decrease_factor")),
        reciprocity(p.boolean("reciprocity")),
        search(p.str("feature_search") == "kdtree" ? reglab::support::FeatureSearch::KdTree
                                                   : reglab::support::FeatureSearch::BruteForce),
        tuple_test(p.boolean("tuple_test")),
        tuple_scale(p.real("tuple_scale")),
        max_tuple_count(static_cast<long>(p.integer("max_tuple_count"))),
        min_inliers(static_cast<long>(p.integer("min_inliers"))),
        seed(static_cast<uint64_t>(p.integer("seed"))),
        threads(p.integer("threads")) {}
};

// Key point pairs as double-precision points, one column per correspondence.
struct PointPairs {
  std::vector<Vec3> p, q;
};

PointPairs point_pairs(const std::vector<reglab::Correspondence>& c, const reglab::Keypoints& source,
                       const reglab::Keypoints& target) {
  PointPairs out;
  out.p.reserve(c.size());
  out.q.reserve(c.size());
  for (const auto& m : c) {
    out.p.push_back(source.positions[static_cast<size_t>(m.source)].cast<double>());
    out.q.push_back(target.positions[static_cast<size_t>(m.target)].cast<double>());
  }
  return out;
}

// The largest distance of a key point from its side's centroid, over both sides:
// Open3D's normalisation scale, so mu starts where it does in Open3D.
double extent(const std::vector<Eigen::Vector3f>& a, const std::vector<Eigen::Vector3f>& b) {
  double d = 0;
  for (const auto* side : {&a, &b}) {
    if (side->empty()) continue;
    Vec3 mean = Vec3::Zero();
    for (const auto& x : *side) mean += x.cast<double>();
    mean /= static_cast<double>(side->size());
    for (const auto& x : *side) d = std::max(d, (x.cast<double>() - mean).norm());
  }
  return d;
}

// One Gauss-Newton step on the Geman-McClure objective at the current pose T:
// left-multiplied update exp([w t]) with residual r = T p - q and Jacobian
// [-[Tp]x | I]. Returns false when the normal equations are singular.
bool gauss_newton_step(const PointPairs& pairs, double mu, Eigen::Isometry3d& T) {
  Eigen::Matrix<double, 6, 6> JtJ = Eigen::Matrix<double, 6, 6>::Zero();
  Eigen::Matrix<double, 6, 1> Jtr = Eigen::Matrix<double, 6, 1>::Zero();
  for (size_t c = 0; c < pairs.p.size(); ++c) {
    const Vec3 x = T * pairs.p[c];
    const Vec3 r = x - pairs.q[c];
    const double l = mu / (mu + r.squaredNorm());
    const double w = l * l;
    Eigen::Matrix<double, 3, 6> J;
    J << 0, x.z(), -x.y(), 1, 0, 0,  //
        -x.z(), 0, x.x(), 0, 1, 0,   //
        x.y(), -x.x(), 0, 0, 0, 1;
    JtJ.noalias() += w * J.transpose() * J;
    Jtr.noalias() += w * J.transpose() * r;
  }
  const Eigen::LDLT<Eigen::Matrix<double, 6, 6>> ldlt(JtJ);
  if (ldlt.info() != Eigen::Success || !(ldlt.rcond() > 1e-12)) return false;
  const Eigen::Matrix<double, 6, 1> d = -ldlt.solve(Jtr);
  if (!d.allFinite()) return false;
  Eigen::Isometry3d step = Eigen::Isometry3d::Identity();
  const Vec3 w = d.head<3>();
  if (w.norm() > 0) step.linear() = Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix();
  step.translation() = d.tail<3>();
  T = step * T;
  return true;
}

// Indices of the distinct correspondences within `distance` under T, in order
// (the tuple test may repeat one; each source key point has one target).
std::vector<size_t> inliers_of(const PointPairs& pairs, const std::vector<reglab::Correspondence>& c,
                               const Eigen::Isometry3d& T, double distance, size_t source_points) {
  std::vector<size_t> in;
  std::vector<char> seen(source_points, 0);
  for (size_t i = 0; i < pairs.p.size(); ++i) {
    if (!((T * pairs.p[i] - pairs.q[i]).norm() <= distance)) continue;
    char& s = seen[static_cast<size_t>(c[i].source)];
    if (!s) in.push_back(i), s = 1;
  }
  return in;
}

class Fgr : public reglab::Aligner {
 public:
  explicit Fgr(const reglab::Params& p) : s_(p) {}

  reglab::AlignResult align(const reglab::FeatureSet& source, const reglab::FeatureSet& target) const override {
    reglab::AlignResult r;
    if (source.descriptors->dim() != target.descriptors->dim()) {
      throw reglab::InputError("fgr: source and target descriptors differ in size (" +
                               std::to_string(source.descriptors->dim()) + " vs " +
                               std::to_string(target.descriptors->dim()) + ")",
                               "describe both frames with the same descriptor");
    }
    const int nthreads = reglab::support::threads(s_.threads);
    const long min_inliers = s_.min_inliers;
    const double distance =
        reglab::support::length_m(s_.distance, "maximum_correspondence_distance", *source.frame, "fgr");

    // Correspondences: reciprocity test, then the tuple test.
    const auto mutual =
        reglab::support::nearest_feature_pairs(*source.descriptors, *target.descriptors, s_.reciprocity, nthreads,
                                               s_.search);
    r.correspondences = mutual;
    std::vector<reglab::Correspondence> used = mutual;
    if (s_.tuple_test)
      used = reglab::support::tuple_test(mutual, source.keypoints->positions, target.keypoints->positions,
                                         s_.tuple_scale, s_.max_tuple_count, s_.seed);
    spdlog::debug("fgr: {} mutual correspondences, {} after the tuple test", mutual.size(), used.size());
    if (static_cast<long>(used.size()) < std::max<long>(min_inliers, 3)) {
      r.reason = "only " + std::to_string(mutual.size()) + " correspondences pass the reciprocity test and " +
                 std::to_string(used.size()) + " the tuple test (need " + std::to_string(std::max<long>(min_inliers, 3)) +
                 ")";
      return r;
    }
    const PointPairs pairs = point_pairs(used, *source.keypoints, *target.keypoints);
    const size_t n_source = source.keypoints->positions.size();

    // Graduated non-convexity over Gauss-Newton steps.
    const double D = extent(source.keypoints->positions, target.keypoints->positions);
    double mu = D * D;
    const double mu_min = distance * distance;
    const double factor = s_.decrease_factor;
    const long iterations = s_.iterations;
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    for (long it = 0; it < iterations; ++it) {
      if (it > 0 && it % 4 == 0 && mu > mu_min) mu = std::max(mu / factor, mu_min);
      if (!gauss_newton_step(pairs, mu, T)) {
        r.reason = "the Gauss-Newton normal equations are singular at iteration " + std::to_string(it) +
                   " (the correspondences do not constrain all six degrees of freedom)";
        return r;
      }
      r.iterations = static_cast<int>(it + 1);
    }
    // Closed-form polish on the inliers, kept while it explains at least as many.
    std::vector<size_t> in = inliers_of(pairs, used, T, distance, n_source);
    if (in.size() >= 3) {
      Eigen::Matrix3Xd a(3, static_cast<long>(in.size())), b(3, static_cast<long>(in.size()));
      for (size_t m = 0; m < in.size(); ++m) a.col(static_cast<long>(m)) = pairs.p[in[m]], b.col(static_cast<long>(m)) = pairs.q[in[m]];
      const Eigen::Isometry3d refit(Eigen::umeyama(a, b, false));
      if (refit.matrix().allFinite()) {
        std::vector<size_t> in2 = inliers_of(pairs, used, refit, distance, n_source);
        if (in2.size() >= in.size()) T = refit, in = std::move(in2);
      }
    }
    if (!T.matrix().allFinite()) {
      r.reason = "the pose is not finite";
      return r;
    }
    r.T_target_source = T;
    for (const size_t i : in) r.inliers.push_back(used[i]);
    if (static_cast<long>(in.size()) < min_inliers) {
      r.reason = "only " + std::to_string(in.size()) + " correspondences lie within maximum_correspondence_distance (" +
                 std::to_string(distance) + " m) of the final pose (min_inliers " + std::to_string(min_inliers) + ")";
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
    Fgr, "fgr", "1.0.0",
    "Fast Global Registration (Zhou 2016, as Open3D registration_fgr_based_on_feature_matching)",
    {reglab::p_length("maximum_correspondence_distance", "2.5res", 1e-5, 10.0,
                      "final scale of graduated non-convexity (mu stops at its square) and the inlier distance"),
     reglab::p_int("iteration_number", 64, 1, 100000, "Gauss-Newton iterations (Open3D: 64)"),
     reglab::p_double("decrease_factor", 1.4, 1.0001, 100.0,
                      "mu is divided by this every 4 iterations (Open3D division_factor: 1.4)"),
     reglab::p_bool("reciprocity", true, "keep only mutual nearest neighbours in feature space"),
     reglab::p_enum("feature_search", "brute_force", {"brute_force", "kdtree"},
                    "exact nearest descriptors: core matching's distance kernel (reglab::match), or a FLANN k-d tree "
                    "per direction (Open3D's way; slower on FPFH: see the README)"),
     reglab::p_bool("tuple_test", true, "keep only correspondence triples whose edge lengths agree (Open3D: true)"),
     reglab::p_double("tuple_scale", 0.95, 0.0, 0.9999, "edge length ratio a tuple must reach (Open3D: 0.95)"),
     reglab::p_int("max_tuple_count", 1000, 1, 1e9, "accepted tuples after which the tuple test stops (Open3D: 1000)"),
     reglab::p_int("min_inliers", 5, 3, 1e9, "fewer inliers than this is a failed alignment"),
     reglab::p_int("seed", 42, 0, 9.2e18, "random seed of the tuple test: the same seed gives the same result"),
     reglab::p_int("threads", 0, 0, 1024, "OpenMP threads of the feature search (0 = this run's share of the thread budget)")})
