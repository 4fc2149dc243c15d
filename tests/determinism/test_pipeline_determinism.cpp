// Pipeline-wide thread-count determinism (issue 10): the shipped paper-best.yaml
// (ISS3D + SHOT + RANSAC + point-to-plane ICP) and the built-in default pipeline
// (uniform + FPFH on a coarse copy, RANSAC, point-to-plane ICP), exactly as
// shipped (1 cm voxel grid), register a partial-overlap pair (correctly: converged,
// and within 2 deg / 5 cm of the truth where it is known) with a process
// thread budget of 1, 2 and 4, and must give bit-identical answers: T, fitness,
// inlier RMSE, key-point counts, RANSAC inliers, ICP iterations.
//
// Why three budgets: Pipeline::run prepares the two sides concurrently on half
// the budget each, so budget 2 runs both sides at once (one thread each) and
// aligner and refiner on 2 threads; budget 4 also runs every detector,
// descriptor and filter on 2 threads. Budget 1 does everything serially.
//
// Pairs: views 1 -> 0 of the simulated 24-view Kinect V2 pan of the built-in
// room (15 degrees apart, about 75 % overlap), and PCL's real consecutive
// captures capture0002 -> capture0001 (data/pcl-pairwise),
// where PCL's ISS3D used to change its key-point set with the thread count
// (2040 key points with 1 thread, 2041 with 2).
#include <cstring>

#include "reglab/cloud.hpp"
#include "reglab/engine/data.hpp"
#include "reglab/metrics.hpp"
#include "reglab/engine/pipeline.hpp"
#include "reglab/threads.hpp"
#include "test_support.hpp"

using namespace reglab;

namespace {

struct Pair {
  Frame source, target;
  std::optional<Eigen::Isometry3d> truth;  // T_target_source, when the source knows it
};

std::optional<Pair> pair_of(const std::string& data) {
  if (data == "simulated") {
    const std::string dir = test::temp_dir("pipeline_determinism");
    test::write_file(dir + "/data.yaml",
                     "reglab: 1\ndata:\n  source: {kinect2: {views: 24, seed: 3}}\n  frames: {source: 1, target: 0}\n");
    const FramePair p = load_pair(load_data(dir + "/data.yaml", test::registry()), test::registry());
    return Pair{p.source, p.target, p.T_target_source};
  }
  return Pair{load_frame(test::data_file("pcl-pairwise/capture0002.pcd")),
              load_frame(test::data_file("pcl-pairwise/capture0001.pcd")), std::nullopt};
}

Pipeline pipeline_of(const std::string& which) {
  Registry registry = test::registry();
  const PipelineSpec spec = which == "default" ? load_default_pipeline(registry)
                                               : load_pipeline(std::string(REGLAB_SOURCE_DIR) + "/pipelines/" + which, registry);
  return Pipeline(spec, registry);
}

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

void run_case(const std::string& which, const std::string& data) {
  const auto pair = pair_of(data);
  const Pipeline pipeline = pipeline_of(which);
  std::vector<PairResult> results;
  for (int budget : {1, 2, 4}) {
    ThreadBudget scope(budget);
    results.push_back(pipeline.run(pair->source, pair->target));
  }
  const PairResult& a = results[0];
  INFO(which << " on " << data << ", budget 1: " << a.source_keypoints << "/" << a.target_keypoints
             << " key points, fitness " << a.fitness << ", converged " << a.converged << " " << a.reason);
  // a result worth comparing: key points on both sides, a coarse and a fine stage that ran
  REQUIRE(a.source_keypoints > 10);
  REQUIRE(a.target_keypoints > 10);
  REQUIRE(a.align);
  REQUIRE(a.refine);
  REQUIRE(a.refine->iterations > 0);
  CHECK(a.converged);
  if (pair->truth) {
    // the recovered-pair bound of the shipped-pipeline tests (tests/matrix)
    INFO("rotation error " << rotation_error_deg(a.T_target_source, *pair->truth) << " deg, translation error "
                           << translation_error_m(a.T_target_source, *pair->truth) << " m");
    CHECK(rotation_error_deg(a.T_target_source, *pair->truth) < 2.0);
    CHECK(translation_error_m(a.T_target_source, *pair->truth) < 0.05);
  }
  for (size_t k = 1; k < results.size(); ++k) {
    const PairResult& b = results[k];
    INFO("budget " << (k == 1 ? 2 : 4) << ": " << b.source_keypoints << "/" << b.target_keypoints
                   << " key points, fitness " << b.fitness << "\nT(1) =\n"
                   << a.T_target_source.matrix() << "\nT(n) =\n"
                   << b.T_target_source.matrix());
    CHECK(b.source_keypoints == a.source_keypoints);
    CHECK(b.target_keypoints == a.target_keypoints);
    CHECK(b.source.cloud->size() == a.source.cloud->size());
    CHECK(b.target.cloud->size() == a.target.cloud->size());
    CHECK(same_bits(b.source.resolution, a.source.resolution));
    REQUIRE(b.align);
    CHECK(b.align->inliers.size() == a.align->inliers.size());
    CHECK(b.align->iterations == a.align->iterations);
    CHECK(b.align->T_target_source.matrix() == a.align->T_target_source.matrix());
    REQUIRE(b.refine);
    CHECK(b.refine->iterations == a.refine->iterations);
    CHECK(b.refine->rmse_per_iteration == a.refine->rmse_per_iteration);
    CHECK(b.T_target_source.matrix() == a.T_target_source.matrix());  // bit-identical, not close
    CHECK(same_bits(b.fitness, a.fitness));
    CHECK(same_bits(b.inlier_rmse, a.inlier_rmse));
    CHECK(b.converged == a.converged);
  }
}

}  // namespace

TEST_CASE("determinism: paper-best.yaml, thread budget 1, 2, 4, simulated neighbouring views", "[determinism][pipeline]") {
  run_case("paper-best.yaml", "simulated");
}
TEST_CASE("determinism: paper-best.yaml, thread budget 1, 2, 4, capture0002 onto capture0001", "[determinism][pipeline]") {
  run_case("paper-best.yaml", "captures");
}
TEST_CASE("determinism: default pipeline, thread budget 1, 2, 4, simulated neighbouring views", "[determinism][pipeline]") {
  run_case("default", "simulated");
}
TEST_CASE("determinism: default pipeline, thread budget 1, 2, 4, capture0002 onto capture0001", "[determinism][pipeline]") {
  run_case("default", "captures");
}
