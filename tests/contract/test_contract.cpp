// The contract every plugin the registry finds must keep (DESIGN sections 9-10):
// it loads, describes its parameters, accepts its defaults, rejects a bad key,
// and gives the documented outcome on degenerate and on easy input. The outcome
// is one per kind and input, asserted exactly (not "an error or a result"):
//
// | kind       | empty / all-NaN frame                | three points              | small scene                         |
// |------------|--------------------------------------|---------------------------|-------------------------------------|
// | filter     | InputError                           | 1..n finite points        | 1..n finite points                  |
// | detector   | InputError                           | valid (maybe no) key pts  | >= 1 key point                      |
// | descriptor | no key points: 0 columns, no error;  | shape and finite values   | >= 1 valid, finite descriptor       |
// |            | key points there: InputError         |                           |                                     |
// | aligner    | not converged + reason, T = identity | not converged + reason    | identical frames and descriptors:   |
// |            | (no key points to match)             | (fewer than min_inliers)  | converged, T within 1e-6 of identity|
// | refiner    | InputError                           | not converged + reason,   | onto itself from identity:          |
// |            |                                      | T finite                  | converged, T within 1e-6, fitness 1 |
//
// An InputError here must carry a message naming the plugin and a fix line.
// Nothing a plugin returns may hold a NaN.
#include <cmath>
#include <map>

#include "reglab/cloud.hpp"
#include "reglab/registry.hpp"
#include "reglab/synthetic.hpp"
#include "test_support.hpp"

using namespace reglab;

namespace {

std::vector<std::string> all_plugins() {
  std::vector<std::string> keys;
  for (const auto& e : test::registry().entries()) keys.push_back(std::string(to_string(e.info->kind)) + "/" + e.info->name);
  return keys;
}

Frame empty_frame() { return test::frame_of(std::make_shared<Cloud>(), "empty"); }

Frame nan_frame() {
  auto c = std::make_shared<Cloud>();
  c->resize(64);
  for (auto& p : *c) p.x = p.y = p.z = p.normal_x = p.normal_y = p.normal_z = std::numeric_limits<float>::quiet_NaN();
  c->width = 8, c->height = 8, c->is_dense = false;
  return test::frame_of(c, "all_nan");
}

Frame tiny_frame() {
  auto c = std::make_shared<Cloud>();
  for (int i = 0; i < 3; ++i) {
    Point p;
    p.x = 0.1f * i, p.y = 0.05f * (i % 2), p.z = 1.0f;
    p.normal_x = 0, p.normal_y = 0, p.normal_z = -1;
    p.r = 200, p.g = 10, p.b = 10;
    c->push_back(p);
  }
  return test::frame_of(c, "three_points");
}

// The generated room corner (floor, two walls, table, boxes, sphere, cylinder)
// sampled every 6 cm: 2.6k points, exact normals, colour. Every detector's
// defaults (radii in resolution units) find key points on it.
const Frame& small_scene() {
  static const Frame f = test::frame_of(make_synthetic_scene({0.06}), "small_scene");
  return f;
}

bool finite(const Eigen::Isometry3d& T) { return T.matrix().allFinite(); }

// Rotation angle (rad) and translation (m) of T away from the identity.
void require_identity(const Eigen::Isometry3d& T, double tolerance) {
  const double angle = Eigen::AngleAxisd(T.rotation()).angle();
  const double shift = T.translation().norm();
  INFO("T =\n" << T.matrix() << "\nrotation " << angle << " rad, translation " << shift << " m (tolerance "
               << tolerance << ")");
  REQUIRE(finite(T));
  CHECK(angle <= tolerance);
  CHECK(shift <= tolerance);
}

// `body` must throw an InputError whose message names `plugin` and which has a fix.
template <class F>
void require_input_error(const std::string& plugin, const std::string& input, F body) {
  INFO("input: " << input << " (documented outcome: InputError)");
  try {
    body();
    FAIL_CHECK("no InputError");
  } catch (const InputError& e) {
    INFO("InputError: " << e.what());
    CHECK(e.message().find(plugin) != std::string::npos);
    CHECK_FALSE(e.fix().empty());
  }
}

void check_keypoints(const Frame& f, const Keypoints& k) {
  REQUIRE(k.indices.size() == k.positions.size());
  REQUIRE(k.indices.size() == k.scores.size());
  for (size_t i = 0; i < k.size(); ++i) {
    REQUIRE(k.indices[i] >= 0);
    REQUIRE(static_cast<size_t>(k.indices[i]) < f.cloud->size());
    REQUIRE(is_finite((*f.cloud)[static_cast<size_t>(k.indices[i])]));
    REQUIRE(k.positions[i].allFinite());
    REQUIRE(std::isfinite(k.scores[i]));
  }
}

// Shape, validity flags and finite values; returns the number of valid columns.
size_t check_descriptors(const Keypoints& k, const Descriptors& d) {
  REQUIRE(d.dim() > 0);
  REQUIRE(d.size() == static_cast<long>(k.size()));
  REQUIRE(d.valid.size() == k.size());
  size_t valid = 0;
  for (long i = 0; i < d.size(); ++i)
    if (d.valid[static_cast<size_t>(i)]) {
      ++valid;
      REQUIRE(d.data.col(i).allFinite());
    }
  return valid;
}

Keypoints all_points(const Frame& f) {
  Keypoints k;
  for (size_t i = 0; i < f.cloud->size(); ++i)
    if (is_finite((*f.cloud)[i])) {
      k.indices.push_back(static_cast<int>(i));
      k.positions.push_back((*f.cloud)[i].getVector3fMap());
      k.scores.push_back(0);
    }
  return k;
}

void check_refine_result(const RefineResult& r) {
  REQUIRE(finite(r.T_target_source));
  CHECK(std::isfinite(r.fitness));
  CHECK(std::isfinite(r.inlier_rmse));
  CHECK(r.information.allFinite());
  for (double v : r.rmse_per_iteration) CHECK(std::isfinite(v));
  if (!r.converged) CHECK_FALSE(r.reason.empty());
}

void check_align_result(const AlignResult& r) {
  REQUIRE(finite(r.T_target_source));
  if (!r.converged) CHECK_FALSE(r.reason.empty());
}

// Identical descriptors on both sides: random 8-dimensional ones, so that each
// key point's nearest descriptor on the other side is its own copy.
Descriptors random_descriptors(const Keypoints& k) {
  Descriptors d;
  d.data = Eigen::MatrixXf::Random(8, static_cast<long>(k.size()));
  d.valid.assign(k.size(), true);
  return d;
}

void filter_contract(const std::string& name, const Filter& filter) {
  require_input_error(name, "empty", [&] { filter.apply(empty_frame()); });
  require_input_error(name, "all NaN", [&] { filter.apply(nan_frame()); });
  for (const Frame& f : {tiny_frame(), small_scene()}) {
    INFO("input: " << f.id);
    const Frame out = filter.apply(f);
    REQUIRE(out.cloud != nullptr);
    // a filter keeps, drops or averages points: never more than it was given, and
    // on these inputs (all within Kinect range, no outliers) never none
    CHECK(count_finite(*out.cloud) <= count_finite(*f.cloud));
    CHECK(count_finite(*out.cloud) >= 1);
  }
}

void detector_contract(const std::string& name, const Detector& detector) {
  require_input_error(name, "empty", [&] { detector.detect(empty_frame()); });
  require_input_error(name, "all NaN", [&] { detector.detect(nan_frame()); });
  {
    INFO("input: three points");
    const Frame f = tiny_frame();
    check_keypoints(f, detector.detect(f));
  }
  INFO("input: small scene (" << small_scene().cloud->size() << " points)");
  const Keypoints k = detector.detect(small_scene());
  check_keypoints(small_scene(), k);
  CHECK(k.size() >= 1);
}

void descriptor_contract(const std::string& name, const Descriptor& descriptor) {
  const Keypoints none;
  for (const Frame& f : {empty_frame(), nan_frame(), tiny_frame(), small_scene()}) {
    INFO("input: " << f.id << ", no key points (documented outcome: 0 columns, no error)");
    const Descriptors d = descriptor.describe(f, none);
    check_descriptors(none, d);
  }
  // key points on a frame without a finite point cannot be described
  Keypoints at_origin;
  at_origin.indices = {0};
  at_origin.positions = {Eigen::Vector3f::Zero()};
  at_origin.scores = {0};
  require_input_error(name, "all NaN with a key point", [&] { descriptor.describe(nan_frame(), at_origin); });
  {
    INFO("input: three points, every point a key point");
    const Frame f = tiny_frame();
    const Keypoints k = all_points(f);
    check_descriptors(k, descriptor.describe(f, k));
  }
  INFO("input: small scene, every point a key point");
  const Keypoints k = all_points(small_scene());
  CHECK(check_descriptors(k, descriptor.describe(small_scene(), k)) >= 1);
}

void aligner_contract(const Aligner& aligner) {
  for (const Frame& f : {empty_frame(), nan_frame()}) {
    INFO("input: " << f.id << " (documented outcome: not converged with a reason, T = identity)");
    const Keypoints k = all_points(f);  // none
    const Descriptors d = random_descriptors(k);
    const AlignResult r = aligner.align({&f, &k, &d}, {&f, &k, &d});
    check_align_result(r);
    CHECK_FALSE(r.converged);
    CHECK(r.inliers.empty());
    CHECK(r.T_target_source.matrix() == Eigen::Matrix4d::Identity());
  }
  {
    INFO("input: three points (documented outcome: not converged with a reason)");
    const Frame f = tiny_frame();
    const Keypoints k = all_points(f);
    const Descriptors d = random_descriptors(k);
    const AlignResult r = aligner.align({&f, &k, &d}, {&f, &k, &d});
    check_align_result(r);
    CHECK_FALSE(r.converged);
  }
  INFO("input: small scene onto itself, identical descriptors");
  const Frame& f = small_scene();
  const Keypoints k = all_points(f);
  const Descriptors d = random_descriptors(k);
  const AlignResult r = aligner.align({&f, &k, &d}, {&f, &k, &d});
  check_align_result(r);
  INFO("reason: " << r.reason << "; " << r.inliers.size() << " inliers of " << k.size() << " key points");
  CHECK(r.converged);
  require_identity(r.T_target_source, 1e-6);
}

void refiner_contract(const std::string& name, const Refiner& refiner) {
  const Eigen::Isometry3d I = Eigen::Isometry3d::Identity();
  require_input_error(name, "empty", [&] { refiner.refine(empty_frame(), empty_frame(), I); });
  require_input_error(name, "all NaN", [&] { refiner.refine(nan_frame(), nan_frame(), I); });
  require_input_error(name, "empty source", [&] { refiner.refine(empty_frame(), small_scene(), I); });
  require_input_error(name, "all-NaN target", [&] { refiner.refine(small_scene(), nan_frame(), I); });
  {
    INFO("input: three points onto themselves (documented outcome: not converged with a reason)");
    const Frame f = tiny_frame();
    const RefineResult r = refiner.refine(f, f, I);
    check_refine_result(r);
    CHECK_FALSE(r.converged);
  }
  INFO("input: small scene onto itself from the identity");
  const RefineResult r = refiner.refine(small_scene(), small_scene(), I);
  check_refine_result(r);
  INFO("reason: " << r.reason);
  CHECK(r.converged);
  require_identity(r.T_target_source, 1e-6);
  CHECK(r.fitness == Approx(1.0).margin(1e-12));
  CHECK(r.inlier_rmse <= 1e-6);
}

// Sources need data. Their defaults' documented outcomes:
// files: no paths and no glob is an InputError naming what to give;
// kinect2: simulates the built-in room: a frame with finite points and its pose.
// An out-of-tree source (not listed here) only has to load and accept its defaults.
void source_contract(const std::string& name, const Params& defaults) {
  if (name == "files") {
    require_input_error(name, "defaults (no paths, no glob)", [&] {
      auto src = test::registry().create<Source>(name, defaults);
      src->next();
    });
  } else if (name == "kinect2") {
    auto src = test::registry().create<Source>(name, defaults);
    REQUIRE(src->size() == std::optional<size_t>(24));
    const auto f = src->next();
    REQUIRE(f);
    REQUIRE(f->cloud != nullptr);
    CHECK(count_finite(*f->cloud) > 1000);
    CHECK(f->T_world_frame.has_value());
  } else {
    WARN("source " << name << ": no documented default outcome in the contract suite; only creation is checked");
    try {
      test::registry().create<Source>(name, defaults);
    } catch (const InputError& e) {
      CHECK_FALSE(e.fix().empty());
    }
  }
}

}  // namespace

TEST_CASE("plugin contract") {
  const auto key = GENERATE(from_range(all_plugins()));
  const auto slash = key.find('/');
  const Kind kind = *kind_from_string(key.substr(0, slash));
  const std::string name = key.substr(slash + 1);
  INFO("plugin " << key);
  const PluginEntry& e = test::registry().require(kind, name);

  // describes itself: every parameter has a type, a default and a doc line
  CHECK_FALSE(e.info->summary.empty());
  for (const auto& s : e.info->params.specs()) {
    INFO("parameter " << s.name);
    CHECK_FALSE(s.name.empty());
    CHECK_FALSE(s.doc.empty());
    const bool may_be_empty = s.type == ParamType::String || s.type == ParamType::List;
    CHECK((may_be_empty || !s.default_str().empty()));
  }
  // rejects a bad key
  CHECK_THROWS_AS(e.info->params.with({{"definitely_not_a_parameter", "1"}}), InputError);

  const Params defaults = e.info->params.defaults();
  if (kind == Kind::Source) {
    source_contract(name, defaults);
    return;
  }
  std::shared_ptr<PluginObject> object;
  REQUIRE_NOTHROW(object = test::registry().create_object(kind, name, defaults));
  switch (kind) {
    case Kind::Filter: filter_contract(name, *std::dynamic_pointer_cast<Filter>(object)); break;
    case Kind::Detector: detector_contract(name, *std::dynamic_pointer_cast<Detector>(object)); break;
    case Kind::Descriptor: descriptor_contract(name, *std::dynamic_pointer_cast<Descriptor>(object)); break;
    case Kind::Aligner: aligner_contract(*std::dynamic_pointer_cast<Aligner>(object)); break;
    case Kind::Refiner: refiner_contract(name, *std::dynamic_pointer_cast<Refiner>(object)); break;
    case Kind::Source: break;
  }
}
