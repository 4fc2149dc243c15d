// The ransac aligner's verification step: key-point inliers cannot tell a pose
// from a decoy that more (wrong) correspondences vote for; the frames can.
#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <random>

#include <Eigen/Geometry>

#include "reglab/cloud.hpp"
#include "reglab/metrics.hpp"
#include "reglab/registry.hpp"
#include "reglab/synthetic.hpp"
#include "ransac_draws.hpp"
#include "ransac_score.hpp"
#include "rigid_fit.hpp"
#include "test_support.hpp"

using namespace reglab;

namespace {

struct Setup {
  Frame source, target;
  Keypoints source_keys, target_keys;
  Descriptors source_desc, target_desc;
  Eigen::Isometry3d truth, decoy;
};

// 6 key points matched where the truth puts them, 8 matched where a decoy pose
// (120 degrees about z, 0.7 m away) puts them; one-hot descriptors make each
// match exact (correspondence_randomness 1), so the decoy has 8 key-point
// inliers against the truth's 6. The target frame is the source moved by the truth.
Setup make_setup() {
  Setup s;
  s.truth = make_transform(40, Eigen::Vector3d::UnitZ(), Eigen::Vector3d(1.5, 0, 0));
  s.decoy = make_transform(120, Eigen::Vector3d::UnitZ(), Eigen::Vector3d(0.2, 0.7, 0.1));
  const Cloud::Ptr cloud = make_synthetic_scene({0.02});
  s.source = test::frame_of(cloud, "scene");
  s.target = test::frame_of(transformed(*cloud, s.truth), "scene_moved");
  const size_t n = 14, stride = cloud->size() / n;
  s.source_desc.data = Eigen::MatrixXf::Zero(static_cast<long>(n), static_cast<long>(n));
  for (size_t i = 0; i < n; ++i) {
    const int index = static_cast<int>(i * stride);
    const Eigen::Vector3f p = (*cloud)[static_cast<size_t>(index)].getVector3fMap();
    s.source_keys.indices.push_back(index);
    s.source_keys.positions.push_back(p);
    s.source_keys.scores.push_back(1);
    const Eigen::Isometry3d& T = i < 6 ? s.truth : s.decoy;
    s.target_keys.indices.push_back(index);  // positions are what the aligner uses
    s.target_keys.positions.push_back((T * p.cast<double>()).cast<float>());
    s.target_keys.scores.push_back(1);
    s.source_desc.data(static_cast<long>(i), static_cast<long>(i)) = 1;
  }
  s.source_desc.valid.assign(n, true);
  s.target_desc = s.source_desc;
  return s;
}

AlignResult align(const Setup& s, long long verify, int threads = 1) {
  const Params p = test::registry().require(Kind::Aligner, "ransac").info->params.with(
      {{"verify", std::to_string(verify)},
       {"correspondence_randomness", "1"},
       {"inlier_threshold", "0.01"},
       {"min_inliers", "5"},
       {"threads", std::to_string(threads)}});
  const auto ransac = test::registry().create<Aligner>("ransac", p);
  return ransac->align({&s.source, &s.source_keys, &s.source_desc}, {&s.target, &s.target_keys, &s.target_desc});
}

}  // namespace

TEST_CASE("ransac without verification follows the key-point majority (the decoy)", "[ransac]") {
  const Setup s = make_setup();
  const AlignResult r = align(s, 0);
  REQUIRE(r.converged);
  // the decoy's 8 exact matches beat the truth's 6: this is what verification is for
  CHECK(rotation_error_deg(r.T_target_source, s.decoy) < 1e-3);
  CHECK(translation_error_m(r.T_target_source, s.decoy) < 1e-4);
  CHECK(r.inliers.size() == 8);
}

TEST_CASE("ransac's dense verification picks the pose the frames agree on", "[ransac]") {
  const Setup s = make_setup();
  for (const int threads : {1, 2}) {
    INFO("threads " << threads);
    const AlignResult r = align(s, 8, threads);
    REQUIRE(r.converged);
    // exact correspondences: the refit is exact up to single precision (1e-3 deg, 0.1 mm)
    CHECK(rotation_error_deg(r.T_target_source, s.truth) < 1e-3);
    CHECK(translation_error_m(r.T_target_source, s.truth) < 1e-4);
    CHECK(r.inliers.size() == 6);
  }
}

// The scoring loop (ransac_score.hpp) lays the positions out one coordinate per
// array so it vectorises; its residuals must be Eigen's (R s + t - d).squaredNorm()
// to the bit, or the hypotheses' scores and their tie-breaks would change.
TEST_CASE("ransac's scoring residuals equal Eigen's squaredNorm to the bit", "[ransac]") {
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-3.0f, 3.0f);
  const long n = 20000;
  Eigen::Matrix3Xf src(3, n), dst(3, n);
  for (long c = 0; c < n; ++c)
    for (int a = 0; a < 3; ++a) src(a, c) = u(rng), dst(a, c) = u(rng);
  const ransac::Residuals residuals(src, dst);
  std::vector<float> d2;
  long differ = 0;
  for (int trial = 0; trial < 10; ++trial) {
    const Eigen::Matrix3f R =
        Eigen::AngleAxisf(u(rng), Eigen::Vector3f(u(rng), u(rng), u(rng)).normalized()).toRotationMatrix();
    const Eigen::Vector3f t(u(rng), u(rng), u(rng));
    residuals.squared(R, t, d2);
    REQUIRE(d2.size() == static_cast<size_t>(n));
    for (long c = 0; c < n; ++c) {
      const float eigen = (R * src.col(c) + t - dst.col(c)).squaredNorm();
      differ += std::memcmp(&eigen, &d2[static_cast<size_t>(c)], sizeof(float)) != 0;
    }
  }
  CHECK(differ == 0);
}

// The score (Residuals::score: residuals formed 8 at a time in registers, never
// stored; an AVX2 copy where the CPU has it) must count and sum exactly as the
// rule applied to squared()'s residuals one by one: a source key point counts
// once, by its first candidate below the threshold, and the sum adds those
// residuals in candidate order. Candidates come in runs of 1-5 per source (knn
// lists); one in 20 lies near its source's image (most groups of 8 hold none or
// one inlier, as on real pairs; a few sources have two); a few positions are NaN;
// n covers a partial last group and tiny n.
TEST_CASE("ransac's score equals the rule on the stored residuals, to the bit, at both widths", "[ransac]") {
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  long inliers = 0;
  for (const long n : {1L, 7L, 8L, 9L, 4099L}) {
    Eigen::Matrix3Xf src(3, n), dst(3, n);
    std::vector<Correspondence> all;
    int source = 0, left = 0;
    for (long c = 0; c < n; ++c) {
      if (left == 0) left = 1 + static_cast<int>(rng() % 5), ++source;
      --left;
      all.push_back({source, static_cast<int>(c), 0.0f});
      for (int a = 0; a < 3; ++a) src(a, c) = u(rng);
      const bool near = rng() % 20 == 0 || n < 10;
      for (int a = 0; a < 3; ++a) dst(a, c) = near ? src(a, c) + 0.03f * u(rng) : u(rng);
      if (rng() % 97 == 0) src(static_cast<long>(rng() % 3), c) = std::numeric_limits<float>::quiet_NaN();
    }
    const ransac::Residuals residuals(src, dst);
    for (int trial = 0; trial < 20; ++trial) {
      const Eigen::Matrix3f R =
          trial == 0 ? Eigen::Matrix3f::Identity()
                     : Eigen::AngleAxisf(0.01f * u(rng), Eigen::Vector3f(u(rng), u(rng), 1).normalized()).toRotationMatrix();
      const Eigen::Vector3f t = trial == 0 ? Eigen::Vector3f::Zero() : Eigen::Vector3f(0.01f * u(rng), 0, 0);
      const float thr2 = 0.05f * 0.05f;
      std::vector<float> d2;
      residuals.squared(R, t, d2);
      long want = 0;
      double want_err = 0;
      int last = -1;
      for (size_t c = 0; c < all.size(); ++c)
        if (d2[c] < thr2 && all[c].source != last) ++want, want_err += d2[c], last = all[c].source;
      inliers += want;
      INFO("n " << n << " trial " << trial);
      for (const bool wide : {true, false}) {
        long count = -1;
        double err = -1;
        if (wide)
          residuals.score(R, t, all, thr2, count, err);
        else
          residuals.score_baseline(R, t, all, thr2, count, err);
        INFO((wide ? "the CPU's kernel" : "the baseline kernel"));
        CHECK(count == want);
        CHECK(std::memcmp(&err, &want_err, sizeof err) == 0);
      }
    }
  }
  CHECK(inliers > 2000);  // the cases have inliers to count
}

// Each iteration draws from its own generator; FirstDraws must give
// std::mt19937_64's numbers to the bit, also past its hand-over to the full engine
// (output 156) and through the distributions ransac uses.
TEST_CASE("ransac's per-iteration generator gives std::mt19937_64's numbers", "[ransac]") {
  for (const std::uint64_t seed : {0ull, 1ull, 42ull, 42ull * 0x9E3779B97F4A7C15ull + 9215ull, ~0ull}) {
    std::mt19937_64 reference(seed);
    ransac::FirstDraws draws(seed);
    int differ = 0;
    for (int i = 0; i < 400; ++i) differ += reference() != draws();
    INFO("seed " << seed);
    CHECK(differ == 0);
  }
  int differ = 0;
  for (std::uint64_t it = 0; it < 2000; ++it) {
    std::mt19937_64 reference(it * 7919);
    ransac::FirstDraws draws(it * 7919);
    const size_t n = 1 + it % 5000;  // pick among n candidates, then among k of a list
    std::uniform_int_distribution<size_t> a(0, n - 1), b(0, it % 7);
    for (int m = 0; m < 12; ++m) differ += a(reference) != a(draws), differ += b(reference) != b(draws);
  }
  CHECK(differ == 0);
}

// ransac seeds four iterations' generators side by side (seed_together): each
// must still give std::mt19937_64's numbers, before and past the words seeded
// together, for any count of outputs seeded, 156 (every word the seeding alone
// decides) included.
TEST_CASE("generators seeded together give std::mt19937_64's numbers", "[ransac]") {
  int differ = 0;
  for (const std::size_t outputs : {std::size_t{0}, std::size_t{1}, std::size_t{6}, std::size_t{155}, std::size_t{156},
                                    std::size_t{400}}) {
    const std::uint64_t base = outputs * 0x9E3779B97F4A7C15ull + 42;
    std::array<ransac::FirstDraws, 4> together = {ransac::FirstDraws(base), ransac::FirstDraws(base + 1),
                                                  ransac::FirstDraws(base + 2), ransac::FirstDraws(base + 3)};
    ransac::FirstDraws::seed_together<4>({&together[0], &together[1], &together[2], &together[3]}, outputs);
    for (std::uint64_t j = 0; j < 4; ++j) {
      std::mt19937_64 reference(base + j);
      for (int i = 0; i < 400; ++i) differ += reference() != together[j]();
    }
  }
  CHECK(differ == 0);
}

// A sample lives on the stack (at most 10 columns); the fitted transform must be
// the one Eigen::umeyama gives on heap matrices, to the bit.
TEST_CASE("ransac's stack-sized sample fits the same transform as a dynamic one", "[ransac]") {
  std::mt19937 g(11);
  std::uniform_real_distribution<double> u(-3, 3);
  using Stack = Eigen::Matrix<double, 3, Eigen::Dynamic, 0, 3, 10>;
  int differ = 0;
  for (int trial = 0; trial < 5000; ++trial) {
    const int s = 3 + trial % 8;
    Eigen::Matrix3Xd a(3, s), b(3, s);
    for (int m = 0; m < s; ++m)
      for (int r = 0; r < 3; ++r) a(r, m) = u(g), b(r, m) = u(g);
    const Stack sa = a, sb = b;
    const Eigen::Matrix4d heap = Eigen::umeyama(a, b, false), stack = Eigen::umeyama(sa, sb, false);
    differ += std::memcmp(heap.data(), stack.data(), sizeof(double) * 16) != 0;
  }
  CHECK(differ == 0);
}

// rigid_fit.hpp (Horn's closed form with QCP's eigenvalue) against Eigen::umeyama
// (SVD) on samples of 3 to 10 points: the same least-squares optimum. Stated
// tolerances: the summed squared residuals equal to 1e-12 of the points' scale
// (both are the optimum to rounding), the motions' entries within 1e-9 except on
// nearly collinear samples (a rotation about their line barely changes the
// residual), counted; exact motions recovered to 1e-9 (Umeyama: 3e-13; the
// adjugate's eigenvector loses digits on ill-conditioned samples, far below the
// float a hypothesis is kept in); collinear samples (the largest eigenvalue
// double) refused, for the caller's Umeyama.
TEST_CASE("ransac's closed-form sample fit is Umeyama's least-squares optimum", "[ransac]") {
  std::mt19937 g(13);
  std::uniform_real_distribution<double> u(-1, 1);
  std::normal_distribution<double> noise(0, 0.01);
  using Stack = Eigen::Matrix<double, 3, Eigen::Dynamic, 0, 3, 10>;
  const auto residual = [](const Eigen::Matrix4d& T, const Stack& a, const Stack& b) {
    double r = 0;
    for (long i = 0; i < a.cols(); ++i)
      r += (T.topLeftCorner<3, 3>() * a.col(i) + T.topRightCorner<3, 1>() - b.col(i)).squaredNorm();
    return r;
  };
  int far = 0, refused = 0;
  double worst_residual = 0, worst_exact = 0, worst_exact_umeyama = 0;
  constexpr int kTrials = 30000;
  for (int trial = 0; trial < kTrials; ++trial) {
    const int s = 3 + trial % 8;
    Stack a(3, s), b(3, s);
    const Eigen::Matrix3d R =
        Eigen::AngleAxisd(3.1 * u(g), Eigen::Vector3d(u(g), u(g), u(g)).normalized()).toRotationMatrix();
    const Eigen::Vector3d t(u(g), u(g), u(g));
    const int kind = trial % 3;  // 0 exact, 1 noisy, 2 unrelated points (a wrong sample)
    for (int m = 0; m < s; ++m) {
      a.col(m) = 0.3 * Eigen::Vector3d(u(g), u(g), u(g));
      b.col(m) = kind == 2 ? Eigen::Vector3d(u(g), u(g), u(g))
                           : Eigen::Vector3d(R * a.col(m) + t + (kind == 1 ? 1.0 : 0.0) * Eigen::Vector3d(noise(g), noise(g), noise(g)));
    }
    Eigen::Matrix4d T;
    if (!ransac::fit_rigid(a, b, T)) {
      ++refused;
      continue;
    }
    REQUIRE(T.allFinite());
    CHECK((T.topLeftCorner<3, 3>().transpose() * T.topLeftCorner<3, 3>() - Eigen::Matrix3d::Identity()).norm() < 1e-12);
    CHECK(T.topLeftCorner<3, 3>().determinant() > 0);
    const Eigen::Matrix4d U = Eigen::umeyama(a, b, false);
    const double scale = (a.squaredNorm() + b.squaredNorm());
    worst_residual = std::max(worst_residual, std::abs(residual(T, a, b) - residual(U, a, b)) / scale);
    far += (T - U).cwiseAbs().maxCoeff() > 1e-9;
    if (kind == 0) {
      Eigen::Matrix4d truth = Eigen::Matrix4d::Identity();
      truth.topLeftCorner<3, 3>() = R;
      truth.topRightCorner<3, 1>() = t;
      worst_exact = std::max(worst_exact, (T - truth).cwiseAbs().maxCoeff());
      worst_exact_umeyama = std::max(worst_exact_umeyama, (U - truth).cwiseAbs().maxCoeff());
    }
  }
  INFO(far << " of " << kTrials << " motions differ by more than 1e-9; exact motions recovered to " << worst_exact
            << " (Umeyama: " << worst_exact_umeyama << ")");
  CHECK(refused == 0);
  CHECK(worst_residual < 1e-12);
  CHECK(worst_exact < 1e-9);
  CHECK(far < kTrials / 500);
  // collinear: refused (Umeyama decides the free rotation about the line)
  Stack a(3, 3), b(3, 3);
  a << 0, 1, 2, 0, 0, 0, 0, 0, 0;
  b << 1, 1, 1, 0, 1, 2, 0, 0, 0;
  Eigen::Matrix4d T;
  CHECK_FALSE(ransac::fit_rigid(a, b, T));
}
