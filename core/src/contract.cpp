#include "reglab/contract.hpp"

#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <sstream>

#include "reglab/cloud.hpp"
#include "reglab/errors.hpp"
#include "reglab/synthetic.hpp"
#include "reglab/threads.hpp"

namespace reglab {

size_t ContractReport::failed() const {
  size_t n = 0;
  for (const auto& c : checks) n += c.passed ? 0 : 1;
  return n;
}

namespace {

Frame frame_of(Cloud::Ptr cloud, const std::string& id) {
  Frame f;
  f.id = id;
  f.cloud = std::move(cloud);
  return f;
}

Frame empty_frame() { return frame_of(std::make_shared<Cloud>(), "empty"); }

Frame nan_frame() {
  auto c = std::make_shared<Cloud>();
  c->resize(64);
  for (auto& p : *c) p.x = p.y = p.z = p.normal_x = p.normal_y = p.normal_z = std::numeric_limits<float>::quiet_NaN();
  c->width = 8, c->height = 8, c->is_dense = false;
  return frame_of(c, "all_nan");
}

Frame tiny_frame() {
  auto c = std::make_shared<Cloud>();
  for (int i = 0; i < 3; ++i) {
    Point p;
    p.x = 0.1f * static_cast<float>(i), p.y = 0.05f * static_cast<float>(i % 2), p.z = 1.0f;
    p.normal_x = 0, p.normal_y = 0, p.normal_z = -1;
    p.r = 200, p.g = 10, p.b = 10;
    c->push_back(p);
  }
  return frame_of(c, "three_points");
}

// The generated room corner (floor, two walls, table, boxes, sphere, cylinder)
// sampled every 6 cm: 2.6k points, exact normals, colour. Every in-tree
// detector's defaults (radii in resolution units) find key points on it.
const Frame& small_scene() {
  static const Frame f = frame_of(make_synthetic_scene({0.06}), "small_scene");
  return f;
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

// Identical descriptors on both sides: random 8-dimensional ones (a fixed seed),
// so that each key point's nearest descriptor on the other side is its own copy.
Descriptors random_descriptors(const Keypoints& k) {
  Descriptors d;
  d.data.resize(8, static_cast<long>(k.size()));
  uint64_t s = 0x9e3779b97f4a7c15ull;
  for (long i = 0; i < d.data.size(); ++i) {
    s = s * 6364136223846793005ull + 1442695040888963407ull;
    d.data.data()[i] = static_cast<float>(s >> 40) / static_cast<float>(1 << 24);
  }
  d.valid.assign(k.size(), true);
  return d;
}

// "" when T is within `tolerance` (rad and m) of the identity, else what it is.
std::string identity_error(const Eigen::Isometry3d& T, double tolerance) {
  if (!T.matrix().allFinite()) return "T is not finite";
  const double angle = Eigen::AngleAxisd(T.rotation()).angle(), shift = T.translation().norm();
  if (angle <= tolerance && shift <= tolerance) return "";
  std::ostringstream s;
  s << "T is " << angle << " rad and " << shift << " m from the identity (tolerance " << tolerance << ")";
  return s.str();
}

std::string keypoints_error(const Frame& f, const Keypoints& k) {
  if (k.indices.size() != k.positions.size() || k.indices.size() != k.scores.size())
    return "indices, positions and scores differ in length";
  for (size_t i = 0; i < k.size(); ++i) {
    const int j = k.indices[i];
    if (j < 0 || static_cast<size_t>(j) >= f.cloud->size() || !is_finite((*f.cloud)[static_cast<size_t>(j)]))
      return "key point " + std::to_string(i) + " indexes no finite point (" + std::to_string(j) + ")";
    if (!k.positions[i].allFinite() || !std::isfinite(k.scores[i]))
      return "key point " + std::to_string(i) + " has a non-finite position or score";
  }
  return "";
}

// Shape, validity flags and finite values; counts the valid columns.
std::string descriptors_error(const Keypoints& k, const Descriptors& d, size_t& valid) {
  valid = 0;
  if (d.dim() <= 0) return "descriptors have no rows";
  if (d.size() != static_cast<long>(k.size()) || d.valid.size() != k.size())
    return std::to_string(d.size()) + " columns and " + std::to_string(d.valid.size()) + " validity flags for " +
           std::to_string(k.size()) + " key points";
  for (long i = 0; i < d.size(); ++i)
    if (d.valid[static_cast<size_t>(i)]) {
      ++valid;
      if (!d.data.col(i).allFinite()) return "valid descriptor " + std::to_string(i) + " holds a non-finite value";
    }
  return "";
}

std::string refine_result_error(const RefineResult& r) {
  if (!r.T_target_source.matrix().allFinite()) return "T is not finite";
  if (!std::isfinite(r.fitness) || !std::isfinite(r.inlier_rmse)) return "fitness or inlier RMSE is not finite";
  if (!r.information.allFinite()) return "the information matrix is not finite";
  for (double v : r.rmse_per_iteration)
    if (!std::isfinite(v)) return "an iteration's RMSE is not finite";
  if (!r.converged && r.reason.empty()) return "not converged, with no reason";
  // converged means the verdict ok (a refiner that sets only `converged` leaves verdict failed: read as ok)
  if (r.converged && r.verdict == Verdict::weak) return "converged and weak at once (converged means the verdict ok)";
  if (!r.weakest_motion.allFinite()) return "the weakest motion is not finite";
  return "";
}

std::string align_result_error(const AlignResult& r) {
  if (!r.T_target_source.matrix().allFinite()) return "T is not finite";
  if (!r.converged && r.reason.empty()) return "not converged, with no reason";
  return "";
}

template <class A, class B>
bool same_bits(const A& a, const B& b, size_t bytes) {
  return bytes == 0 || std::memcmp(a, b, bytes) == 0;
}

bool same_cloud(const Cloud& a, const Cloud& b) {
  if (a.size() != b.size()) return false;
  for (size_t i = 0; i < a.size(); ++i)
    if (!same_bits(a[i].data, b[i].data, sizeof a[i].data) || !same_bits(a[i].data_n, b[i].data_n, sizeof a[i].data_n) ||
        a[i].rgba != b[i].rgba)
      return false;
  return true;
}

bool same_matrix(const Eigen::Matrix4d& a, const Eigen::Matrix4d& b) { return same_bits(a.data(), b.data(), sizeof(double) * 16); }

class Checker {
 public:
  Checker(ContractReport& report, std::string plugin) : report_(report), plugin_(std::move(plugin)) {}

  // Runs `body`, which returns "" when the check holds, else why not.
  void check(const std::string& name, const std::function<std::string()>& body) {
    ContractCheck c{name, false, ""};
    try {
      c.detail = body();
      c.passed = c.detail.empty();
    } catch (const InputError& e) {
      c.detail = std::string("unexpected InputError: ") + e.what();
    } catch (const std::exception& e) {
      c.detail = std::string("threw: ") + e.what();
    } catch (...) {
      c.detail = "threw a non-standard exception";
    }
    report_.checks.push_back(std::move(c));
  }

  // `body` must throw an InputError naming the plugin, with a fix.
  void input_error(const std::string& input, const std::function<void()>& body) {
    check(input + ": InputError naming the plugin, with a fix", [&]() -> std::string {
      try {
        body();
      } catch (const InputError& e) {
        if (e.message().find(plugin_) == std::string::npos) return "the message does not name '" + plugin_ + "': " + e.what();
        if (e.fix().empty()) return std::string("no fix line: ") + e.what();
        return "";
      }
      return "no InputError";
    });
  }

 private:
  ContractReport& report_;
  std::string plugin_;
};

// Runs `f` with a thread budget of 1, then of 2.
template <class F>
auto with_one_and_two_threads(F f) {
  auto one = [&] {
    ThreadBudget scope(1);
    return f();
  }();
  ThreadBudget scope(2);
  return std::make_pair(std::move(one), f());
}

const char* kThreads = "small scene with 1 and 2 threads: bit-identical output";

void filter_contract(Checker& c, const Filter& filter) {
  c.input_error("empty frame", [&] { filter.apply(empty_frame()); });
  c.input_error("all-NaN frame", [&] { filter.apply(nan_frame()); });
  for (const Frame& f : {tiny_frame(), small_scene()})
    c.check(f.id + ": 1..n finite points out", [&]() -> std::string {
      const Frame out = filter.apply(f);
      if (!out.cloud) return "no cloud";
      // a filter keeps, drops or averages points: never more than it was given, and
      // on these inputs (all within Kinect range, no outliers) never none
      const size_t n = count_finite(*out.cloud), in = count_finite(*f.cloud);
      return n >= 1 && n <= in ? "" : std::to_string(n) + " finite points out of " + std::to_string(in);
    });
  c.check(kThreads, [&]() -> std::string {
    const auto [a, b] = with_one_and_two_threads([&] { return filter.apply(small_scene()); });
    return same_cloud(*a.cloud, *b.cloud) ? "" : "the clouds differ";
  });
}

void detector_contract(Checker& c, const Detector& detector) {
  c.input_error("empty frame", [&] { detector.detect(empty_frame()); });
  c.input_error("all-NaN frame", [&] { detector.detect(nan_frame()); });
  c.check("three points: valid (maybe no) key points", [&] {
    const Frame f = tiny_frame();
    return keypoints_error(f, detector.detect(f));
  });
  c.check("small scene: at least one valid key point", [&]() -> std::string {
    const Keypoints k = detector.detect(small_scene());
    const std::string e = keypoints_error(small_scene(), k);
    return !e.empty() ? e : k.size() >= 1 ? "" : "no key point";
  });
  c.check(kThreads, [&]() -> std::string {
    const auto [a, b] = with_one_and_two_threads([&] { return detector.detect(small_scene()); });
    return a.indices == b.indices && same_bits(a.scores.data(), b.scores.data(), sizeof(float) * a.scores.size()) &&
                   a.scores.size() == b.scores.size()
               ? ""
               : std::to_string(a.size()) + " vs " + std::to_string(b.size()) + " key points, or other scores";
  });
}

void descriptor_contract(Checker& c, const Descriptor& descriptor) {
  c.check("no key points, on every input: 0 columns, no error", [&]() -> std::string {
    const Keypoints none;
    for (const Frame& f : {empty_frame(), nan_frame(), tiny_frame(), small_scene()}) {
      size_t valid = 0;
      const std::string e = descriptors_error(none, descriptor.describe(f, none), valid);
      if (!e.empty()) return f.id + ": " + e;
    }
    return "";
  });
  Keypoints at_origin;  // a key point on a frame without a finite point cannot be described
  at_origin.indices = {0};
  at_origin.positions = {Eigen::Vector3f::Zero()};
  at_origin.scores = {0};
  c.input_error("all-NaN frame with a key point", [&] { descriptor.describe(nan_frame(), at_origin); });
  c.check("three points, each a key point: shape and finite values", [&] {
    const Frame f = tiny_frame();
    size_t valid = 0;
    return descriptors_error(all_points(f), descriptor.describe(f, all_points(f)), valid);
  });
  const Keypoints k = all_points(small_scene());
  c.check("small scene, each point a key point: at least one valid descriptor", [&]() -> std::string {
    size_t valid = 0;
    const std::string e = descriptors_error(k, descriptor.describe(small_scene(), k), valid);
    return !e.empty() ? e : valid >= 1 ? "" : "no valid descriptor";
  });
  c.check(kThreads, [&]() -> std::string {
    const auto [a, b] = with_one_and_two_threads([&] { return descriptor.describe(small_scene(), k); });
    return a.data.size() == b.data.size() && a.valid == b.valid &&
                   same_bits(a.data.data(), b.data.data(), sizeof(float) * static_cast<size_t>(a.data.size()))
               ? ""
               : "the descriptors differ";
  });
}

void aligner_contract(Checker& c, const Aligner& aligner) {
  c.check("empty and all-NaN frames: not converged with a reason, T = identity, no inliers", [&]() -> std::string {
    for (const Frame& f : {empty_frame(), nan_frame()}) {
      const Keypoints k = all_points(f);  // none
      const Descriptors d = random_descriptors(k);
      const AlignResult r = aligner.align({&f, &k, &d}, {&f, &k, &d});
      const std::string e = align_result_error(r);
      if (!e.empty()) return f.id + ": " + e;
      if (r.converged) return f.id + ": converged";
      if (!r.inliers.empty()) return f.id + ": inliers reported";
      if (r.T_target_source.matrix() != Eigen::Matrix4d::Identity()) return f.id + ": T is not the identity";
    }
    return "";
  });
  c.check("three points: not converged, with a reason", [&]() -> std::string {
    const Frame f = tiny_frame();
    const Keypoints k = all_points(f);
    const Descriptors d = random_descriptors(k);
    const AlignResult r = aligner.align({&f, &k, &d}, {&f, &k, &d});
    const std::string e = align_result_error(r);
    return !e.empty() ? e : r.converged ? "converged" : "";
  });
  const Frame& f = small_scene();
  const Keypoints k = all_points(f);
  const Descriptors d = random_descriptors(k);
  c.check("small scene onto itself, identical descriptors: converged, T within 1e-6 of identity", [&]() -> std::string {
    const AlignResult r = aligner.align({&f, &k, &d}, {&f, &k, &d});
    const std::string e = align_result_error(r);
    if (!e.empty()) return e;
    if (!r.converged) return "not converged: " + r.reason;
    return identity_error(r.T_target_source, 1e-6);
  });
  c.check(kThreads, [&]() -> std::string {
    const auto [a, b] = with_one_and_two_threads([&] { return aligner.align({&f, &k, &d}, {&f, &k, &d}); });
    return same_matrix(a.T_target_source.matrix(), b.T_target_source.matrix()) && a.inliers.size() == b.inliers.size()
               ? ""
               : "T or the inliers differ";
  });
}

void refiner_contract(Checker& c, const Refiner& refiner) {
  const Eigen::Isometry3d I = Eigen::Isometry3d::Identity();
  c.input_error("empty frames", [&] { refiner.refine(empty_frame(), empty_frame(), I); });
  c.input_error("all-NaN frames", [&] { refiner.refine(nan_frame(), nan_frame(), I); });
  c.input_error("empty source", [&] { refiner.refine(empty_frame(), small_scene(), I); });
  c.input_error("all-NaN target", [&] { refiner.refine(small_scene(), nan_frame(), I); });
  c.check("three points onto themselves: not converged with a reason, T finite", [&]() -> std::string {
    const Frame f = tiny_frame();
    const RefineResult r = refiner.refine(f, f, I);
    const std::string e = refine_result_error(r);
    return !e.empty() ? e : r.converged ? "converged" : "";
  });
  c.check("small scene onto itself from the identity: converged, T within 1e-6, fitness 1", [&]() -> std::string {
    const RefineResult r = refiner.refine(small_scene(), small_scene(), I);
    std::string e = refine_result_error(r);
    if (!e.empty()) return e;
    if (!r.converged) return "not converged: " + r.reason;
    if (!(std::abs(r.fitness - 1.0) <= 1e-12)) return "fitness " + std::to_string(r.fitness);
    if (!(r.inlier_rmse <= 1e-6)) return "inlier RMSE " + std::to_string(r.inlier_rmse) + " m";
    return identity_error(r.T_target_source, 1e-6);
  });
  c.check(kThreads, [&]() -> std::string {
    // from a small offset, so that the iterations have work to do
    const Eigen::Isometry3d T0 = make_transform(2, Eigen::Vector3d::UnitZ(), Eigen::Vector3d(0.02, 0, 0));
    const auto [a, b] = with_one_and_two_threads([&] { return refiner.refine(small_scene(), small_scene(), T0); });
    return same_matrix(a.T_target_source.matrix(), b.T_target_source.matrix()) && a.iterations == b.iterations
               ? ""
               : "T or the iteration count differ";
  });
}

}  // namespace

ContractReport check_plugin_contract(const Registry& registry, const PluginEntry& entry) {
  ContractReport report;
  report.plugin = entry.info->name;
  report.library = entry.library;
  report.kind = entry.info->kind;
  Checker c(report, entry.info->name);
  const PluginInfo& info = *entry.info;
  c.check("describes itself: a summary; each parameter a name, a doc line and a default", [&]() -> std::string {
    if (info.summary.empty()) return "no summary";
    for (const auto& s : info.params.specs()) {
      if (s.name.empty() || s.doc.empty()) return "parameter '" + s.name + "' has no name or no doc line";
      const bool may_be_empty = s.type == ParamType::String || s.type == ParamType::List;
      if (!may_be_empty && s.default_str().empty()) return "parameter '" + s.name + "' has no default";
    }
    return "";
  });
  c.check("rejects an unknown parameter key: InputError with a fix", [&]() -> std::string {
    try {
      info.params.with({{"definitely_not_a_parameter", "1"}});
    } catch (const InputError& e) {
      return e.fix().empty() ? std::string("no fix line: ") + e.what() : "";
    }
    return "accepted";
  });
  const Params defaults = info.params.defaults();
  if (info.kind == Kind::Source) {
    c.check("accepts its defaults (or refuses them with an InputError that has a fix)", [&]() -> std::string {
      try {
        registry.create_object(info.kind, info.name, defaults);
      } catch (const InputError& e) {
        return e.fix().empty() ? std::string("InputError without a fix: ") + e.what() : "";
      }
      return "";
    });
    return report;
  }
  std::shared_ptr<PluginObject> object;
  c.check("accepts its defaults", [&]() -> std::string {
    object = registry.create_object(info.kind, info.name, defaults);
    return object ? "" : "no object";
  });
  if (!object) return report;
  switch (info.kind) {
    case Kind::Filter: filter_contract(c, dynamic_cast<const Filter&>(*object)); break;
    case Kind::Detector: detector_contract(c, dynamic_cast<const Detector&>(*object)); break;
    case Kind::Descriptor: descriptor_contract(c, dynamic_cast<const Descriptor&>(*object)); break;
    case Kind::Aligner: aligner_contract(c, dynamic_cast<const Aligner&>(*object)); break;
    case Kind::Refiner: refiner_contract(c, dynamic_cast<const Refiner&>(*object)); break;
    case Kind::Source: break;
  }
  return report;
}

}  // namespace reglab
