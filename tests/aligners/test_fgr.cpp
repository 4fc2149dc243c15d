// Fast Global Registration: a known motion from synthetic correspondences with
// outliers and from FPFH on simulated partial-overlap views; determinism; bad
// parameters; too few correspondences.
#include "aligner_cases.hpp"
#include <set>

#include "reglab/engine/data.hpp"
#include "reglab/engine/pipeline.hpp"
#include "reglab/support/feature_pairs.hpp"

using namespace reglab;

TEST_CASE("fgr recovers a known motion from correspondences with 60 % outliers", "[fgr]") {
  // 500 key points, 300 of them matched to a random point of the room, 200 to
  // the truth with +-2 mm noise: the tuple test and Geman-McClure weights leave
  // the outliers out; the pose is the least-squares fit of the inliers.
  const test::SyntheticCase c = test::synthetic_case(500, 0.6, 0.002, 7);
  const AlignResult r =
      test::aligner("fgr", {{"maximum_correspondence_distance", "0.01"}})->align(c.source.set(), c.target.set());
  INFO("reason: " << r.reason);
  REQUIRE(r.converged);
  CHECK(rotation_error_deg(r.T_target_source, c.truth) < 0.2);
  CHECK(translation_error_m(r.T_target_source, c.truth) < 0.003);
  // every inlier found is a true one, and most true ones are found
  size_t true_inliers = 0;
  for (const auto& m : r.inliers) true_inliers += c.inlier[static_cast<size_t>(m.source)];
  CHECK(true_inliers >= r.inliers.size() - 2);  // an outlier may land within 1 cm by chance
  CHECK(true_inliers >= 150);
  CHECK(r.correspondences.size() == 500);
  CHECK(r.iterations == 64);
}

TEST_CASE("fgr recovers neighbouring simulated views from FPFH (partial overlap)", "[fgr]") {
  // views 1 and 2 of a 24-view pan onto view 0: 15 and 30 degrees apart (about 75
  // and 50 % overlap). The aligner's answer is the coarse one: the tolerance is
  // what the refiner's basin (3res, about 6 cm) takes (measured: see the README).
  const test::Features target = test::fpfh_features(test::kinect2_pair(24, 1, 0).target);
  for (const int k : {1, 2}) {
    const test::ViewPair& pair = test::kinect2_pair(24, k, 0);
    const test::Features source = test::fpfh_features(pair.source);
    const AlignResult r = test::aligner("fgr")->align(source.set(), target.set());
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

TEST_CASE("fgr gives the same result with 1 and 2 threads", "[fgr]") {
  const test::ViewPair& pair = test::kinect2_pair(24, 1, 0);
  const test::Features source = test::fpfh_features(pair.source), target = test::fpfh_features(pair.target);
  const AlignResult a = test::aligner("fgr", {{"threads", "1"}})->align(source.set(), target.set());
  const AlignResult b = test::aligner("fgr", {{"threads", "2"}})->align(source.set(), target.set());
  CHECK(a.T_target_source.matrix() == b.T_target_source.matrix());
  CHECK(a.inliers.size() == b.inliers.size());
  CHECK(a.correspondences.size() == b.correspondences.size());
}

TEST_CASE("fgr: bad parameters are InputErrors with file:line:column", "[fgr]") {
  const auto& table = test::registry().require(Kind::Aligner, "fgr").info->params;
  CHECK_THROWS_AS(table.with({{"tuple_scale", "1.5"}}), InputError);
  CHECK_THROWS_AS(table.with({{"decrease_factor", "1"}}), InputError);
  CHECK_THROWS_AS(table.with({{"iteration_number", "0"}}), InputError);
  CHECK_THROWS_AS(table.with({{"maximum_correspondence_distance", "-1res"}}), InputError);
  CHECK_THROWS_AS(table.with({{"tuple_tst", "true"}}), InputError);
  Registry registry = test::registry();
  try {
    parse_pipeline("reglab: 1\nname: t\naligner: {fgr: {tuple_scale: 2}}\n", "p.yaml", registry);
    FAIL("no InputError");
  } catch (const InputError& e) {
    CHECK(e.where().file == "p.yaml");
    CHECK(e.where().line == 3);
    CHECK(e.where().column > 0);
    CHECK_THAT(std::string(e.what()), Catch::Matchers::Contains("tuple_scale"));
  }
}

TEST_CASE("fgr: descriptors of other sizes are an InputError, too few pairs are not converged", "[fgr]") {
  test::SyntheticCase c = test::synthetic_case(40, 0.0, 0.0, 3);
  test::Features other = c.target;
  other.desc.data.conservativeResize(8, Eigen::NoChange);
  CHECK_THROWS_AS(test::aligner("fgr")->align(c.source.set(), other.set()), InputError);
  // 40 exact pairs, but min_inliers 50: not converged with the count
  const AlignResult r = test::aligner("fgr", {{"min_inliers", "50"}, {"maximum_correspondence_distance", "0.01"}})
                            ->align(c.source.set(), c.target.set());
  CHECK_FALSE(r.converged);
  CHECK_THAT(r.reason, Catch::Matchers::Contains("min_inliers"));
  CHECK(r.T_target_source.matrix().allFinite());
}

TEST_CASE("fgr: the k-d tree and the distance-matrix feature searches find the same pairs", "[fgr]") {
  const test::ViewPair& pair = test::kinect2_pair(24, 1, 0);
  const test::Features source = test::fpfh_features(pair.source), target = test::fpfh_features(pair.target);
  using support::FeatureSearch;
  const auto a = support::nearest_feature_pairs(source.desc, target.desc, true, 2, FeatureSearch::KdTree);
  const auto b = support::nearest_feature_pairs(source.desc, target.desc, true, 2, FeatureSearch::BruteForce);
  std::set<std::pair<int, int>> in_a;
  for (const auto& c : a) in_a.insert({c.source, c.target});
  size_t shared = 0;
  for (const auto& c : b) shared += in_a.count({c.source, c.target});
  INFO(a.size() << " and " << b.size() << " mutual pairs, " << shared << " shared");
  REQUIRE(a.size() > 500);
  // both exact: they differ only where two descriptor distances tie within the
  // rounding of |a|^2 + |b|^2 - 2ab against sum (a - b)^2; FPFH on planar patches
  // gives near-identical histograms (measured here: 0.75 % of the pairs differ)
  CHECK(shared >= a.size() - a.size() / 50);
  CHECK(shared >= b.size() - b.size() / 50);
}

TEST_CASE("pipelines/beyond/fgr.yaml and gnc_tls.yaml register neighbouring simulated views", "[fgr][gnc_tls]") {
  const std::string dir = test::temp_dir("beyond_pipelines");
  test::write_file(dir + "/data.yaml",
                   "reglab: 1\ndata:\n  source: {kinect2: {views: 24, seed: 1}}\n  frames: {source: 1, target: 0}\n");
  Registry registry = test::registry();
  const FramePair raw = load_pair(load_data(dir + "/data.yaml", registry), registry);
  REQUIRE(raw.T_target_source);
  for (const std::string name : {"fgr", "gnc_tls"}) {
    const Pipeline pipeline(load_pipeline(std::string(REGLAB_SOURCE_DIR) + "/pipelines/beyond/" + name + ".yaml", registry),
                            registry);
    const PairResult r = pipeline.run(raw.source, raw.target);
    const double rre = rotation_error_deg(r.T_target_source, *raw.T_target_source);
    const double rte = translation_error_m(r.T_target_source, *raw.T_target_source);
    INFO(name << ": rotation error " << rre << " deg, translation error " << rte << " m; " << r.reason);
    CHECK(r.converged);
    // after point-to-plane ICP on the 1 cm cloud (the default pipeline reaches 0.01 deg, 0.1 mm here)
    CHECK(rre < 0.1);
    CHECK(rte < 0.005);
  }
}
