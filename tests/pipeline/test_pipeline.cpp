// Pipeline-level behaviour: one resolution per pair, coarse_preprocess (multi-scale),
// the thread budget, the built-in default pipeline, and determinism for any thread
// count on partial-overlap views of the simulated Kinect V2 room.
#include <cmath>
#include <cstring>
#include <future>
#include <map>
#include <tuple>

#include <pcl/common/centroid.h>
#include <pcl/filters/voxel_grid.h>

#include "reglab/cloud.hpp"
#include "reglab/metrics.hpp"
#include "reglab/engine/pipeline.hpp"
#include "reglab/synthetic.hpp"
#include "reglab/threads.hpp"
#include "test_support.hpp"

using namespace reglab;

namespace {

PipelineSpec parse(const std::string& text, Registry& registry) { return parse_pipeline(text, "t.yaml", registry); }

// Two neighbouring views of the simulated room (15 degrees apart, about 75 % overlap),
// with noise, and the ground truth T_target_source from the simulator's poses.
struct ViewPair {
  Frame source, target;
  Eigen::Isometry3d truth;
};
const ViewPair& room_views() {
  static const ViewPair pair = [] {
    const Registry& reg = test::registry();
    auto source = reg.create<Source>("kinect2", reg.require(Kind::Source, "kinect2")
                                                    .info->params.with({{"views", "24"}, {"max_frames", "2"}}));
    ViewPair p;
    p.target = *source->next();
    p.source = *source->next();
    p.truth = p.target.T_world_frame->inverse() * *p.source.T_world_frame;
    return p;
  }();
  return pair;
}

const char* kMultiScale = R"(reglab: 1
preprocess:
  - voxel_grid: {leaf: 2cm}
  - normals: {radius: 3res}
coarse_preprocess:
  - voxel_grid: {leaf: 4cm}
detector:   {iss3d: {salient_radius: 6res, non_max_radius: 4res}}
descriptor: {fpfh: {radius: 5res}}
aligner:    {ransac: {max_iterations: 20000, inlier_threshold: 2.5res, seed: 3}}
refiner:    {icp_point_to_plane: {max_correspondence_distance: 3res, max_iterations: 30}}
)";

}  // namespace

TEST_CASE("thread budget: shares add up to the budget and scopes nest", "[pipeline][threads]") {
  CHECK(budget_share(2, 2, 0) == 1);
  CHECK(budget_share(2, 2, 1) == 1);
  CHECK(budget_share(5, 2, 0) == 3);  // the remainder goes to the first parts
  CHECK(budget_share(5, 2, 1) == 2);
  CHECK(budget_share(1, 2, 1) == 1);  // never 0
  CHECK(budget_share(8, 3, 0) + budget_share(8, 3, 1) + budget_share(8, 3, 2) == 8);
  CHECK(hardware_threads() >= 1);
  set_process_thread_budget(3);
  CHECK(thread_budget() == 3);
  {
    ThreadBudget outer(2);
    CHECK(thread_budget() == 2);
    {
      ThreadBudget inner(1);
      CHECK(thread_budget() == 1);
      // another thread does not see this thread's scope
      CHECK(std::async(std::launch::async, [] { return thread_budget(); }).get() == 3);
    }
    CHECK(thread_budget() == 2);
  }
  CHECK(thread_budget() == 3);
  set_process_thread_budget(0);
  CHECK(thread_budget() == hardware_threads());
}

TEST_CASE("coarse_preprocess is validated and needs coarse stages", "[pipeline][yaml]") {
  Registry registry = test::registry();
  const PipelineSpec spec = parse(kMultiScale, registry);
  REQUIRE(spec.coarse_preprocess.size() == 1);
  CHECK(spec.coarse_preprocess[0].plugin == "voxel_grid");
  CHECK(spec.coarse_preprocess[0].params.length("leaf").value == Approx(0.04));
  try {
    parse("reglab: 1\ncoarse_preprocess:\n  - voxel_grid: {leaf: 2cm}\nrefiner: icp_point_to_plane\n", registry);
    FAIL("accepted coarse_preprocess without coarse stages");
  } catch (const InputError& e) {
    CHECK(e.where().line == 3);
    CHECK_THAT(e.fix(), Catch::Contains("remove `coarse_preprocess`"));
  }
  try {
    parse("reglab: 1\ncoarse_preprocess: {voxel_grid: {leaf: 2cm}}\nrefiner: icp_point_to_plane\n", registry);
    FAIL("accepted a map as coarse_preprocess");
  } catch (const InputError& e) {
    CHECK_THAT(e.message(), Catch::Contains("`coarse_preprocess` must be a list"));
  }
}

TEST_CASE("one resolution per pair and the coarse stages see the coarse cloud", "[pipeline][resolution]") {
  Registry registry = test::registry();
  const Pipeline pipeline(parse(kMultiScale, registry), registry);
  const ViewPair& v = room_views();
  const PairResult r = pipeline.run(v.source, v.target);
  // the dense frames carry one value: the mean of the two measured resolutions
  const double rs = cloud_resolution(pipeline.preprocess(v.source).cloud);
  const double rt = cloud_resolution(pipeline.preprocess(v.target).cloud);
  CHECK(r.source.resolution == r.target.resolution);
  CHECK(r.source.resolution == Approx(0.5 * (rs + rt)).epsilon(1e-9));
  // a 2 cm voxel grid leaves about 1.5-2 cm between neighbours
  CHECK(r.source.resolution > 0.012);
  CHECK(r.source.resolution < 0.022);
  // the key points index the coarse (4 cm) cloud, which is much smaller than the dense one
  const PreparedFrame p = pipeline.prepare(v.source);
  REQUIRE(p.coarse.cloud);
  CHECK(p.coarse.cloud->size() * 2 < p.frame.cloud->size());
  CHECK(p.coarse.resolution > 1.5 * p.frame.resolution);
  for (int i : p.keypoints.indices) REQUIRE(static_cast<size_t>(i) < p.coarse.cloud->size());
  // and the pair is recovered: 15 degrees apart, about 75 % overlap
  INFO("rotation error " << rotation_error_deg(r.T_target_source, v.truth) << " deg, translation error "
                         << translation_error_m(r.T_target_source, v.truth) << " m");
  CHECK(r.converged);
  CHECK(r.verdict == Verdict::ok);
  CHECK(r.reason.empty());
  CHECK(r.weak_motion.empty());
  CHECK(rotation_error_deg(r.T_target_source, v.truth) < 1.0);
  CHECK(translation_error_m(r.T_target_source, v.truth) < 0.02);
}

TEST_CASE("run on frames given up frees their raw clouds once preprocessed, with the same result", "[pipeline]") {
  Registry registry = test::registry();
  const Pipeline pipeline(parse(kMultiScale, registry), registry);
  const ViewPair& v = room_views();
  const PairResult kept = pipeline.run(v.source, v.target);
  // copies whose clouds only these frames hold (the fixture keeps its own)
  Frame source = v.source, target = v.target;
  source.cloud = std::make_shared<const Cloud>(*v.source.cloud);
  target.cloud = std::make_shared<const Cloud>(*v.target.cloud);
  const std::weak_ptr<const Cloud> raw_source = source.cloud, raw_target = target.cloud;
  const PairResult given = pipeline.run(std::move(source), std::move(target));
  CHECK(raw_source.expired());  // freed, not merely no longer pointed at by the frame
  CHECK(raw_target.expired());
  CHECK(given.T_target_source.matrix() == kept.T_target_source.matrix());
  CHECK(given.fitness == kept.fitness);
  CHECK(given.verdict == kept.verdict);
  CHECK(given.source.cloud->size() == kept.source.cloud->size());
  // one frame on both sides is not given up twice (nor raced over)
  Frame same = v.source;
  same.cloud = std::make_shared<const Cloud>(*v.source.cloud);
  const PairResult self = pipeline.run(std::move(same), std::move(same));
  CHECK(same.cloud);
  CHECK(self.verdict != Verdict::failed);
}

TEST_CASE("the pair's verdict: weak on a floor and a wall slid along both, the slide named, and failed when the coarse "
          "alignment fails",
          "[pipeline][verdict]") {
  Registry registry = test::registry();
  const Pipeline refine_only(
      parse("reglab: 1\nrefiner: {icp_point_to_plane: {max_correspondence_distance: 3cm}}\n", registry), registry);
  const Frame src = test::frame_of(test::floor_and_wall(-0.02, 1, false), "corner"),
              tgt = test::frame_of(test::floor_and_wall(0, 2, false), "target");
  const PairResult r = refine_only.run(src, tgt);
  INFO(r.reason);
  REQUIRE(r.refine);
  CHECK(r.verdict == Verdict::weak);
  CHECK_FALSE(r.converged);  // converged means ok
  CHECK(r.weak_motion == r.refine->weakest_motion_words);
  CHECK_THAT(r.weak_motion, Catch::StartsWith("translation along ("));
  CHECK(r.weak_twist == r.refine->weakest_motion);
  CHECK(std::abs(std::abs(r.weak_twist[4]) - 1) < 1e-2);  // the slide along y
  CHECK(r.weak_motions == 1);
  CHECK_THAT(r.reason, Catch::StartsWith("refinement weak: degenerate geometry"));
  // the five constrained motions are right; the slide keeps the start's 2 cm
  CHECK(rotation_error_deg(r.T_target_source, Eigen::Isometry3d::Identity()) < 0.1);
  CHECK(std::abs(r.T_target_source.translation().x()) < 1e-3);
  CHECK(std::abs(r.T_target_source.translation().z()) < 1e-3);

  // coarse stages that cannot align (here: more inliers asked for than there are
  // key points) fail the pair, whatever the refinement says after them
  const Pipeline coarse(parse(R"(reglab: 1
detector:   {uniform: {leaf: 5cm}}
descriptor: {fpfh: {radius: 5cm}}
aligner:    {ransac: {max_iterations: 200, inlier_threshold: 1cm, min_inliers: 100000}}
refiner:    {icp_point_to_plane: {max_correspondence_distance: 3cm}}
)",
                              registry),
                        registry);
  const PairResult f = coarse.run(src, tgt);
  INFO(f.reason);
  REQUIRE(f.align);
  CHECK_FALSE(f.align->converged);
  CHECK(f.verdict == Verdict::failed);
  CHECK_FALSE(f.converged);
  CHECK(f.weak_motion.empty());
  CHECK_THAT(f.reason, Catch::StartsWith("coarse alignment failed"));
}

TEST_CASE("preprocessing measures each distinct cloud once, with the values measuring every step gave",
          "[pipeline][resolution]") {
  // The normals filter does not move points: the resolution measured for its Nres
  // check is handed to it and kept for the frame, not measured twice more. Values
  // and normals must be what each step measuring its own input gives.
  Registry registry = test::registry();
  const Pipeline pipeline(parse(kMultiScale, registry), registry);
  const Frame& raw = room_views().source;
  const PreparedFrame p = pipeline.prepare(raw);
  // by hand: every filter on a frame without a resolution (each measures its input)
  auto filter = [&](const std::string& name, const std::map<std::string, std::string>& v) {
    return registry.create<Filter>(name, registry.require(Kind::Filter, name).info->params.with(v));
  };
  Frame voxel = filter("voxel_grid", {{"leaf", "2cm"}})->apply(raw);
  voxel.resolution = 0;
  Frame dense = filter("normals", {{"radius", "3res"}})->apply(voxel);
  Frame coarse = filter("voxel_grid", {{"leaf", "4cm"}})->apply(Frame(dense));
  REQUIRE(p.frame.cloud->size() == dense.cloud->size());
  CHECK(p.frame.resolution == cloud_resolution(dense.cloud));
  CHECK(p.frame.resolution == cloud_resolution(voxel.cloud));  // the same points
  CHECK(p.coarse.resolution == cloud_resolution(coarse.cloud));
  CHECK(p.coarse.resolution > 1.5 * p.frame.resolution);
  size_t differ = 0;
  for (size_t i = 0; i < dense.cloud->size(); ++i) {
    const Point &a = (*p.frame.cloud)[i], &b = (*dense.cloud)[i];
    const float fa[8] = {a.x, a.y, a.z, a.normal_x, a.normal_y, a.normal_z, a.curvature, a.rgb};
    const float fb[8] = {b.x, b.y, b.z, b.normal_x, b.normal_y, b.normal_z, b.curvature, b.rgb};
    differ += std::memcmp(fa, fb, sizeof fa) != 0;  // bits: NaN normals compare equal too
  }
  CHECK(differ == 0);
}

TEST_CASE("voxel_grid keeps a cloud with one far point: the grid's voxels plus the far one (issue 16)",
          "[pipeline][voxel_grid]") {
  // PCL's grid numbers the cells of the bounding box in 32 bits: one point 1.7 km
  // away at a 2 cm leaf needs 1.25e14 of them, and PCL returns such a cloud
  // unfiltered. The plugin keys occupied voxels only: the room view plus the far
  // point gives the view's voxels, bit for bit (the same points summed in the
  // same order), and the far point as one more.
  Registry registry = test::registry();
  const auto grid = registry.create<Filter>(
      "voxel_grid", registry.require(Kind::Filter, "voxel_grid").info->params.with({{"leaf", "2cm"}}));
  Frame raw = room_views().source;
  raw.resolution = 0;
  const Frame alone = grid->apply(raw);
  auto with_far = std::make_shared<Cloud>(*raw.cloud);
  Point far;
  far.x = far.y = far.z = 1000.f;
  far.r = far.g = far.b = 200;
  with_far->push_back(far);
  with_far->width = static_cast<std::uint32_t>(with_far->size());
  with_far->height = 1;
  Frame f = raw;
  f.cloud = with_far;
  const Frame both = grid->apply(f);
  REQUIRE(alone.cloud->size() > 1000);
  REQUIRE(both.cloud->size() == alone.cloud->size() + 1);
  // the far voxel sorts last (its z cell is the largest), and is the far point itself
  const Point& last = both.cloud->back();
  CHECK(last.x == 1000.f);
  CHECK(last.r == 200);
  size_t differ = 0;
  for (size_t i = 0; i < alone.cloud->size(); ++i) {
    const Point &a = (*alone.cloud)[i], &b = (*both.cloud)[i];
    const float fa[8] = {a.x, a.y, a.z, a.normal_x, a.normal_y, a.normal_z, a.curvature, a.rgb};
    const float fb[8] = {b.x, b.y, b.z, b.normal_x, b.normal_y, b.normal_z, b.curvature, b.rgb};
    differ += std::memcmp(fa, fb, sizeof fa) != 0;
  }
  CHECK(differ == 0);
}

// What the plugin promises (voxel_grid.cpp): PCL's cells, PCL's averaging
// (pcl::CentroidPoint) of each voxel's points taken in input order, PCL's
// output order. Checked two ways, on a real capture with its NaN pixels at 1 cm,
// the room view with normals and colours at 2 cm, and a handful of points on
// cell boundaries at negative coordinates:
//  - bit for bit against that definition written out here: the points grouped
//    by (floor(x / leaf), ...) in a std::map, fed to CentroidPoint in order;
//  - against libpcl_filters' precompiled VoxelGrid, which sums in its sort's
//    order: the same voxels in the same order, centroids within float rounding
//    (1e-6 m on coordinates of metres, where floats are 1.2e-7 m apart and a
//    voxel sums tens of points; unit normals to 1e-5; colour channels are
//    truncated means: to 1).
TEST_CASE("voxel_grid: PCL's voxels and order, CentroidPoint's sums in input order bit for bit",
          "[pipeline][voxel_grid]") {
  Registry registry = test::registry();
  Frame capture = test::frame_of(load_cloud(test::data_file("pcl-pairwise/capture0001.pcd")), "capture0001");
  Frame room = room_views().source;
  room = registry.create<Filter>("normals", registry.require(Kind::Filter, "normals").info->params.with({{"radius", "3cm"}}))
             ->apply(room);
  auto edges = std::make_shared<Cloud>();
  for (const float v : {-0.02f, -0.01f, -0.015f, 0.0f, -0.0f, 0.01f, 0.0199f, 0.02f, -1e-7f})
    for (const float w : {0.0f, -0.02f}) {
      Point p;
      p.x = v, p.y = w, p.z = v + w;
      p.normal_x = 1, p.normal_y = p.normal_z = 0;
      p.r = static_cast<std::uint8_t>(100 + 10 * v * 100), p.g = 7, p.b = 250;
      edges->push_back(p);
    }
  // 300 km out at 1 cm: x cells of 3e7, beyond the 2^24 where a cell's bounds
  // are exact floats, so these take the plugin's full test; two share a voxel
  for (const float z : {0.0f, 0.005f, 0.015f}) {
    Point p;
    p.x = 3e5f, p.y = 0, p.z = z;
    p.normal_x = 1, p.normal_y = p.normal_z = 0;
    p.r = 9, p.g = 7, p.b = 250;
    edges->push_back(p);
  }
  const Frame edge = test::frame_of(edges, "edges");
  for (const auto& [frame, leaf] : {std::pair<const Frame*, float>{&capture, 0.01f}, {&room, 0.02f}, {&edge, 0.01f}}) {
    const auto grid = registry.create<Filter>(
        "voxel_grid", registry.require(Kind::Filter, "voxel_grid")
                          .info->params.with({{"leaf", std::to_string(leaf * 100) + "cm"}}));
    const Frame ours = grid->apply(*frame);
    auto renormalised = [](Point q) {  // the plugin renormalises averaged normals
      const Eigen::Vector3f n = q.getNormalVector3fMap();
      const float len = n.norm();
      if (std::isfinite(len) && len > 1e-6f) q.getNormalVector3fMap() = n / len;
      return q;
    };
    // the definition, written out
    const float inverse = 1.0f / leaf;
    std::map<std::tuple<int, int, int>, pcl::CentroidPoint<Point>> by_cell;  // (z, y, x): PCL's order
    for (const Point& p : *frame->cloud)
      if (is_finite(p))
        by_cell[{static_cast<int>(std::floor(p.z * inverse)), static_cast<int>(std::floor(p.y * inverse)),
                 static_cast<int>(std::floor(p.x * inverse))}]
            .add(p);
    REQUIRE(ours.cloud->size() == by_cell.size());
    size_t differ = 0, i = 0;
    for (const auto& [cell, sum] : by_cell) {
      Point b;
      sum.get(b);
      b = renormalised(b);
      const Point& a = (*ours.cloud)[i++];
      const float fa[8] = {a.x, a.y, a.z, a.normal_x, a.normal_y, a.normal_z, a.curvature, a.rgb};
      const float fb[8] = {b.x, b.y, b.z, b.normal_x, b.normal_y, b.normal_z, b.curvature, b.rgb};
      differ += std::memcmp(fa, fb, sizeof fa) != 0;  // bits: NaN normals compare equal too
    }
    INFO(frame->cloud->size() << " points at " << leaf << " m: " << by_cell.size() << " voxels");
    CHECK(differ == 0);
    // libpcl_filters' VoxelGrid
    Cloud::ConstPtr input = frame->cloud;
    if (input->is_dense && count_finite(*input) != input->size()) input = remove_non_finite(*input);
    pcl::VoxelGrid<Point> vg;
    vg.setInputCloud(input);
    vg.setLeafSize(leaf, leaf, leaf);
    Cloud reference;
    vg.filter(reference);
    REQUIRE(ours.cloud->size() == reference.size());
    size_t worse = 0, bits = 0;
    for (size_t j = 0; j < reference.size(); ++j) {
      const Point &a = (*ours.cloud)[j], b = renormalised(reference[j]);
      const bool same_normal = (std::isnan(a.normal_x) && std::isnan(b.normal_x)) ||
                               (a.getNormalVector3fMap() - b.getNormalVector3fMap()).norm() < 1e-5f;
      worse += (a.getVector3fMap() - b.getVector3fMap()).norm() > 1e-6f || !same_normal ||
               std::abs(int(a.r) - int(b.r)) > 1 || std::abs(int(a.g) - int(b.g)) > 1 ||
               std::abs(int(a.b) - int(b.b)) > 1;
      bits += std::memcmp(&a.x, &b.x, 3 * sizeof(float)) != 0;
    }
    INFO(bits << " of " << reference.size() << " centroids differ from PCL's in some bit");
    CHECK(worse == 0);
  }
}

TEST_CASE("the built-in default pipeline is pipelines/default.yaml", "[pipeline][default]") {
  Registry registry = test::registry();
  const PipelineSpec built_in = load_default_pipeline(registry);
  const PipelineSpec file = load_pipeline(std::string(REGLAB_SOURCE_DIR) + "/pipelines/default.yaml", registry);
  CHECK(built_in.file == kDefaultPipelineName);
  CHECK(built_in.name == file.name);
  REQUIRE(built_in.preprocess.size() == file.preprocess.size());
  REQUIRE(built_in.coarse_preprocess.size() == file.coarse_preprocess.size());
  for (size_t i = 0; i < file.preprocess.size(); ++i) {
    CHECK(built_in.preprocess[i].plugin == file.preprocess[i].plugin);
    CHECK(built_in.preprocess[i].params.values().size() == file.preprocess[i].params.values().size());
  }
  REQUIRE(built_in.detector);
  CHECK(built_in.detector->plugin == file.detector->plugin);
  CHECK(built_in.descriptor->plugin == file.descriptor->plugin);
  CHECK(built_in.refiner->plugin == file.refiner->plugin);
  CHECK(built_in.descriptor->params.value_str("radius") == file.descriptor->params.value_str("radius"));
}

TEST_CASE("Nres is range-checked before the stage runs, also in a spec built without YAML", "[pipeline][resolution]") {
  // what the study engine does: a PipelineSpec assembled in code, a sweep value in res
  Registry registry = test::registry();
  const auto stage = [&](Kind kind, const std::string& plugin, const std::map<std::string, std::string>& values) {
    return StageSpec{plugin, registry.require(kind, plugin).info->params.with(values), Location{"study.yaml", 7, 3}};
  };
  PipelineSpec spec;
  spec.name = "built in code";
  spec.preprocess.push_back(stage(Kind::Filter, "voxel_grid", {{"leaf", "0.02"}}));
  spec.detector = stage(Kind::Detector, "uniform", {{"leaf", "0.1"}});
  // 900res passes the parse-time check (9 m at a 1 cm resolution) but is 18 m at this
  // 2 cm voxel: a search of minutes, unless the range check against the measured
  // resolution stops it first (before the fix, a spec built in code had no table
  // to check against and ran)
  spec.descriptor = stage(Kind::Descriptor, "fpfh", {{"radius", "900res"}});
  spec.aligner = stage(Kind::Aligner, "ransac", {});
  const Pipeline pipeline(spec, registry);
  const ViewPair& v = room_views();
  try {
    (void)pipeline.run(v.source, v.target);
    FAIL("a 900res radius ran");
  } catch (const InputError& e) {
    const std::string what = e.what();
    INFO(what);
    CHECK(what.find("radius") != std::string::npos);
    CHECK(what.find("study.yaml:7:3") != std::string::npos);
  }
}

TEST_CASE("the interface queries the engines ask instead of reading parameters by name (issue 18.4)", "[pipeline]") {
  const Registry& reg = test::registry();
  // a voxel grid says its leaf as given; other filters have none
  const ParamTable& vg = reg.require(Kind::Filter, "voxel_grid").info->params;
  const auto metric = reg.create<Filter>("voxel_grid", vg.with({{"leaf", "2cm"}}))->voxel_leaf();
  REQUIRE(metric);
  CHECK_FALSE(metric->in_resolution);
  CHECK(metric->value == Approx(0.02));
  const auto relative = reg.create<Filter>("voxel_grid", vg.with({{"leaf", "4res"}}))->voxel_leaf();
  REQUIRE(relative);
  CHECK(relative->in_resolution);
  CHECK(relative->value == 4);
  const ParamTable& normals = reg.require(Kind::Filter, "normals").info->params;
  CHECK_FALSE(reg.create<Filter>("normals", normals.defaults())->voxel_leaf());
  // the pipeline's refiner says its pairing distance at a resolution
  Registry registry = test::registry();
  const Pipeline p(parse("reglab: 1\nrefiner: {gicp: {max_correspondence_distance: 5res}}\n", registry), registry);
  REQUIRE(p.refiner());
  CHECK(p.refiner()->correspondence_distance_m(0.01) == Approx(0.05));
  const Pipeline none(parse("reglab: 1\ndetector: iss3d\ndescriptor: fpfh\naligner: ransac\n", registry), registry);
  CHECK(none.refiner() == nullptr);
}
