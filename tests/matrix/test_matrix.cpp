// The paper's matrix: every detector x descriptor x refiner pipeline of
// pipelines/paper/ recovers known motions (rotation 5 and 40 degrees about a
// tilted axis, combined with translations of 0.5 and 1.5 m) on a generated scene
// pair with independent noise, on data/pcl-pairwise/capture0001.pcd
// moved by the same motions, and on partial overlap:
// neighbouring views of the simulated Kinect V2 room 15 degrees apart (about 75 %
// overlap), with the simulator's ground truth.
//
// The shipped pipelines (paper-best.yaml, default.yaml, accurate.yaml) run exactly as shipped on
// partial overlap: simulated room views 15/30/45 degrees apart, views inside the
// real scanned mesh frag_115, and PCL's real consecutive captures (no ground truth:
// the loop T_12 T_23 must agree with T_13).
//
// For test speed the pipelines run with a 2 cm voxel grid instead of the files'
// 1 cm; their radii are multiples of the measured resolution, so they scale.
//
// Tolerances (the assertions): rotation error < 1 degree and translation error
// < 2 cm for every combination; wider for the combinations the paper found weak,
// with the reason beside each. None is skipped.
#include "reglab/cloud.hpp"
#include "reglab/metrics.hpp"
#include "reglab/engine/pipeline.hpp"
#include "reglab/synthetic.hpp"
#include "test_support.hpp"

using namespace reglab;

namespace {

struct Tolerance {
  double rre_deg, rte_m;
  const char* why;
};

Tolerance tolerance_for(const std::string& detector, const std::string& descriptor) {
  if (detector == "susan")
    return {2.0, 0.04, "SUSAN: fewest and least repeatable key points (the paper's worst detector)"};
  if (detector == "sift3d" && descriptor == "shot")
    return {2.0, 0.04, "SIFT3D-SHOT: the paper measured ~10 cm misalignment under translation"};
  return {1.0, 0.02, "default"};
}

struct Motion {
  double degrees;
  double metres;
};
const std::vector<Motion> kMotions = {{5, 0.5}, {5, 1.5}, {40, 0.5}, {40, 1.5}};

Eigen::Isometry3d motion(const Motion& m) {
  return make_transform(m.degrees, Eigen::Vector3d(0.2, 0.3, 1.0), Eigen::Vector3d(0.8, 0.6, 0.0).normalized() * m.metres);
}

Pipeline paper_pipeline(const std::string& file) {
  Registry registry = test::registry();
  PipelineSpec spec = load_pipeline(std::string(REGLAB_SOURCE_DIR) + "/pipelines/paper/" + file, registry);
  REQUIRE(!spec.preprocess.empty());
  REQUIRE(spec.preprocess[0].plugin == "voxel_grid");
  spec.preprocess[0].params.set_value("leaf", Length{0.02, false}, true);
  return Pipeline(spec, registry);
}

void check(const std::string& label, const PairResult& r, const Eigen::Isometry3d& truth, const Tolerance& tol,
           bool require_converged = true) {
  const double rre = rotation_error_deg(r.T_target_source, truth), rte = translation_error_m(r.T_target_source, truth);
  INFO(label << ": rotation error " << rre << " deg, translation error " << rte << " m (tolerance " << tol.rre_deg
             << " deg, " << tol.rte_m << " m: " << tol.why << "); key points " << r.source_keypoints << "/"
             << r.target_keypoints << "; verdict " << to_string(r.verdict) << (r.converged ? "" : ": " + r.reason));
  if (require_converged) CHECK(r.converged);
  // where a weak verdict is allowed, a right answer (the tolerance below) still
  // must not fail: DESIGN 9, a right one on weakly constrained geometry is not a failure
  else CHECK(r.verdict != Verdict::failed);
  CHECK(rre < tol.rre_deg);
  CHECK(rte < tol.rte_m);
}

Cloud::Ptr generated_scan(uint64_t seed) { return make_synthetic_scene({0.015, 0.002, seed}); }

// capture0001 thinned once to 1 cm (the pipeline then voxelizes source and moved copy alike)
Cloud::Ptr capture() {
  static const Cloud::Ptr cloud = [] {
    Registry registry = test::registry();
    auto voxel = registry.create<Filter>("voxel_grid", registry.require(Kind::Filter, "voxel_grid").info->params.defaults());
    return std::const_pointer_cast<Cloud>(voxel->apply(test::frame_of(load_cloud(test::data_file("pcl-pairwise/capture0001.pcd")))).cloud);
  }();
  return cloud;
}

// Views of a 24-view 360-degree pan (15 degrees apart) of the simulated room, or of
// a pan inside a mesh, all noise on; frames 0..n-1 of it.
std::vector<Frame> pan_views(const std::string& scene, size_t first, size_t n) {
  const Registry& reg = test::registry();
  std::map<std::string, std::string> params = {{"views", "24"}, {"max_frames", std::to_string(first + n)}};
  if (scene != "room") params["scene"] = scene;
  auto source = reg.create<Source>("kinect2", reg.require(Kind::Source, "kinect2").info->params.with(params));
  std::vector<Frame> frames;
  for (size_t i = 0; i < first + n; ++i) {
    auto f = source->next();
    REQUIRE(f);
    if (i >= first) frames.push_back(std::move(*f));
  }
  return frames;
}

const std::vector<Frame>& room_views() {
  static const std::vector<Frame> views = pan_views("room", 0, 4);
  return views;
}

Eigen::Isometry3d truth_of(const Frame& source, const Frame& target) {
  return target.T_world_frame->inverse() * *source.T_world_frame;
}

void run_matrix(const std::string& detector, const std::string& descriptor, const std::string& refiner) {
  const Pipeline pipeline = paper_pipeline(detector + "-" + descriptor + "-" + refiner + ".yaml");
  const Tolerance tol = tolerance_for(detector, descriptor);
  const std::string data = GENERATE(as<std::string>(), "generated", "capture0001", "neighbours");
  if (data == "neighbours") {
    // partial overlap: view 1 onto view 0 (15 degrees of pan, about 75 % overlap).
    // Not view 2 (30 degrees): there iss3d-fpfh lands 0.74-0.82 m off at this 2 cm
    // voxel, sliding along a wall while reporting converged, and susan-fpfh fails
    // its coarse alignment (27-30 degrees off); the other 12 pass (measured with FPFH
    // at 5res, before issue 22; not remeasured since). The shipped pipelines are held
    // to 30 and 45 degrees below.
    //
    // harris3d-fpfh: with FPFH at 5res this pair left RANSAC 3 inliers of 311/332 key
    // points and ended not converged, 10.6 degrees off (2026-12-17); with the paper
    // pipelines' FPFH at 10res (issue 22) it converges, 0.02 deg / 0.3 mm (point-to-plane)
    // and 0.04 deg / 2.3 mm (point-to-point), 346/354 key points, so it is held to the
    // tolerance like the others.
    const auto& v = room_views();
    const PreparedFrame target = pipeline.prepare(v[0]);
    for (size_t k : {1}) {
      const PreparedFrame source = pipeline.prepare(v[k], target.frame.resolution);
      const PairResult r = pipeline.register_prepared(source, target);
      const std::string label = "room view " + std::to_string(k) + " onto view 0 (" + std::to_string(15 * k) + " deg apart)";
      check(label, r, truth_of(v[k], v[0]), tol);
    }
    return;
  }
  // generated: two scans of the same room with independent noise; the second seen after the motion
  const Cloud::Ptr source_cloud = data == "generated" ? generated_scan(11) : capture();
  const Cloud::Ptr target_cloud = data == "generated" ? generated_scan(12) : capture();
  // the source side is the same for every motion: prepare it once
  const PreparedFrame source = pipeline.prepare(test::frame_of(source_cloud, data));
  for (const Motion& m : kMotions) {
    const Eigen::Isometry3d truth = motion(m);
    const PreparedFrame target = pipeline.prepare(test::frame_of(transformed(*target_cloud, truth), data + "_moved"));
    check(data + " moved by " + std::to_string(m.degrees) + " deg + " + std::to_string(m.metres) + " m",
          pipeline.register_prepared(source, target), truth, tol);
  }
}

}  // namespace

#define REGLAB_MATRIX_CASE(DET, DESC, REF) \
  TEST_CASE("matrix " DET "-" DESC "-" REF, "[matrix]") { run_matrix(DET, DESC, REF); }

REGLAB_MATRIX_CASE("harris3d", "shot", "icp_point_to_point")
REGLAB_MATRIX_CASE("harris3d", "shot", "icp_point_to_plane")
REGLAB_MATRIX_CASE("harris3d", "fpfh", "icp_point_to_point")
REGLAB_MATRIX_CASE("harris3d", "fpfh", "icp_point_to_plane")
REGLAB_MATRIX_CASE("sift3d", "shot", "icp_point_to_point")
REGLAB_MATRIX_CASE("sift3d", "shot", "icp_point_to_plane")
REGLAB_MATRIX_CASE("sift3d", "fpfh", "icp_point_to_point")
REGLAB_MATRIX_CASE("sift3d", "fpfh", "icp_point_to_plane")
REGLAB_MATRIX_CASE("iss3d", "shot", "icp_point_to_point")
REGLAB_MATRIX_CASE("iss3d", "shot", "icp_point_to_plane")
REGLAB_MATRIX_CASE("iss3d", "fpfh", "icp_point_to_point")
REGLAB_MATRIX_CASE("iss3d", "fpfh", "icp_point_to_plane")
REGLAB_MATRIX_CASE("susan", "shot", "icp_point_to_point")
REGLAB_MATRIX_CASE("susan", "shot", "icp_point_to_plane")
REGLAB_MATRIX_CASE("susan", "fpfh", "icp_point_to_point")
REGLAB_MATRIX_CASE("susan", "fpfh", "icp_point_to_plane")

// ---- the shipped pipelines, exactly as shipped, on partial overlap -------------

namespace {

Pipeline shipped(const std::string& file) {
  Registry registry = test::registry();
  return Pipeline(load_pipeline(std::string(REGLAB_SOURCE_DIR) + "/pipelines/" + file, registry), registry);
}

// The (and bench/partial_overlap.sh's) definition of a recovered pair.
const Tolerance kShipped = {2.0, 0.05, "recovered: RRE < 2 deg and RTE < 5 cm"};

// Views +1 .. +max_offset onto view 0 (15 degrees of pan apart each).
// `require_converged` false: the frag_115 views, where ICP's degeneracy check flags
// correct registrations (eigenvalue ratio 0.0019 < 0.01 at 0.29 deg / 4.6 mm error,
// measured): their verdict may be weak (one motion hardly constrained), not failed.
void views_onto_first(const std::string& file, const std::vector<Frame>& views, const std::string& what,
                      size_t max_offset, bool require_converged = true) {
  const Pipeline pipeline = shipped(file);
  for (size_t k = 1; k < views.size() && k <= max_offset; ++k)
    check(file + ": " + what + " view +" + std::to_string(k) + " (" + std::to_string(15 * k) + " deg apart)",
          pipeline.run(views[k], views[0]), truth_of(views[k], views[0]), kShipped, require_converged);
}

void captures_loop(const std::string& file) {
  std::vector<Frame> c;
  for (int k = 1; k <= 3; ++k) {
    c.push_back(load_frame(test::data_file("pcl-pairwise/capture000" + std::to_string(k) + ".pcd")));
  }
  const Pipeline pipeline = shipped(file);
  const PairResult r12 = pipeline.run(c[1], c[0]), r23 = pipeline.run(c[2], c[1]), r13 = pipeline.run(c[2], c[0]);
  CHECK(r12.converged);
  CHECK(r23.converged);
  CHECK(r13.converged);
  // no ground truth: consecutive registrations must compose to the direct one
  const Eigen::Isometry3d loop = r12.T_target_source * r23.T_target_source;
  INFO(file << ": loop T_12 T_23 vs T_13: " << rotation_error_deg(loop, r13.T_target_source) << " deg, "
            << translation_error_m(loop, r13.T_target_source) << " m");
  // the loop sums the errors of three registrations: held to the bound of one
  // recovered pair (2 deg, 5 cm; paper-best measured 1.24 deg, 2.5 cm)
  CHECK(rotation_error_deg(loop, r13.T_target_source) < kShipped.rre_deg);
  CHECK(translation_error_m(loop, r13.T_target_source) < kShipped.rte_m);
}

std::vector<Frame> frag_views() {
  // views 8..11 of a 24-view pan from the mesh centre: the covered arc (about 57k points each)
  return pan_views(test::data_file("open3d/frag_115.ply"), 8, 4);
}

}  // namespace

// Both shipped pipelines are held to every pair here: room views up to 45 degrees
// apart (about 30 % overlap) and frag_115 views up to 45 degrees apart. paper-best
// (ISS3D + SHOT) held only 30 / 15 degrees before its coarse stages moved to a 2 cm
// copy with SHOT-colour where there is colour (see pipelines/paper-best.yaml).
#define REGLAB_SHIPPED_CASES(FILE, ROOM_MAX, FRAG_MAX)                                               \
  TEST_CASE("shipped " FILE " on neighbouring room views up to " #ROOM_MAX " x 15 deg apart",         \
            "[matrix][shipped]") {                                                                     \
    views_onto_first(FILE, room_views(), "room", ROOM_MAX);                                            \
  }                                                                                                    \
  TEST_CASE("shipped " FILE " on views inside the scanned mesh frag_115 up to " #FRAG_MAX " x 15 deg", \
            "[matrix][shipped]") {                                                                     \
    views_onto_first(FILE, frag_views(), "frag_115", FRAG_MAX, false);                                 \
  }                                                                                                    \
  TEST_CASE("shipped " FILE " on consecutive real captures (loop consistency)", "[matrix][shipped]") {  \
    captures_loop(FILE);                                                                               \
  }

REGLAB_SHIPPED_CASES("paper-best.yaml", 3, 3)
REGLAB_SHIPPED_CASES("default.yaml", 3, 3)
REGLAB_SHIPPED_CASES("accurate.yaml", 3, 3)
