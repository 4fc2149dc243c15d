// GNC-TLS: 95 % outlier correspondences with the max-clique pre-filter, the
// pre-filter's bounds (it gives up with its reason, quickly), partial-overlap
// views from FPFH, determinism, bad parameters.
#include <chrono>

#include "aligner_cases.hpp"
#include "reglab/engine/pipeline.hpp"

using namespace reglab;

namespace {

// p in a cube of side `side`, q another independent point of it: every pair is an
// outlier, and with a tolerance near the cube's size the consistency graph is
// dense and random (its maximum clique is hard to prove).
test::SyntheticCase random_pairs(size_t n, uint64_t seed) {
  test::SyntheticCase c = test::synthetic_case(8, 0.0, 0.0, seed);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> u(0, 0.3f);
  for (auto* side : {&c.source, &c.target}) {
    side->keys = Keypoints{};
    for (size_t i = 0; i < n; ++i) {
      side->keys.indices.push_back(0);
      side->keys.positions.emplace_back(u(rng), u(rng), u(rng) + 1.0f);
      side->keys.scores.push_back(1);
    }
  }
  c.source.desc.data = Eigen::MatrixXf(4, static_cast<long>(n));
  std::uniform_real_distribution<float> code(0, 1);
  for (long i = 0; i < c.source.desc.data.size(); ++i) c.source.desc.data.data()[i] = code(rng);
  c.source.desc.valid.assign(n, true);
  c.target.desc = c.source.desc;
  return c;
}

}  // namespace

TEST_CASE("gnc_tls survives 95 % outlier correspondences", "[gnc_tls]") {
  // 1000 correspondences, 50 of them to the truth with +-3 mm noise, 950 to random
  // points of the room. The maximum clique of the consistency graph is the 50 (and
  // perhaps an outlier that happens to agree within 2 x noise_bound); GNC-TLS on it
  // is the inliers' fit.
  for (const uint64_t seed : {1, 2, 3}) {
    INFO("seed " << seed);
    const test::SyntheticCase c = test::synthetic_case(1000, 0.95, 0.003, seed);
    const AlignResult r = test::aligner("gnc_tls", {{"noise_bound", "0.01"}})->align(c.source.set(), c.target.set());
    INFO("reason: " << r.reason);
    REQUIRE(r.converged);
    CHECK(rotation_error_deg(r.T_target_source, c.truth) < 0.5);
    CHECK(translation_error_m(r.T_target_source, c.truth) < 0.005);
    size_t true_inliers = 0;
    for (const auto& m : r.inliers) true_inliers += c.inlier[static_cast<size_t>(m.source)];
    CHECK(true_inliers >= 45);
    CHECK(r.inliers.size() <= true_inliers + 2);
  }
}

TEST_CASE("gnc_tls without the pre-filter recovers a motion from 50 % outliers", "[gnc_tls]") {
  // GNC alone tolerates about 70-80 % outliers (Yang 2020, fig. 3).
  const test::SyntheticCase half = test::synthetic_case(400, 0.5, 0.003, 5);
  const AlignResult a = test::aligner("gnc_tls", {{"noise_bound", "0.01"}, {"max_clique", "false"}})
                            ->align(half.source.set(), half.target.set());
  INFO("reason: " << a.reason);
  REQUIRE(a.converged);
  CHECK(rotation_error_deg(a.T_target_source, half.truth) < 0.5);
  CHECK(translation_error_m(a.T_target_source, half.truth) < 0.005);
}

TEST_CASE("gnc_tls: the max-clique pre-filter gives up over its correspondence bound, before building the graph",
          "[gnc_tls]") {
  const test::SyntheticCase c = random_pairs(20000, 4);
  const auto start = std::chrono::steady_clock::now();
  const AlignResult r = test::aligner("gnc_tls", {{"max_clique_correspondences", "5000"}, {"noise_bound", "0.01"}})
                            ->align(c.source.set(), c.target.set());
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  INFO("reason: " << r.reason << "; " << s << " s");
  CHECK_FALSE(r.converged);
  CHECK_THAT(r.reason, Catch::Matchers::Contains("20000 correspondences exceed max_clique_correspondences (5000)"));
  CHECK_THAT(r.reason, Catch::Matchers::Contains("max_clique: false"));
  CHECK(r.T_target_source.matrix() == Eigen::Matrix4d::Identity());
  // not a speed measurement: a guard that it did not build a 20000^2 graph
  // (feature matching of 20000 codes is what takes the time)
  CHECK(s < 60);
}

TEST_CASE("gnc_tls: the max-clique pre-filter gives up when its time budget runs out", "[gnc_tls]") {
  // 3000 random pairs with a tolerance of 0.2 m in a 0.3 m cube: a dense random
  // graph whose maximum clique exact branch and bound cannot prove in 0.2 s.
  const test::SyntheticCase c = random_pairs(3000, 5);
  const auto start = std::chrono::steady_clock::now();
  const AlignResult r = test::aligner("gnc_tls", {{"noise_bound", "0.1"}, {"max_clique_time_s", "0.2"}, {"threads", "1"}})
                            ->align(c.source.set(), c.target.set());
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  INFO("reason: " << r.reason << "; " << s << " s");
  CHECK_FALSE(r.converged);
  CHECK_THAT(r.reason, Catch::Matchers::Contains("max_clique_time_s (0.200000 s) ran out"));
  CHECK(s < 30);  // a guard against a run-away search, not a speed measurement
}

TEST_CASE("gnc_tls recovers neighbouring simulated views from FPFH (partial overlap)", "[gnc_tls]") {
  const test::Features target = test::fpfh_features(test::kinect2_pair(24, 1, 0).target);
  for (const int k : {1, 2}) {
    const test::ViewPair& pair = test::kinect2_pair(24, k, 0);
    const test::Features source = test::fpfh_features(pair.source);
    const AlignResult r = test::aligner("gnc_tls")->align(source.set(), target.set());
    const double rre = rotation_error_deg(r.T_target_source, pair.T_target_source);
    const double rte = translation_error_m(r.T_target_source, pair.T_target_source);
    INFO("view " << k << ": " << source.keys.size() << "/" << target.keys.size() << " key points, "
                 << r.correspondences.size() << " mutual pairs, " << r.inliers.size() << " inliers; rotation error "
                 << rre << " deg, translation error " << rte << " m; " << r.reason);
    CHECK(r.converged);
    CHECK(rre < 3.0);
    CHECK(rte < 0.06);
  }
}

TEST_CASE("gnc_tls gives the same result with 1 and 2 threads", "[gnc_tls]") {
  const test::ViewPair& pair = test::kinect2_pair(24, 1, 0);
  const test::Features source = test::fpfh_features(pair.source), target = test::fpfh_features(pair.target);
  const AlignResult a = test::aligner("gnc_tls", {{"threads", "1"}})->align(source.set(), target.set());
  const AlignResult b = test::aligner("gnc_tls", {{"threads", "2"}})->align(source.set(), target.set());
  CHECK(a.T_target_source.matrix() == b.T_target_source.matrix());
  CHECK(a.inliers.size() == b.inliers.size());
}

TEST_CASE("gnc_tls: bad parameters are InputErrors with file:line:column", "[gnc_tls]") {
  const auto& table = test::registry().require(Kind::Aligner, "gnc_tls").info->params;
  CHECK_THROWS_AS(table.with({{"gnc_factor", "1"}}), InputError);
  CHECK_THROWS_AS(table.with({{"max_clique_correspondences", "100000"}}), InputError);
  CHECK_THROWS_AS(table.with({{"max_clique_time_s", "-1"}}), InputError);
  CHECK_THROWS_AS(table.with({{"noise_bound", "0"}}), InputError);
  Registry registry = test::registry();
  try {
    parse_pipeline("reglab: 1\nname: t\naligner:\n  gnc_tls: {noise_bound: 2res, gnc_factor: 0.5}\n", "p.yaml", registry);
    FAIL("no InputError");
  } catch (const InputError& e) {
    CHECK(e.where().file == "p.yaml");
    CHECK(e.where().line == 4);
    CHECK(e.where().column > 0);
    CHECK_THAT(std::string(e.what()), Catch::Matchers::Contains("gnc_factor"));
  }
}
