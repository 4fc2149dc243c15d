// Thread-count determinism (issues 8.5 and 10): every plugin with a `threads`
// parameter gives bit-identical output with 1 and with 2 threads on a simulated
// Kinect V2 view pair (key point sets and scores, descriptors, normals, T).
// Bit-identical, not "close": results must not depend on the machine's cores.
#include <pcl/features/normal_3d.h>
#include <pcl/search/kdtree.h>

#include <algorithm>
#include <cstring>

#include "iss3d_reference.hpp"
#include "views.hpp"

using namespace reglab;

namespace {

template <class T>
std::shared_ptr<T> make(Kind kind, const std::string& name, std::map<std::string, std::string> values, int threads) {
  values["threads"] = std::to_string(threads);
  const auto& info = *test::registry().require(kind, name).info;
  return test::registry().create<T>(name, info.params.with(values));
}

const test::ViewPair& views() { return test::kinect2_pair(24); }

bool same_bits(float a, float b) { return std::memcmp(&a, &b, sizeof a) == 0 || (std::isnan(a) && std::isnan(b)); }

void require_same(const Keypoints& a, const Keypoints& b) {
  REQUIRE(a.size() == b.size());
  CHECK(a.indices == b.indices);
  size_t differ = 0;
  for (size_t i = 0; i < a.size(); ++i) differ += !same_bits(a.scores[i], b.scores[i]);
  CHECK(differ == 0);
}

Keypoints detect(const std::string& name, const std::map<std::string, std::string>& values, int threads,
                 const Frame& f) {
  return make<Detector>(Kind::Detector, name, values, threads)->detect(f);
}

struct Features {
  Keypoints kp;
  Descriptors d;
};

Features features(const Frame& f, const std::string& descriptor, int threads) {
  Features out;
  out.kp = detect("iss3d", {}, 1, f);
  out.d = make<Descriptor>(Kind::Descriptor, descriptor, {}, threads)->describe(f, out.kp);
  return out;
}

}  // namespace

TEST_CASE("determinism: normals with 1 and 2 threads", "[determinism]") {
  const Frame& f = views().source;
  auto run = [&](int threads) { return make<Filter>(Kind::Filter, "normals", {{"radius", "3res"}}, threads)->apply(f); };
  const Frame a = run(1), b = run(2);
  REQUIRE(a.cloud->size() == b.cloud->size());
  size_t differ = 0;
  for (size_t i = 0; i < a.cloud->size(); ++i) {
    const Point &p = (*a.cloud)[i], &q = (*b.cloud)[i];
    differ += !same_bits(p.normal_x, q.normal_x) || !same_bits(p.normal_y, q.normal_y) ||
              !same_bits(p.normal_z, q.normal_z) || !same_bits(p.curvature, q.curvature);
  }
  CHECK(differ == 0);
}

TEST_CASE("the normals filter gives PCL NormalEstimation's normals (radius and k neighbourhoods)", "[determinism]") {
  // The filter batches its neighbour searches (one FLANN parallel region per block,
  // not per point); the neighbourhoods, PCA and viewpoint flip must stay PCL's.
  const Frame& f = views().source;
  const bool by_k = GENERATE(false, true);
  INFO((by_k ? "k = 12" : "radius 3res"));
  const double radius = 3 * cloud_resolution(f);
  const Frame ours = by_k ? make<Filter>(Kind::Filter, "normals", {{"k", "12"}}, 2)->apply(f)
                          : make<Filter>(Kind::Filter, "normals", {{"radius", "3res"}}, 2)->apply(f);
  pcl::NormalEstimation<Point, Point> ne;
  auto input = std::make_shared<Cloud>(*f.cloud);
  input->is_dense = false;
  ne.setInputCloud(input);
  ne.setSearchMethod(std::make_shared<pcl::search::KdTree<Point>>());
  if (by_k) ne.setKSearch(12);
  else ne.setRadiusSearch(radius);
  const Eigen::Vector4f o = f.cloud->sensor_origin_;
  ne.setViewPoint(o.x(), o.y(), o.z());
  Cloud pcl_out;
  ne.compute(pcl_out);
  REQUIRE(pcl_out.size() == ours.cloud->size());
  size_t finite = 0, nan_differ = 0, far = 0;
  for (size_t i = 0; i < pcl_out.size(); ++i) {
    const Point &p = (*ours.cloud)[i], &q = pcl_out[i];
    const bool a = std::isfinite(p.normal_x), b = std::isfinite(q.normal_x);
    if (a != b) { ++nan_differ; continue; }
    if (!a) continue;
    ++finite;
    // float sums in the same order: equal up to rounding; a flipped normal would be ~2 apart
    if ((p.getNormalVector3fMap() - q.getNormalVector3fMap()).norm() > 1e-4f || std::abs(p.curvature - q.curvature) > 1e-4f) ++far;
  }
  CHECK(finite > pcl_out.size() / 2);
  CHECK(nan_differ == 0);
  CHECK(far == 0);
}

TEST_CASE("determinism: detectors with 1 and 2 threads", "[determinism]") {
  const std::string name = GENERATE(as<std::string>(), "iss3d", "harris3d", "sift3d", "susan");
  INFO(name);
  for (const Frame* f : {&views().source, &views().target}) {
    const Keypoints a = detect(name, {}, 1, *f), b = detect(name, {}, 2, *f);
    INFO(f->id << ": " << a.size() << " vs " << b.size() << " key points");
    REQUIRE(a.size() > 10);  // a set worth comparing
    require_same(a, b);
  }
}

TEST_CASE("determinism: iss3d at 1 cm on a simulated view and on a real capture, 1 and 2 threads", "[determinism]") {
  // PCL 1.13's ISS loop let skipped points inherit another point's eigenvalues
  // (whichever the same thread saw last): at 1 cm, as paper-best runs, that changed
  // the key point set with the thread count (capture0002: 2040 key points with 1
  // thread, 2041 with 2; PCL warns of a negative eigenvalue at point 77537).
  const std::string data = GENERATE(as<std::string>(), "simulated", "capture0001", "capture0002");
  std::optional<Frame> f;
  if (data == "simulated") {
    const std::string dir = test::temp_dir("det_iss_1cm");
    test::write_file(dir + "/data.yaml", "reglab: 1\ndata:\n  source: {kinect2: {views: 24, seed: 3}}\n  frames: {source: 1, target: 0}\n");
    f = test::preprocess(load_pair(load_data(dir + "/data.yaml", test::registry()), test::registry()).source, "1cm");
  } else {
    f = test::capture(data == "capture0001" ? 1 : 2);
  }
  const Keypoints a = detect("iss3d", {}, 1, *f), b = detect("iss3d", {}, 2, *f);
  INFO(data << ": " << a.size() << " vs " << b.size() << " key points");
  REQUIRE(a.size() > 10);
  require_same(a, b);
}

TEST_CASE("determinism: iss3d with borders, harris3d without refinement, with 1 and 2 threads", "[determinism]") {
  const Frame& f = views().source;
  require_same(detect("iss3d", {{"border_radius", "3res"}}, 1, f), detect("iss3d", {{"border_radius", "3res"}}, 2, f));
  require_same(detect("harris3d", {{"refine", "false"}}, 1, f), detect("harris3d", {{"refine", "false"}}, 2, f));
  require_same(detect("harris3d", {{"method", "CURVATURE"}}, 1, f), detect("harris3d", {{"method", "CURVATURE"}}, 2, f));
}

namespace {
// The reference's settings from the plugin's own parameter table (the same
// metres and radians the plugin resolves), for `values` on `f`.
test::IssReference iss_settings(const std::map<std::string, std::string>& values, const Frame& f) {
  const auto p = test::registry().require(Kind::Detector, "iss3d").info->params.with(values);
  const double res = cloud_resolution(f);
  test::IssReference s;
  s.salient_radius = p.length("salient_radius").metres(res);
  s.non_max_radius = p.length("non_max_radius").metres(res);
  s.border_radius = p.length("border_radius").metres(res);
  s.gamma_21 = p.real("gamma_21");
  s.gamma_32 = p.real("gamma_32");
  s.min_neighbors = static_cast<int>(p.integer("min_neighbors"));
  s.angle_threshold = static_cast<float>(p.angle("angle_threshold"));
  return s;
}
}  // namespace

TEST_CASE("iss3d: batched neighbourhoods give the per-point implementation's key points and scores, bit for bit",
          "[determinism][iss3d]") {
  // The plugin's neighbour searches are batched (reglab::NearestNeighbours) and its
  // scatter matrix is computed in place of PCL's getScatterMatrix; the key point set
  // must stay what the per-point PCL k-d tree queries gave (tests/determinism/
  // iss3d_reference.hpp, the plugin as of 8c4f971), with 1 and with 2 threads.
  struct Case {
    std::string label;
    std::map<std::string, std::string> values;
  };
  const std::string data = GENERATE(as<std::string>(), "simulated 1cm", "simulated 2cm", "capture0002");
  std::optional<Frame> f;
  std::vector<Case> cases;
  if (data == "simulated 1cm") {
    const std::string dir = test::temp_dir("iss_batched_1cm");
    test::write_file(dir + "/data.yaml", "reglab: 1\ndata:\n  source: {kinect2: {views: 24, seed: 3}}\n  frames: {source: 1, target: 0}\n");
    f = test::preprocess(load_pair(load_data(dir + "/data.yaml", test::registry()), test::registry()).source, "1cm");
    cases = {{"defaults", {}}};
  } else if (data == "simulated 2cm") {
    // as paper-best's sequence pipeline detects (on its 2 cm coarse copy), and with borders
    f = views().source;
    cases = {{"salient 4res, non_max 4res", {{"salient_radius", "4res"}, {"non_max_radius", "4res"}}},
             {"border_radius 3res", {{"border_radius", "3res"}}},
             // a non-max radius larger than the salient one: its own search, not a prefix
             {"salient 3res, non_max 5res", {{"salient_radius", "3res"}, {"non_max_radius", "5res"}}}};
  } else {
    f = test::capture(2);
    cases = {{"defaults", {}}};
  }
  // the reference indexes the cloud as it is, the plugin its finite points
  REQUIRE(std::all_of(f->cloud->begin(), f->cloud->end(), [](const Point& p) { return is_finite(p); }));
  for (const auto& c : cases) {
    const Keypoints ref = test::iss3d_reference(f->cloud, iss_settings(c.values, *f));
    for (const int threads : {1, 2}) {
      INFO(data << ", " << c.label << ", " << threads << " thread(s)");
      const Keypoints ours = detect("iss3d", c.values, threads, *f);
      INFO(ours.size() << " key points, reference " << ref.size());
      REQUIRE(ref.size() > 10);  // a set worth comparing
      require_same(ours, ref);
    }
  }
}

TEST_CASE("iss3d: equals PCL's own one-thread ISSKeypoint3D on a simulated view", "[determinism][iss3d]") {
  // Where PCL's loop is well defined (no point skipped for a negative eigenvalue)
  // the deterministic loop must not have changed its criteria.
  const Frame& f = views().target;
  test::IssReference s = iss_settings({}, f);
  s.stock_pcl = true;
  const Keypoints pcl_kp = test::iss3d_reference(f.cloud, s);
  const Keypoints ours = detect("iss3d", {}, 2, f);
  INFO(ours.size() << " key points, PCL " << pcl_kp.size());
  REQUIRE(pcl_kp.size() > 10);
  require_same(ours, pcl_kp);
}

TEST_CASE("determinism: descriptors with 1 and 2 threads", "[determinism]") {
  const std::string name = GENERATE(as<std::string>(), "fpfh", "shot");
  INFO(name);
  const Features a = features(views().source, name, 1), b = features(views().source, name, 2);
  REQUIRE(a.d.size() > 10);
  CHECK(a.d.valid == b.d.valid);
  REQUIRE(a.d.data.size() == b.d.data.size());
  CHECK(std::memcmp(a.d.data.data(), b.d.data.data(), sizeof(float) * static_cast<size_t>(a.d.data.size())) == 0);
}

TEST_CASE("determinism: ransac with 1 and 2 threads", "[determinism]") {
  const Features s = features(views().source, "fpfh", 1), t = features(views().target, "fpfh", 1);
  const FeatureSet fs{&views().source, &s.kp, &s.d}, ft{&views().target, &t.kp, &t.d};
  // confidence 1: all max_iterations hypotheses (several batches); and the default early exit
  const std::string confidence = GENERATE(as<std::string>(), "1", "0.999");
  auto run = [&](int threads) {
    return make<Aligner>(Kind::Aligner, "ransac", {{"max_iterations", "3000"}, {"confidence", confidence}}, threads)
        ->align(fs, ft);
  };
  const AlignResult a = run(1), b = run(2);
  INFO("confidence " << confidence << ": " << a.inliers.size() << " inliers, " << a.iterations << " iterations");
  REQUIRE(a.inliers.size() >= 3);
  CHECK(a.iterations == b.iterations);
  CHECK(a.inliers.size() == b.inliers.size());
  CHECK(a.T_target_source.matrix() == b.T_target_source.matrix());
}

TEST_CASE("determinism: every ICP refiner with 1 and 2 threads", "[determinism]") {
  const std::string name = GENERATE(as<std::string>(), "icp_point_to_point", "icp_point_to_plane", "symmetric_icp");
  const std::string kernel = GENERATE(as<std::string>(), "none", "huber");
  INFO(name << ", robust_kernel " << kernel);
  const test::ViewPair& p = views();
  const Eigen::Isometry3d start =
      make_transform(3, Eigen::Vector3d(0.3, 1, 0.2), Eigen::Vector3d(0.03, -0.02, 0.01)) * p.T_target_source;
  auto run = [&](int threads) {
    return make<Refiner>(Kind::Refiner, name, {{"robust_kernel", kernel}}, threads)->refine(p.source, p.target, start);
  };
  const RefineResult a = run(1), b = run(2);
  REQUIRE(a.iterations > 2);
  CHECK(a.iterations == b.iterations);
  CHECK(a.rmse_per_iteration == b.rmse_per_iteration);
  CHECK(a.T_target_source.matrix() == b.T_target_source.matrix());
  CHECK(a.information == b.information);
  CHECK(a.fitness == b.fitness);
}
