// The paper's matrix: every detector x descriptor x refiner pipeline of
// pipelines/paper/ recovers known motions (rotation 5 and 40 degrees about a
// tilted axis, combined with translations of 0.5 and 1.5 m) on a generated scene
// pair with independent noise, and on ../shared/data/pcl-pairwise/capture0001.pcd
// moved by the same motions (skipped when absent).
//
// For test speed the pipelines run with a 2 cm voxel grid instead of the files'
// 1 cm; their radii are multiples of the measured resolution, so they scale.
//
// Tolerances (the assertions): rotation error < 1 degree and translation error
// < 2 cm for every combination; wider for the combinations the paper found weak,
// with the reason beside each. None is skipped.
#include "reglab/cloud.hpp"
#include "reglab/metrics.hpp"
#include "reglab/pipeline.hpp"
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

void check(const std::string& label, const PairResult& r, const Eigen::Isometry3d& truth, const Tolerance& tol) {
  const double rre = rotation_error_deg(r.T_target_source, truth), rte = translation_error_m(r.T_target_source, truth);
  INFO(label << ": rotation error " << rre << " deg, translation error " << rte << " m (tolerance " << tol.rre_deg
             << " deg, " << tol.rte_m << " m: " << tol.why << "); key points " << r.source_keypoints << "/"
             << r.target_keypoints << (r.converged ? "" : "; not converged: " + r.reason));
  CHECK(rre < tol.rre_deg);
  CHECK(rte < tol.rte_m);
}

Cloud::Ptr generated_scan(uint64_t seed) { return make_synthetic_scene({0.015, 0.002, seed}); }

// capture0001 thinned once to 1 cm (the pipeline then voxelizes source and moved copy alike)
Cloud::Ptr capture() {
  static const Cloud::Ptr cloud = [] {
    Registry registry = test::registry();
    auto voxel = registry.create<Filter>("voxel_grid", registry.require(Kind::Filter, "voxel_grid").info->params.defaults());
    return std::const_pointer_cast<Cloud>(voxel->apply(test::frame_of(load_cloud(*test::shared_data("pcl-pairwise/capture0001.pcd")))).cloud);
  }();
  return cloud;
}

void run_matrix(const std::string& detector, const std::string& descriptor, const std::string& refiner) {
  const Pipeline pipeline = paper_pipeline(detector + "-" + descriptor + "-" + refiner + ".yaml");
  const Tolerance tol = tolerance_for(detector, descriptor);
  const std::string data = GENERATE(as<std::string>(), "generated", "capture0001");
  if (data == "capture0001" && !test::shared_data("pcl-pairwise/capture0001.pcd"))
    REGLAB_SKIP("../shared/data/pcl-pairwise/capture0001.pcd is absent");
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
