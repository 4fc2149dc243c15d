// Multi-view reconstruction end to end on a short simulated 360-degree pan, and
// `reglab reconstruct` on bad input (exit 2, one clear message).
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "reglab/cloud.hpp"
#include "reglab/engine/data.hpp"
#include "reglab/metrics.hpp"
#include "reglab/engine/sequence.hpp"
#include "reglab/synthetic.hpp"
#include "reglab/threads.hpp"
#include "test_support.hpp"

using namespace reglab;
using Catch::Matchers::Contains;
namespace fs = std::filesystem;

namespace {
// the default pipeline: paper-best (ISS3D + SHOT) misses pairs 30 degrees or more apart
// (tests/matrix "shipped"), and 22.5-degree steps need every view to register
const std::string kPipeline = std::string(REGLAB_SOURCE_DIR) + "/pipelines/default.yaml";

std::shared_ptr<Source> simulated_pan(Registry& registry, int views) {
  const PluginEntry& e = registry.require(Kind::Source, "kinect2");
  return registry.create<Source>(
      "kinect2", e.info->params.with({{"mode", "simulate"}, {"views", std::to_string(views)}, {"seed", "3"}}, "test"));
}
}  // namespace

TEST_CASE("a 16-view simulated 360-degree pan closes its loop within 2 cm and 1 degree") {
  // every noise term on; 22.5 degrees between views (partial overlap), the default pipeline
  Registry registry = test::registry();
  const Pipeline pipeline(load_pipeline(kPipeline, registry), registry);
  auto source = simulated_pan(registry, 16);
  SequenceOptions o;
  o.loop_max_candidates = 1;  // the oldest overlapping keyframe: enough to close, half the work
  const SequenceResult r = run_sequence(o, *source, pipeline, registry);
  REQUIRE(r.views.size() == 16);
  REQUIRE(r.metrics);
  const TrajectoryMetrics& odo = *r.odometry_metrics;
  const TrajectoryMetrics& m = *r.metrics;
  size_t accepted = 0;
  for (const auto& c : r.loop_candidates) accepted += c.accepted;
  INFO("odometry: ATE " << odo.ate_rmse_m << " m, drift " << odo.final_drift_m << " m, " << odo.final_rotation_drift_deg
                        << " deg; pose graph: ATE " << m.ate_rmse_m << " m, drift " << m.final_drift_m << " m, "
                        << m.final_rotation_drift_deg << " deg; loops accepted " << accepted << " of "
                        << r.loop_candidates.size() << "; failures " << r.failures);
  // At most one view may fail, and a failure must be caught (counted; the sequence
  // goes on from the constant-velocity guess). Measured at ABI 3: none fails, and no
  // odometry edge's degeneracy ratio is below 0.023. An earlier build flagged view 13
  // (a wall-dominated view, ratio 0.008 < 0.01); accepted without the check it slid
  // 28 cm along the wall. The trajectory bounds below are the behaviour that matters.
  CHECK(r.failures <= 1);
  CHECK(accepted >= 1);
  bool closes = false;  // the last view is tied to the first
  for (const auto& e : r.edges) closes |= e.kind == EdgeKind::Loop && e.active && e.target == 0 && e.source == 15;
  CHECK(closes);
  REQUIRE(r.graph);
  CHECK(m.ate_rmse_m < 0.02);
  CHECK(m.final_drift_m < 0.02);
  CHECK(m.final_rotation_drift_deg < 1.0);
  CHECK(m.final_rotation_drift_deg <= odo.final_rotation_drift_deg + 0.05);
  CHECK(m.rpe_rotation_rmse_deg < 1.0);
  // the merged model is a room, not a smear: bounded by the voxel and coloured
  REQUIRE(r.model);
  CHECK(r.model->size() > 50000);
  CHECK(has_colour(*r.model));

  const std::string dir = test::temp_dir("sequence_outputs");
  write_sequence_outputs(r, dir, {"paper-best", "test", ""});
  for (const char* f : {"trajectory.tum", "trajectory.log", "poses.json", "pose_graph.json", "model.ply", "metrics.json",
                        "model_top.png"})
    CHECK(fs::file_size(fs::path(dir) / f) > 0);
  std::ifstream in(fs::path(dir) / "metrics.json");
  const auto j = nlohmann::json::parse(in);
  CHECK(j["views"] == 16);
  CHECK(j["failures"] == r.failures);
  CHECK(j["metrics"]["ate_rmse_m"].get<double>() == Approx(m.ate_rmse_m));
  CHECK(j["metrics"]["cumulative_error_m"].size() == 16);
  // the TUM trajectory reads back as the poses
  std::ifstream tum(fs::path(dir) / "trajectory.tum");
  std::string line;
  std::getline(tum, line);  // header
  int lines = 0;
  while (std::getline(tum, line)) lines += !line.empty();
  CHECK(lines == 16);
}

TEST_CASE("preparing the next view while this one registers changes no result") {
  // 2 threads: with prepare_ahead each of the two concurrent halves gets one
  Registry registry = test::registry();
  const Pipeline pipeline(load_pipeline(kPipeline, registry), registry);
  ThreadBudget budget(2);
  auto run = [&](bool ahead) {
    auto source = simulated_pan(registry, 16);
    SequenceOptions o;
    o.max_frames = 5;
    o.loop_closure = false;
    o.prepare_ahead = ahead;
    return run_sequence(o, *source, pipeline, registry);
  };
  const SequenceResult a = run(false), b = run(true);
  REQUIRE(a.views.size() == 5);
  REQUIRE(b.views.size() == 5);
  for (size_t k = 0; k < 5; ++k) {
    INFO("view " << k);
    CHECK(a.views[k].odometry.matrix() == b.views[k].odometry.matrix());  // bit-identical
    CHECK(a.views[k].fitness == b.views[k].fitness);
    CHECK(a.views[k].points == b.views[k].points);
  }
  CHECK(a.resolution == b.resolution);
  CHECK(a.failures == b.failures);
}

namespace {
// Views first..first+count-1 of a source (the skipped ones are still rendered, so
// each view keeps the noise it has in the whole sequence).
class ViewsOf : public Source {
 public:
  ViewsOf(std::shared_ptr<Source> inner, size_t first, size_t count) : inner_(std::move(inner)), first_(first), count_(count) {}
  std::optional<Frame> next() override {
    for (; skipped_ < first_; ++skipped_) inner_->next();
    if (given_ == count_) return std::nullopt;
    ++given_;
    return inner_->next();
  }
  std::optional<size_t> size() const override { return count_; }

 private:
  std::shared_ptr<Source> inner_;
  size_t first_, count_, skipped_ = 0, given_ = 0;
};
}  // namespace

TEST_CASE("an odometry edge that slides along a wall at an unchanged fitness is caught by the motion check") {
  // The paper's ISS3D + SHOT + point-to-plane on the 36-view room pan, views 6-8:
  // the coarse stages register 8 onto 7 26 cm off along a wall at fitness 0.77,
  // where 7 onto 6 reaches 0.79 (measured), so the fitness recheck (ratio 0.9)
  // does not fire. The result departs from the constant-velocity guess by 26 cm;
  // the refiner from the guess fits as well, and wins.
  Registry registry = test::registry();
  const Pipeline pipeline(
      load_pipeline(std::string(REGLAB_SOURCE_DIR) + "/pipelines/paper/iss3d-shot-icp_point_to_plane.yaml", registry),
      registry);
  const PluginEntry& e = registry.require(Kind::Source, "kinect2");
  auto pan = [&] { return registry.create<Source>("kinect2", e.info->params.with({{"views", "36"}, {"seed", "1"}}, "test")); };
  // Nres as in the whole pan: against view 0's resolution
  const double resolution = pipeline.preprocess(*pan()->next()).resolution;
  auto edge_error = [&](bool motion_check, SequenceResult& r) {
    ViewsOf source(pan(), 6, 3);
    SequenceOptions o;
    o.resolution_m = resolution;
    o.loop_closure = false;
    if (!motion_check) o.recheck_motion_m = o.recheck_motion_deg = 0;
    r = run_sequence(o, source, pipeline, registry);
    REQUIRE(r.views.size() == 3);
    const auto& a = r.views[1];
    const auto& b = r.views[2];
    return translation_error_m(a.odometry.inverse() * b.odometry, a.truth->inverse() * *b.truth);
  };
  SequenceResult without, with;
  const double off_without = edge_error(false, without);
  INFO("edge 7->8: " << off_without << " m off without the motion check (fitness " << without.views[2].fitness << ")");
  const double off_with = edge_error(true, with);
  INFO("with it: " << off_with << " m off; " << with.views[2].reason);
  // Whatever the coarse stages gave, the edge kept is right and nothing failed.
  CHECK(off_with < 0.01);
  CHECK(with.failures == 0);
  // The simulated views differ in their last bits between CPUs (see
  // tests/refiners/test_icp_golden.cpp): on the machines this case was found on
  // the coarse edge is 26 cm off, on an AMD EPYC it is right (0.8 mm). Where it is
  // wrong, the check must catch it; where it is right, the check must keep it.
  // The fallback rules themselves are tested on hand-built results
  // (test_motion_prior.cpp), whatever the machine.
  if (off_without > 0.05) {
    CHECK_FALSE(without.views[2].coarse_fallback);
    CHECK(with.views[2].coarse_fallback);
    CHECK(with.views[2].coarse_vs_guess_m > 0.05);
  } else {
    WARN("the coarse edge 7->8 is right on this machine (" << off_without
                                                          << " m off): the motion check had nothing to catch");
    CHECK(std::abs(off_with - off_without) < 1e-9);
  }
}

TEST_CASE("views of the scanned frag_115 whose geometry leaves one motion weak register, checked by the motion model") {
  // The 36-view orbit of pipelines/sequence/frag115-orbit36.yaml, views 0-5: a floor
  // and one wall fill most of each view, and ICP's degeneracy check flags every
  // registration (eigenvalue ratio 0.002-0.004 < 0.01, measured), though the
  // results are right. The sequence probes them (ICP restarted either side of the
  // result along the weak motion) and, from the third view on, accepts one that
  // stays flagged when it agrees with the constant-velocity guess.
  const std::string mesh = test::data_file("open3d/frag_115.ply");
  Registry registry = test::registry();
  const Pipeline pipeline(
      load_pipeline(std::string(REGLAB_SOURCE_DIR) + "/pipelines/sequence/paper-best.yaml", registry), registry);
  const PluginEntry& e = registry.require(Kind::Source, "kinect2");
  auto orbit = [&] {
    return registry.create<Source>(
        "kinect2", e.info->params.with({{"mode", "simulate"}, {"scene", mesh}, {"trajectory", "pan360"}, {"pan", "orbit"},
                                        {"radius", "2m"}, {"height", "1.6m"}, {"tilt", "-20deg"}, {"views", "36"},
                                        {"seed", "1"}},
                                       "test"));
  };
  auto run = [&](bool weak_geometry_handling) {
    auto source = orbit();
    SequenceOptions o;
    o.max_frames = 6;
    o.loop_closure = false;
    if (!weak_geometry_handling) {
      o.degeneracy_probe.clear();
      o.degenerate_prior_m = 0;
    }
    return run_sequence(o, *source, pipeline, registry);
  };
  const SequenceResult plain = run(false);
  INFO("without the probe and the prior: " << plain.failures << " of 5 registrations failed");
  CHECK(plain.failures >= 3);  // the case is real
  const SequenceResult r = run(true);
  REQUIRE(r.views.size() == 6);
  CHECK(r.failures == 0);
  for (size_t k = 1; k < 6; ++k) {
    const auto& a = r.views[k - 1];
    const auto& b = r.views[k];
    const Eigen::Isometry3d est = a.odometry.inverse() * b.odometry, truth = a.truth->inverse() * *b.truth;
    INFO("edge " << k - 1 << " -> " << k << ": " << translation_error_m(est, truth) << " m, "
                 << rotation_error_deg(est, truth) << " deg; " << (b.degenerate ? "motion model: " : "") << b.reason);
    // what a registered 10-degree step is held to: the pair bounds of tests/matrix, tightened
    CHECK(translation_error_m(est, truth) < 0.01);
    CHECK(rotation_error_deg(est, truth) < 0.5);
  }
  REQUIRE(r.odometry_metrics);
  CHECK(r.odometry_metrics->final_drift_m < 0.03);
}

TEST_CASE("reconstruct: bad input exits 2 with one clear message") {
  const std::string dir = test::temp_dir("reconstruct_bad");
  const std::string pipeline = dir + "/refine.yaml";
  test::write_file(pipeline, "reglab: 1\nrefiner: {icp_point_to_plane: {max_correspondence_distance: 5cm}}\n");
  auto scene = make_synthetic_scene({0.03});
  save_cloud(dir + "/a.pcd", *scene);
  save_cloud(dir + "/b.pcd", *transformed(*scene, make_transform(2, Eigen::Vector3d::UnitZ(), {0.01, 0, 0})));
  auto run = [&](const std::string& data_yaml, std::vector<std::string> extra = {}) {
    const std::string data = dir + "/data.yaml";
    test::write_file(data, data_yaml);
    std::vector<std::string> args = {"reconstruct", pipeline, "--data", data, "-o", dir + "/out"};
    args.insert(args.end(), extra.begin(), extra.end());
    return test::run_cli(args);
  };

  SECTION("one frame") {
    const auto r = run("reglab: 1\ndata:\n  source: {files: {paths: [a.pcd]}}\n");
    CHECK(r.exit_code == 2);
    CHECK_THAT(r.err, Contains("1 frame: reconstruction needs at least 2"));
    CHECK_THAT(r.err, Contains("data.yaml:3"));
  }
  SECTION("the stream stops after one frame") {
    const auto r = run("reglab: 1\ndata:\n  source: {files: {paths: [a.pcd, b.pcd]}}\n", {"--max-frames", "1"});
    CHECK(r.exit_code == 2);
    CHECK_THAT(r.err, Contains("needs at least 2"));
  }
  SECTION("a poses file with another frame count") {
    test::write_file(dir + "/poses.txt", "0 0 0 0 0 0 0 1\n");
    const auto r = run("reglab: 1\ndata:\n  source: {files: {paths: [a.pcd, b.pcd], poses: poses.txt}}\n");
    CHECK(r.exit_code == 2);
    CHECK_THAT(r.err, Contains("poses.txt"));
    CHECK_THAT(r.err, Contains("1 poses for 2"));
  }
  SECTION("a frame without points") {
    Cloud empty;
    Point nan;
    nan.x = nan.y = nan.z = std::numeric_limits<float>::quiet_NaN();
    empty.push_back(nan);
    empty.push_back(nan);
    save_cloud(dir + "/empty.pcd", empty);
    const auto r = run("reglab: 1\ndata:\n  source: {files: {paths: [a.pcd, empty.pcd]}}\n");
    CHECK(r.exit_code == 2);
    CHECK_THAT(r.err, Contains("empty.pcd"));
  }
  SECTION("an unreadable folder") {
    const auto r = run("reglab: 1\ndata:\n  source: {kinect2: {mode: replay, path: no_such_folder}}\n");
    CHECK(r.exit_code == 2);
    CHECK_THAT(r.err, Contains("no_such_folder"));
  }
  SECTION("a bad option value") {
    const auto r = run("reglab: 1\ndata:\n  source: {files: {paths: [a.pcd, b.pcd]}}\n", {"--voxel", "-1cm"});
    CHECK(r.exit_code == 2);
    CHECK_THAT(r.err, Contains("--voxel"));
  }
  CHECK_FALSE(fs::exists(dir + "/out/metrics.json"));
}

TEST_CASE("reconstruct on files without ground truth writes the trajectory and says so once") {
  const std::string dir = test::temp_dir("reconstruct_files");
  const std::string pipeline = dir + "/refine.yaml";
  test::write_file(pipeline, "reglab: 1\nrefiner: {icp_point_to_plane: {max_correspondence_distance: 5cm}}\n");
  auto scene = make_synthetic_scene({0.02});
  // three views 2 degrees and 1 cm apart each
  for (int k = 0; k < 3; ++k)
    save_cloud(dir + "/v" + std::to_string(k) + ".pcd",
               *transformed(*scene, make_transform(2.0 * k, Eigen::Vector3d::UnitZ(), {0.01 * k, 0, 0}).inverse()));
  test::write_file(dir + "/data.yaml", "reglab: 1\ndata:\n  source: {files: {glob: '" + dir + "/v*.pcd'}}\n");
  const auto r = test::run_cli({"reconstruct", pipeline, "--data", dir + "/data.yaml", "-o", dir + "/out",
                                "--no-loop-closure"});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.out, Contains("no ground truth in the source"));
  std::ifstream in(dir + "/out/metrics.json");
  const auto j = nlohmann::json::parse(in);
  CHECK(j["ground_truth"] == false);
  CHECK(j["failures"] == 0);
  // view 2 sits 4 degrees and 2 cm from view 0 (camera motion = the inverse of the cloud's)
  std::ifstream poses(dir + "/out/poses.json");
  const auto p = nlohmann::json::parse(poses);
  const auto& T = p["views"][2]["T_world_frame"];
  CHECK(T[0][3].get<double>() == Approx(0.02).margin(0.003));
  CHECK(T[1][0].get<double>() == Approx(std::sin(4 * M_PI / 180)).margin(0.005));
}
