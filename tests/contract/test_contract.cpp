// The contract every plugin the registry finds must keep (DESIGN section 10):
// it loads, describes its parameters, accepts its defaults, rejects a bad key,
// and survives empty, all-NaN and three-point input with a clear InputError or a
// (failed) result - never a crash, never a NaN in what it returns.
#include <cmath>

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

Frame small_scene() { return test::frame_of(make_synthetic_scene({0.06}), "small_scene"); }

bool finite(const Eigen::Isometry3d& T) { return T.matrix().allFinite(); }

void check_keypoints(const Frame& f, const Keypoints& k) {
  REQUIRE(k.indices.size() == k.positions.size());
  REQUIRE(k.indices.size() == k.scores.size());
  for (size_t i = 0; i < k.size(); ++i) {
    REQUIRE(k.indices[i] >= 0);
    REQUIRE(static_cast<size_t>(k.indices[i]) < f.cloud->size());
    REQUIRE(k.positions[i].allFinite());
    REQUIRE(std::isfinite(k.scores[i]));
  }
}

void check_descriptors(const Keypoints& k, const Descriptors& d) {
  REQUIRE(d.size() == static_cast<long>(k.size()));
  REQUIRE(d.valid.size() == k.size());
  for (long i = 0; i < d.size(); ++i)
    if (d.valid[static_cast<size_t>(i)]) REQUIRE(d.data.col(i).allFinite());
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

// Runs `body`; an InputError is an accepted answer to degenerate input.
template <class F>
void survives(const std::string& what, F body) {
  INFO("input: " << what);
  try {
    body();
  } catch (const InputError& e) {
    INFO("InputError: " << e.what());
    CHECK(std::string(e.what()).size() > 10);  // a message, not an empty error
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
    // a source needs data; with defaults it either opens its default or says what it needs
    survives("defaults", [&] {
      auto src = test::registry().create<Source>(name, defaults);
      if (auto f = src->next()) CHECK(f->cloud != nullptr);
    });
    return;
  }
  std::shared_ptr<PluginObject> object;
  REQUIRE_NOTHROW(object = test::registry().create_object(kind, name, defaults));

  for (const auto& [label, frame] : std::vector<std::pair<std::string, Frame>>{
           {"empty", empty_frame()}, {"all NaN", nan_frame()}, {"three points", tiny_frame()}, {"small scene", small_scene()}}) {
    const Frame& f = frame;
    switch (kind) {
      case Kind::Filter:
        survives(label, [&] {
          const Frame out = std::dynamic_pointer_cast<Filter>(object)->apply(f);
          REQUIRE(out.cloud != nullptr);
        });
        break;
      case Kind::Detector:
        survives(label, [&] { check_keypoints(f, std::dynamic_pointer_cast<Detector>(object)->detect(f)); });
        break;
      case Kind::Descriptor:
        survives(label, [&] {
          const Keypoints k = all_points(f);
          check_descriptors(k, std::dynamic_pointer_cast<Descriptor>(object)->describe(f, k));
          const Keypoints none;
          check_descriptors(none, std::dynamic_pointer_cast<Descriptor>(object)->describe(f, none));
        });
        break;
      case Kind::Aligner:
        survives(label, [&] {
          const Keypoints k = all_points(f);
          Descriptors d;
          d.data = Eigen::MatrixXf::Random(8, static_cast<long>(k.size()));
          d.valid.assign(k.size(), true);
          const AlignResult r = std::dynamic_pointer_cast<Aligner>(object)->align({&f, &k, &d}, {&f, &k, &d});
          CHECK(finite(r.T_target_source));
          if (!r.converged) CHECK_FALSE(r.reason.empty());
        });
        break;
      case Kind::Refiner:
        survives(label, [&] {
          const RefineResult r =
              std::dynamic_pointer_cast<Refiner>(object)->refine(f, f, Eigen::Isometry3d::Identity());
          CHECK(finite(r.T_target_source));
          CHECK(std::isfinite(r.fitness));
          CHECK(std::isfinite(r.inlier_rmse));
          for (double v : r.rmse_per_iteration) CHECK(std::isfinite(v));
          if (!r.converged) CHECK_FALSE(r.reason.empty());
        });
        break;
      case Kind::Source: break;
    }
  }
}
