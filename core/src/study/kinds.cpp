// The experiment kinds (DESIGN 6) and the frame cache they share. To add a kind,
// derive from StudyKind and add it to kinds() at the bottom.
#include <sys/resource.h>

#include <chrono>
#include <future>
#include <cmath>
#include <random>

#include "reglab/cloud.hpp"
#include "reglab/input_output.hpp"
#include "reglab/matching.hpp"
#include "reglab/metrics.hpp"
#include "reglab/sequence.hpp"
#include "reglab/threads.hpp"
#include "study_internal.hpp"

using nlohmann::json;

namespace reglab {

StudyCache::StudyCache() : impl_(std::make_unique<Impl>()) {}
StudyCache::~StudyCache() = default;

namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }


// Two entries of one cache map, computed (concurrently when both are missing) and
// kept. Values are (result, seconds); the computations never touch the map.
template <class V, class FA, class FB>
std::pair<V, V> cached_pair(std::map<std::string, V>& map, const std::string& ka, const std::string& kb, FA fa,
                            FB fb) {
  const bool has_a = map.count(ka) > 0, has_b = map.count(kb) > 0;
  if (!has_a && !has_b && ka != kb) {
    auto r = run_both(fa, fb);
    map[ka] = r.first;
    map[kb] = r.second;
  } else {
    if (!has_a) map[ka] = fa();
    if (!map.count(kb)) map[kb] = fb();
  }
  return {map.at(ka), map.at(kb)};
}

template <class F>
auto timed(F f) {
  const auto t0 = Clock::now();
  auto v = f();
  return std::make_pair(std::move(v), seconds_since(t0));
}

const Frame& raw_frame(const DataEntry& d, size_t index, const Registry& registry, StudyCache& cache) {
  auto& raw = cache.impl_->raw[d.id];
  if (raw.frames.size() <= index) {
    auto src = registry.create<Source>(d.source.plugin, d.source.params);
    // sources stream: read from the start up to `index`, keeping every frame read
    std::vector<Frame> frames;
    while (frames.size() <= index) {
      std::optional<Frame> f = src->next();
      if (!f)
        throw InputError("data '" + d.label + "' ended after " + std::to_string(frames.size()) + " frames, before frame " +
                             std::to_string(index),
                         "give the source more frames or lower max_pairs", d.where);
      frames.push_back(std::move(*f));
    }
    raw.frames = std::move(frames);
  }
  return raw.frames[index];
}

Eigen::Vector3d centroid(const Cloud& c) {
  Eigen::Vector3d s = Eigen::Vector3d::Zero();
  size_t n = 0;
  for (const auto& p : c.points)
    if (std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z)) {
      s += Eigen::Vector3d(p.x, p.y, p.z);
      ++n;
    }
  return n ? Eigen::Vector3d(s / static_cast<double>(n)) : Eigen::Vector3d::Zero();
}

// The transform as a similarity of the frame it moves: rotations and scaling are
// about the cloud's centroid (a rotation about the camera would also translate
// the scene by metres); translations go in a seeded random direction.
Eigen::Affine3d transform_matrix(const TransformSpec& t, const Cloud& cloud, unsigned long long seed) {
  Eigen::Affine3d A = Eigen::Affine3d::Identity();
  const Eigen::Vector3d c = centroid(cloud);
  switch (t.type) {
    case TransformSpec::Type::None:
      break;
    case TransformSpec::Type::Rotate:
      A = Eigen::Translation3d(c) * Eigen::AngleAxisd(t.degrees * M_PI / 180.0, t.axis) * Eigen::Translation3d(-c);
      break;
    case TransformSpec::Type::Translate: {
      std::mt19937_64 rng(seed);
      std::normal_distribution<double> n(0, 1);
      Eigen::Vector3d dir(n(rng), n(rng), n(rng));
      if (dir.norm() < 1e-12) dir = Eigen::Vector3d::UnitX();
      A = Eigen::Translation3d(dir.normalized() * t.distance_m);
      break;
    }
    case TransformSpec::Type::Scale:
      A = Eigen::Translation3d(c) * Eigen::Scaling(t.factor) * Eigen::Translation3d(-c);
      break;
  }
  return A;
}

Cloud::Ptr apply(const Cloud& in, const Eigen::Affine3d& A) {
  Cloud::Ptr out(new Cloud(in));
  const Eigen::Matrix3d R = A.linear() / std::cbrt(A.linear().determinant());  // rotation part for normals
  for (auto& p : out->points) {
    const Eigen::Vector3d q = A * Eigen::Vector3d(p.x, p.y, p.z);
    p.x = static_cast<float>(q.x());
    p.y = static_cast<float>(q.y());
    p.z = static_cast<float>(q.z());
    const Eigen::Vector3d nn = R * Eigen::Vector3d(p.normal_x, p.normal_y, p.normal_z);
    p.normal_x = static_cast<float>(nn.x());
    p.normal_y = static_cast<float>(nn.y());
    p.normal_z = static_cast<float>(nn.z());
  }
  return out;
}

double voxel_leaf(const PipelineSpec& p) {
  for (const auto& f : p.preprocess)
    if (f.plugin == "voxel_grid" && f.params.has("leaf")) {
      const Length l = f.params.length("leaf");
      if (!l.in_resolution) return l.value;
    }
  return 0;
}

std::string preprocess_key(const PipelineSpec& p) {
  std::string k;
  for (const auto& f : p.preprocess) {
    k += f.plugin + "{";
    for (const auto& [n, v] : f.params.values()) k += n + "=" + value_to_string(v) + ";";
    k += "}";
  }
  return hash_hex(k);
}

std::string stage_key(const std::optional<StageSpec>& s) {
  if (!s) return "-";
  std::string k = s->plugin + "{";
  for (const auto& [n, v] : s->params.values())
    if (n != "threads") k += n + "=" + value_to_string(v) + ";";
  return k + "}";
}

// The worker's one object for this stage configuration (created on first use).
template <class T>
std::shared_ptr<T> plugin_object(const StageSpec& stage, const Registry& registry, StudyCache& cache) {
  std::string key = std::string(to_string(T::kind)) + ":" + stage.plugin + "{";
  for (const auto& [n, v] : stage.params.values()) key += n + "=" + value_to_string(v) + ";";
  auto& slot = cache.impl_->plugins[key + "}"];
  if (!slot) slot = registry.create<T>(stage.plugin, stage.params);
  return std::dynamic_pointer_cast<T>(slot);
}

// "Nres" lengths range-checked against the frame's resolution before the stage
// runs, as Pipeline does for its own stages: a swept radius of 900res would
// otherwise search for minutes.
void check_lengths(const StageSpec& stage, Kind kind, const Registry& registry, const Frame& f) {
  check_resolved_lengths(registry.require(kind, stage.plugin).info->params, stage.params, cloud_resolution(f),
                         stage.where, stage.plugin);
}

// Peak resident set of this process so far (the worker's, so an upper bound for the cell).
long peak_rss_kb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss;
}

}  // namespace

PairFrames pair_frames(const StudySpec& spec, const Cell& cell, const PipelineSpec& pipeline_spec,
                       const Registry& registry, StudyCache& cache) {
  const DataEntry& d = spec.data[cell.data];
  const ExperimentSpec& e = spec.experiments[cell.experiment];
  const TransformSpec& t = e.transforms[cell.transform];
  const Frame& src_raw = raw_frame(d, cell.source_frame, registry, cache);
  const Frame& tgt_raw = raw_frame(d, cell.target_frame, registry, cache);
  const unsigned long long tseed =
      mix_seed(spec.seed, d.id + "/" + std::to_string(cell.target_frame) + "/" + t.label + "/" + std::to_string(cell.repeat));
  if (!tgt_raw.cloud || !src_raw.cloud)
    throw InputError("data '" + d.label + "' gave a frame without a cloud", "check the source", d.where);
  const Eigen::Affine3d M = transform_matrix(t, *tgt_raw.cloud, tseed);
  PairFrames out;
  out.rigid = t.type != TransformSpec::Type::Scale;
  Eigen::Affine3d gt = Eigen::Affine3d::Identity();
  if (d.pairs == DataEntry::Pairs::Neighbours) {
    if (!src_raw.T_world_frame || !tgt_raw.T_world_frame)
      throw InputError("`pairs: neighbours` needs ground-truth poses, and data '" + d.label + "' has none",
                       "use a source with poses (kinect2 simulate, files with `poses`) or `pairs: moved_copy`", d.where);
    gt = Eigen::Affine3d((tgt_raw.T_world_frame->inverse() * *src_raw.T_world_frame).matrix());
  }
  out.A_target_source = M * gt;
  out.voxel_leaf = voxel_leaf(pipeline_spec);

  const Pipeline pre(pipeline_spec, registry);
  const std::string pk = preprocess_key(pipeline_spec);
  out.source_key = d.id + "/" + std::to_string(cell.source_frame) + "/none/" + pk;
  out.target_key = d.id + "/" + std::to_string(cell.target_frame) + "/" + t.label + "/" + std::to_string(tseed) + "/" + pk;
  const auto pre_side = [&pre](const Frame& f) {
    return timed([&] { return std::shared_ptr<const Frame>(std::make_shared<const Frame>(pre.preprocess(f))); });
  };
  const auto [sp, tp] = cached_pair(
      cache.impl_->preprocessed, out.source_key, out.target_key, [&] { return pre_side(src_raw); },
      [&] {
        // the copy is moved first and preprocessed after, so a voxel grid resamples it
        Frame moved = tgt_raw;
        moved.cloud = apply(*tgt_raw.cloud, M);
        return pre_side(moved);
      });
  const auto& src = sp.first;
  const auto& tgt = tp.first;
  const double s_src = sp.second, s_tgt = tp.second;
  out.preprocess_s = std::max(s_src, s_tgt);
  // One value for the pair, as everywhere (DESIGN 4): here the untransformed source
  // frame's. The moved copy is the same scan resampled, so its measured value
  // differs only by resampling noise; taking the source's lets the source side's
  // key points and descriptors be computed once and reused by every transform of
  // that frame (a pair mean would differ per transform and defeat the cache).
  const double res = src->resolution;
  auto s = std::make_shared<Frame>(*src);
  auto g = std::make_shared<Frame>(*tgt);
  s->resolution = g->resolution = res;
  out.source = s;
  out.target = g;
  return out;
}

namespace {

std::string res_key(const Frame& f) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.9g", f.resolution);
  return buf;
}

// Key points of both sides (cached on frame, resolution and detector configuration).
std::pair<std::pair<std::shared_ptr<const Keypoints>, double>, std::pair<std::shared_ptr<const Keypoints>, double>>
keypoints_pair(const PairFrames& pf, const StageSpec& detector, const Registry& registry, StudyCache& cache) {
  const auto det = plugin_object<Detector>(detector, registry, cache);
  const auto side = [&](const Frame& f) {
    check_lengths(detector, Kind::Detector, registry, f);
    return timed([&] {
      try {
        return std::shared_ptr<const Keypoints>(std::make_shared<const Keypoints>(det->detect(f)));
      } catch (const InputError& e) {
        if (!e.where().file.empty()) throw;
        throw InputError(e.message(), e.fix(), detector.where);
      }
    });
  };
  const std::string d = "/" + stage_key(detector);
  return cached_pair(
      cache.impl_->keypoints, pf.source_key + "/" + res_key(*pf.source) + d,
      pf.target_key + "/" + res_key(*pf.target) + d, [&] { return side(*pf.source); },
      [&] { return side(*pf.target); });
}

// Descriptors of both sides' key points (cached on frame, resolution, detector and
// descriptor configuration): one descriptor object per configuration, and each
// side described once per worker, so the untransformed source side serves every
// transform of its frame.
using KeypointsPair =
    std::pair<std::pair<std::shared_ptr<const Keypoints>, double>, std::pair<std::shared_ptr<const Keypoints>, double>>;
std::pair<std::pair<std::shared_ptr<const Descriptors>, double>, std::pair<std::shared_ptr<const Descriptors>, double>>
descriptors_pair(const PairFrames& pf, const KeypointsPair& kp, const StageSpec& detector, const StageSpec& descriptor,
                 const Registry& registry, StudyCache& cache) {
  const auto desc = plugin_object<Descriptor>(descriptor, registry, cache);
  const std::string dk = "/" + stage_key(detector) + "/" + stage_key(descriptor);
  const auto side = [&](const Frame& f, const Keypoints& k) {
    check_lengths(descriptor, Kind::Descriptor, registry, f);
    return timed([&] {
      try {
        return std::shared_ptr<const Descriptors>(std::make_shared<const Descriptors>(desc->describe(f, k)));
      } catch (const InputError& e) {
        if (!e.where().file.empty()) throw;
        throw InputError(e.message(), e.fix(), descriptor.where);
      }
    });
  };
  return cached_pair(
      cache.impl_->descriptors, pf.source_key + "/" + res_key(*pf.source) + dk,
      pf.target_key + "/" + res_key(*pf.target) + dk, [&] { return side(*pf.source, *kp.first.first); },
      [&] { return side(*pf.target, *kp.second.first); });
}

// Detection and description of both sides through the pipeline (cached on frame,
// resolution, detector and descriptor configuration).
std::pair<std::shared_ptr<const PreparedFrame>, std::shared_ptr<const PreparedFrame>> features_pair(
    const PairFrames& pf, const Pipeline& pipeline, const Registry& registry, StudyCache& cache) {
  const PipelineSpec& spec = pipeline.spec();
  if (spec.aligner && spec.detector && spec.descriptor && spec.coarse_preprocess.empty()) {
    // the coarse stages see the preprocessed frame itself: the key points and
    // descriptors the repeatability and matching cells computed on the same frames
    // are the ones Pipeline::features would compute (same plugins, frame, resolution)
    const auto kp = keypoints_pair(pf, *spec.detector, registry, cache);
    const auto d = descriptors_pair(pf, kp, *spec.detector, *spec.descriptor, registry, cache);
    const auto make = [&](const std::shared_ptr<const Frame>& f, const auto& k, const auto& dd) {
      auto p = std::make_shared<PreparedFrame>();
      p->frame = *f;
      p->coarse = *f;
      p->keypoints = *k.first;
      p->descriptors = *dd.first;
      p->preprocess_s = pf.preprocess_s;
      p->detect_s = k.second;
      p->describe_s = dd.second;
      return std::shared_ptr<const PreparedFrame>(p);
    };
    return {make(pf.source, kp.first, d.first), make(pf.target, kp.second, d.second)};
  }
  const std::string d = "/" + stage_key(pipeline.spec().detector) + "/" + stage_key(pipeline.spec().descriptor);
  const auto side = [&](const Frame& f) {
    return timed([&] {
      auto p = std::make_shared<PreparedFrame>(pipeline.features(f, f.resolution));
      p->preprocess_s = pf.preprocess_s;
      return std::shared_ptr<const PreparedFrame>(p);
    });
  };
  const auto r = cached_pair(
      cache.impl_->features, pf.source_key + "/" + res_key(*pf.source) + d,
      pf.target_key + "/" + res_key(*pf.target) + d, [&] { return side(*pf.source); },
      [&] { return side(*pf.target); });
  return {r.first.first, r.second.first};
}

std::vector<Eigen::Vector3f> mapped(const std::vector<Eigen::Vector3f>& pts, const Eigen::Affine3d& A) {
  std::vector<Eigen::Vector3f> out;
  out.reserve(pts.size());
  for (const auto& p : pts) out.push_back((A * p.cast<double>()).cast<float>());
  return out;
}

Cloud::Ptr mapped_cloud(const Cloud& c, const Eigen::Affine3d& A) { return apply(c, A); }

void need(const ExperimentSpec& e, const std::string& file, const std::vector<std::string>& stages) {
  for (const PipelineSpec& p : e.pipelines)
    for (const auto& s : stages) {
      const bool has = s == "detector" ? p.detector.has_value()
                       : s == "descriptor" ? p.descriptor.has_value()
                       : s == "aligner" ? p.aligner.has_value()
                                        : p.refiner.has_value();
      if (!has)
        throw InputError("kind '" + e.kind + "' needs a " + s + ", and pipeline '" + p.name + "' has none",
                         "add a " + s + " to the matrix base or its list", e.where.file.empty() ? Location{file} : e.where);
    }
}

void no_scale(const ExperimentSpec& e) {
  for (const auto& t : e.transforms)
    if (t.type == TransformSpec::Type::Scale)
      throw InputError("kind '" + e.kind + "' measures rigid registration; a scale transform has no rigid ground truth",
                       "use scale only in repeatability experiments", t.where);
}

// ---- repeatability -------------------------------------------------------------
class RepeatabilityKind : public StudyKind {
 public:
  std::string name() const override { return "repeatability"; }
  bool uses_stage(const std::string& s) const override { return s == "detector"; }
  void validate(const ExperimentSpec& e, const StudySpec&, const std::string& file) const override {
    need(e, file, {"detector"});
    if (e.sweep && e.sweep->stage != "detector")
      throw InputError("a repeatability experiment only runs the detector; the sweep is over " + e.sweep->path(),
                       "sweep a detector parameter, or remove the sweep (the curve is over eps)", e.sweep->where);
  }
  json config(const ExperimentSpec& e) const override { return {{"max_eps", e.max_eps}, {"eps_steps", e.eps_steps}}; }
  double estimate_seconds(const StudySpec&, const Cell&) const override { return 0.6; }
  std::string figure_metric() const override { return "repeatability"; }
  std::string figure_ylabel() const override { return "repeatability |RK|/|K|"; }
  std::string figure_xlabel(const std::string&) const override { return "distance threshold eps (cm)"; }

  CellResult run(const CellInput& in) const override {
    CellResult r;
    const PairFrames pf = pair_frames(in.spec, in.cell, in.pipeline, in.registry, in.cache);
    const auto kp = keypoints_pair(pf, *in.pipeline.detector, in.registry, in.cache);
    const auto& ks = kp.first.first;
    const auto& kt = kp.second.first;
    const double ds = kp.first.second, dt = kp.second.second;
    // target key points (and the overlap cloud) back in source coordinates: one
    // formula for rigid and scaled copies; T_gt is then the identity
    const Eigen::Affine3d back = pf.A_target_source.inverse();
    const auto tk = mapped(kt->positions, back);
    Cloud::Ptr overlap_cloud;
    OverlapRestriction overlap;
    if (in.spec.data[in.cell.data].pairs == DataEntry::Pairs::Neighbours) {
      overlap_cloud = mapped_cloud(*pf.target->cloud, back);
      overlap.target = overlap_cloud.get();
      overlap.distance = pf.voxel_leaf > 0 ? pf.voxel_leaf : 2 * pf.source->resolution;
    }
    const auto curve = repeatability_curve(ks->positions, tk, Eigen::Isometry3d::Identity(), in.experiment.max_eps,
                                           in.experiment.eps_steps, overlap);
    const auto at = repeatability(ks->positions, tk, Eigen::Isometry3d::Identity(), in.experiment.max_eps, overlap);
    for (const auto& [eps, v] : curve) r.rows.push_back({"repeatability", eps, v});
    r.rows.push_back({"keypoints_source", std::nullopt, static_cast<double>(ks->size())});
    r.rows.push_back({"keypoints_target", std::nullopt, static_cast<double>(kt->size())});
    r.rows.push_back({"keypoints_considered", std::nullopt, static_cast<double>(at.considered)});
    r.timings_s = {{"preprocess", pf.preprocess_s}, {"detect", std::max(ds, dt)}};
    r.ok = true;
    return r;
  }
};

// ---- matching ------------------------------------------------------------------
class MatchingKind : public StudyKind {
 public:
  std::string name() const override { return "matching"; }
  bool uses_stage(const std::string& s) const override { return s == "detector" || s == "descriptor"; }
  void validate(const ExperimentSpec& e, const StudySpec&, const std::string& file) const override {
    need(e, file, {"detector", "descriptor"});
    no_scale(e);
    if (e.sweep && e.sweep->stage != "detector" && e.sweep->stage != "descriptor")
      throw InputError("a matching experiment runs detector and descriptor only; the sweep is over " + e.sweep->path(),
                       "sweep a detector or descriptor parameter", e.sweep->where);
    if (e.tau <= 0)
      for (const auto& p : e.pipelines)
        if (voxel_leaf(p) <= 0)
          throw InputError("matching needs tau: pipeline '" + p.name + "' has no metric voxel_grid leaf to take 2 x leaf from",
                           "give `tau: 2cm`", e.where);
  }
  json config(const ExperimentSpec& e) const override { return {{"tau", e.tau}}; }
  double estimate_seconds(const StudySpec&, const Cell&) const override { return 1.0; }
  std::string figure_metric() const override { return "success_rate"; }
  std::string figure_ylabel() const override { return "matching success rate"; }
  std::string figure_xlabel(const std::string& p) const override { return p.empty() ? "cell" : p + " (cm)"; }

  CellResult run(const CellInput& in) const override {
    CellResult r;
    const PairFrames pf = pair_frames(in.spec, in.cell, in.pipeline, in.registry, in.cache);
    const auto kp = keypoints_pair(pf, *in.pipeline.detector, in.registry, in.cache);
    const auto& ks = kp.first.first;
    const auto& kt = kp.second.first;
    const double ds = kp.first.second, dt = kp.second.second;
    const auto described = descriptors_pair(pf, kp, *in.pipeline.detector, *in.pipeline.descriptor, in.registry, in.cache);
    const Descriptors& dsrc = *described.first.first;
    const Descriptors& dtgt = *described.second.first;
    const double describe_s = std::max(described.first.second, described.second.second);
    const auto t0 = Clock::now();
    // nearest neighbour in descriptor space, as PCL's CorrespondenceEstimation the paper used
    MatchOptions mo;
    const auto corr = match(dsrc, dtgt, mo);
    const double match_s = seconds_since(t0);
    const double tau = in.experiment.tau > 0 ? in.experiment.tau : 2 * pf.voxel_leaf;
    const Eigen::Isometry3d T(pf.A_target_source.matrix());
    const SuccessRate sr = correspondence_success(corr, ks->positions, kt->positions, T, tau);
    r.rows.push_back({"success_rate", in.cell.x, sr.rate});
    r.rows.push_back({"correct", in.cell.x, static_cast<double>(sr.correct)});
    r.rows.push_back({"correspondences", in.cell.x, static_cast<double>(sr.total)});
    r.rows.push_back({"keypoints_source", std::nullopt, static_cast<double>(ks->size())});
    r.rows.push_back({"keypoints_target", std::nullopt, static_cast<double>(kt->size())});
    r.timings_s = {{"preprocess", pf.preprocess_s}, {"detect", std::max(ds, dt)}, {"describe", describe_s},
                   {"match", match_s}};
    r.ok = true;
    return r;
  }
};

// ---- alignment -----------------------------------------------------------------
class AlignmentKind : public StudyKind {
 public:
  std::string name() const override { return "alignment"; }
  bool uses_stage(const std::string&) const override { return true; }
  void validate(const ExperimentSpec& e, const StudySpec&, const std::string&) const override { no_scale(e); }
  json config(const ExperimentSpec&) const override { return json::object(); }
  double estimate_seconds(const StudySpec&, const Cell&) const override { return 2.0; }
  std::string figure_metric() const override { return "rmse"; }
  std::string figure_ylabel() const override { return "misalignment RMSE (cm)"; }
  std::string figure_xlabel(const std::string& p) const override { return p.empty() ? "cell" : p + " (cm)"; }

  CellResult run(const CellInput& in) const override {
    CellResult r;
    const PairFrames pf = pair_frames(in.spec, in.cell, in.pipeline, in.registry, in.cache);
    const Pipeline pipeline(in.pipeline, in.registry);
    const auto [s, t] = features_pair(pf, pipeline, in.registry, in.cache);
    const PairResult pr = pipeline.register_prepared(*s, *t);
    const Eigen::Isometry3d T_gt(pf.A_target_source.matrix());
    const Misalignment m = misalignment(*pf.source->cloud, pr.T_target_source, T_gt);
    const auto x = in.cell.x;
    r.rows.push_back({"rmse", x, m.rmse});
    r.rows.push_back({"mse", x, m.mse});
    r.rows.push_back({"rre_deg", x, rotation_error_deg(pr.T_target_source, T_gt)});
    r.rows.push_back({"rte_m", x, translation_error_m(pr.T_target_source, T_gt)});
    r.rows.push_back({"success", x, registration_success(pr.T_target_source, T_gt) ? 1.0 : 0.0});
    r.rows.push_back({"converged", x, pr.converged ? 1.0 : 0.0});  // verdict ok
    r.verdict = to_string(pr.verdict);
    r.rows.push_back({"fitness", x, pr.fitness});
    r.rows.push_back({"inlier_rmse", x, pr.inlier_rmse});
    if (pr.align) r.rows.push_back({"coarse_inliers", x, static_cast<double>(pr.align->inliers.size())});
    r.timings_s = pr.timings_s;
    r.ok = true;
    return r;
  }
};

// ---- sequence ------------------------------------------------------------------
// Experiment 4 (DESIGN 6b): a 360-degree sequence registered view after view by the
// sequence module (run_sequence), against the ground-truth poses. The paper's 2 x 2
// is the matrix's refiners x this kind's `coarse: [true, false]`. Odometry does not
// depend on loop closure (the pose graph is solved after the last view), so one run
// with loop closure gives both: rows without a suffix are the odometry alone (loop
// closure off), rows ending in "_loop" are after the pose graph.

// A source over frames already read and preprocessed (the worker's cache), so the
// cells of one sequence read and preprocess every view once per worker.
class PreparedSequence : public Source {
 public:
  explicit PreparedSequence(std::vector<std::shared_ptr<const Frame>> frames) : frames_(std::move(frames)) {}
  std::optional<Frame> next() override {
    if (at_ >= frames_.size()) return std::nullopt;
    return *frames_[at_++];  // the cloud is shared read-only (Cloud::ConstPtr)
  }
  std::optional<size_t> size() const override { return frames_.size(); }

 private:
  std::vector<std::shared_ptr<const Frame>> frames_;
  size_t at_ = 0;
};

// The data entry's frames after the pipeline's preprocessing, cached under the keys
// the pair kinds use for an untransformed frame; the seconds are the sum of the
// preprocessing times (counted once, when computed).
std::pair<std::vector<std::shared_ptr<const Frame>>, double> sequence_frames(const DataEntry& d,
                                                                             const PipelineSpec& p,
                                                                             const Registry& registry,
                                                                             StudyCache& cache) {
  auto& map = cache.impl_->preprocessed;
  const std::string pk = preprocess_key(p);
  const auto key = [&](size_t i) { return d.id + "/" + std::to_string(i) + "/none/" + pk; };
  bool cached = true;
  for (size_t i = 0; i < d.frames && cached; ++i) cached = map.count(key(i)) > 0;
  if (!cached) {
    const Pipeline pre(p, registry);
    // sources stream: the raw frames are not kept, only their preprocessed clouds
    auto src = registry.create<Source>(d.source.plugin, d.source.params);
    for (size_t i = 0; i < d.frames; ++i) {
      std::optional<Frame> f = src->next();
      if (!f)
        throw InputError("data '" + d.label + "' ended after " + std::to_string(i) + " of " +
                             std::to_string(d.frames) + " frames",
                         "give the source more frames or lower max_pairs", d.where);
      if (!f->cloud || count_finite(*f->cloud) == 0)
        throw InputError("frame " + std::to_string(i) + " of data '" + d.label + "' has no points",
                         "remove the empty frame from the sequence or fix its source", d.where);
      if (!map.count(key(i)))
        map[key(i)] = timed([&] { return std::shared_ptr<const Frame>(std::make_shared<const Frame>(pre.preprocess(*f))); });
    }
  }
  std::vector<std::shared_ptr<const Frame>> frames;
  double seconds = 0;
  for (size_t i = 0; i < d.frames; ++i) {
    frames.push_back(map.at(key(i)).first);
    seconds += map.at(key(i)).second;
  }
  return {frames, seconds};
}

class SequenceKind : public StudyKind {
 public:
  std::string name() const override { return "sequence"; }
  // the coarse stages register the odometry (with coarse alignment) and the loop candidates
  bool uses_stage(const std::string&) const override { return true; }
  void validate(const ExperimentSpec& e, const StudySpec&, const std::string& file) const override {
    for (const auto& t : e.transforms)
      if (t.type != TransformSpec::Type::None)
        throw InputError("a sequence is registered as recorded: kind 'sequence' takes no transforms (" + t.label + ")",
                         "remove `transforms` from the sequence experiment", t.where);
    if (e.sweep)
      throw InputError("the sequence kind's curve is over the views; it takes no sweep",
                       "remove the sweep, or list the variants as pipelines in the matrix", e.sweep->where);
    need(e, file, {"refiner"});
    if (std::find(e.coarse.begin(), e.coarse.end(), true) != e.coarse.end())
      need(e, file, {"detector", "descriptor", "aligner"});
  }
  json config(const ExperimentSpec& e) const override {
    return {{"loop_closure", e.loop_closure}, {"odometry", e.odometry}};
  }
  std::vector<Variant> variants(const ExperimentSpec& e) const override {
    std::vector<Variant> v;
    for (const bool c : e.coarse) v.push_back({c ? "coarse" : "no coarse", {{"coarse", c}}});
    return v;
  }
  double estimate_seconds(const StudySpec& spec, const Cell& cell) const override {
    return 0.5 * static_cast<double>(spec.data[cell.data].frames);  // per view, 2 cm voxel, 2 cores
  }
  std::string figure_metric() const override { return "cumulative_error"; }
  std::string figure_ylabel() const override { return "cumulative error (cm)"; }
  std::string figure_xlabel(const std::string&) const override { return "view"; }

  CellResult run(const CellInput& in) const override {
    CellResult r;
    const DataEntry& d = in.spec.data[in.cell.data];
    const auto [frames, preprocess_s] = sequence_frames(d, in.pipeline, in.registry, in.cache);
    PipelineSpec ps = in.pipeline;
    ps.preprocess.clear();  // the frames come preprocessed; the sequence measures their resolution
    const Pipeline pipeline(ps, in.registry);
    SequenceOptions so;
    so.coarse = in.experiment.coarse.at(in.cell.variant);
    so.loop_closure = in.experiment.loop_closure;
    so.odometry = in.experiment.odometry == "frame-to-model" ? OdometryMode::FrameToModel : OdometryMode::FrameToFrame;
    PreparedSequence source(frames);
    const SequenceResult sr = run_sequence(so, source, pipeline, in.registry);
    if (!sr.odometry_metrics || !sr.metrics)
      throw InputError("data '" + d.label + "' has no ground-truth poses, which the sequence kind measures against",
                       "use a source with poses (kinect2 simulate, files with `poses`)", d.where);
    const auto add = [&](const TrajectoryMetrics& m, const std::string& suffix) {
      for (size_t k = 0; k < m.cumulative_error_m.size(); ++k) {
        r.rows.push_back({"cumulative_error" + suffix, static_cast<double>(k), m.cumulative_error_m[k]});
        r.rows.push_back({"rotation_error_deg" + suffix, static_cast<double>(k), m.rotation_error_deg[k]});
      }
      double max_error = 0;
      for (double e : m.cumulative_error_m) max_error = std::max(max_error, e);
      r.rows.push_back({"max_cumulative_error_m" + suffix, std::nullopt, max_error});
      r.rows.push_back({"final_drift_m" + suffix, std::nullopt, m.final_drift_m});
      r.rows.push_back({"final_rotation_drift_deg" + suffix, std::nullopt, m.final_rotation_drift_deg});
      r.rows.push_back({"ate_rmse_m" + suffix, std::nullopt, m.ate_rmse_m});
      r.rows.push_back({"rpe_translation_rmse_m" + suffix, std::nullopt, m.rpe_translation_rmse_m});
      r.rows.push_back({"rpe_rotation_rmse_deg" + suffix, std::nullopt, m.rpe_rotation_rmse_deg});
    };
    add(*sr.odometry_metrics, "");
    if (so.loop_closure) add(*sr.metrics, "_loop");
    size_t loops = 0;
    for (const auto& e : sr.edges) loops += e.kind == EdgeKind::Loop && e.active;
    double views_s = 0, loop_s = 0;
    for (const auto& v : sr.views) {
      views_s += v.seconds;
      loop_s += v.loop_seconds;
    }
    r.rows.push_back({"views", std::nullopt, static_cast<double>(sr.views.size())});
    r.rows.push_back({"failures", std::nullopt, static_cast<double>(sr.failures)});
    r.rows.push_back({"keyframes", std::nullopt, static_cast<double>(sr.keyframes)});
    r.rows.push_back({"loop_edges", std::nullopt, static_cast<double>(loops)});
    // seconds are timings, never rows: rows are the numbers a re-run must reproduce
    r.timings_s = {{"preprocess", preprocess_s},
                   {"odometry", views_s - loop_s},
                   {"loop_closure", loop_s},
                   {"pose_graph_and_model", std::max(0.0, sr.seconds - views_s)}};
    r.ok = true;
    return r;
  }
};

// The table of kinds: one line per kind.
const std::vector<std::unique_ptr<StudyKind>>& kinds() {
  static const std::vector<std::unique_ptr<StudyKind>> k = [] {
    std::vector<std::unique_ptr<StudyKind>> v;
    v.push_back(std::make_unique<RepeatabilityKind>());
    v.push_back(std::make_unique<MatchingKind>());
    v.push_back(std::make_unique<AlignmentKind>());
    v.push_back(std::make_unique<SequenceKind>());
    return v;
  }();
  return k;
}

}  // namespace

const StudyKind* find_kind(const std::string& name) {
  for (const auto& k : kinds())
    if (k->name() == name) return k.get();
  return nullptr;
}

std::vector<std::string> kind_names() {
  std::vector<std::string> v;
  for (const auto& k : kinds()) v.push_back(k->name());
  return v;
}

CellResult run_cell(const StudySpec& spec, const Cell& cell, const Registry& registry, StudyCache& cache) {
  const auto t0 = Clock::now();
  CellResult r;
  try {
    const PipelineSpec p = cell_pipeline(spec, cell, registry);
    const ExperimentSpec& e = spec.experiments[cell.experiment];
    r = find_kind(e.kind)->run({spec, e, cell, p, registry, cache});
  } catch (const std::exception& ex) {
    r = CellResult{};
    r.ok = false;
    r.reason = ex.what();
  }
  r.seconds = seconds_since(t0);
  r.peak_rss_kb = peak_rss_kb();
  return r;
}

}  // namespace reglab
