#include "reglab/engine/pipeline.hpp"

#include <spdlog/spdlog.h>
#include <yaml-cpp/yaml.h>

#include <chrono>
#include <cstring>
#include <future>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "reglab/cloud.hpp"
#include "reglab/input_output.hpp"
#include "reglab/metrics.hpp"
#include "reglab/threads.hpp"
#include "reglab/yaml_util.hpp"
#include "clock.hpp"

namespace fs = std::filesystem;

namespace reglab {

namespace {

const std::vector<std::string> kTopKeys = {"reglab",  "name",    "preprocess", "coarse_preprocess", "detector",
                                           "descriptor", "aligner", "refiner",  "plugin_paths"};

std::vector<StageSpec> parse_filters(const YAML::Node& v, const char* key, const std::string& file,
                                     const Registry& registry);

StageSpec parse_stage(const YAML::Node& node, Kind kind, const std::string& file, const Registry& registry) {
  const Location where = yaml_location(file, node);
  std::string plugin;
  YAML::Node params;
  if (node.IsScalar()) {
    plugin = node.Scalar();
  } else if (node.IsMap() && node.size() == 1) {
    auto it = node.begin();
    plugin = it->first.Scalar();
    params = it->second;
  } else {
    throw InputError(std::string("a ") + to_string(kind) + " stage must name one plugin",
                     "write e.g. `" + std::string(to_string(kind)) + ": {name: {param: value}}`", where);
  }
  const Location plugin_where = node.IsMap() ? yaml_location(file, node.begin()->first) : where;
  const PluginEntry& entry = registry.require(kind, plugin, plugin_where);
  StageSpec stage{plugin, entry.info->params.defaults(), plugin_where};
  if (params && !params.IsNull()) {
    if (!params.IsMap())
      throw InputError("the parameters of '" + plugin + "' must be a map",
                       "write `" + plugin + ": {key: value}`, or `reglab plugins " + plugin + "` for its keys",
                       yaml_location(file, params));
    read_params(entry.info->params, params, file, plugin, stage.params);
  }
  return stage;
}

std::vector<StageSpec> parse_filters(const YAML::Node& v, const char* key, const std::string& file,
                                     const Registry& registry) {
  if (!v.IsSequence())
    throw InputError(std::string("`") + key + "` must be a list of filters",
                     std::string("write `") + key + ":\\n  - voxel_grid: {leaf: 1cm}`", yaml_location(file, v));
  std::vector<StageSpec> out;
  for (const auto& item : v) out.push_back(parse_stage(item, Kind::Filter, file, registry));
  return out;
}

}  // namespace

PipelineSpec parse_pipeline(const std::string& text, const std::string& file, Registry& registry,
                            const PipelineLoadOptions& options) {
  const YAML::Node root = parse_yaml(text, file);
  if (!root.IsMap())
    throw InputError("a pipeline file must be a YAML map", "start with `reglab: 1` and the stages", {file, 1, 1});
  check_keys(root, kTopKeys, file, "pipeline");
  PipelineSpec spec;
  spec.file = file;
  spec.name = fs::path(file).stem().string();
  if (const auto v = root["reglab"]) {
    if (!v.IsScalar() || v.Scalar() != "1")
      throw InputError("unsupported pipeline format version '" + (v.IsScalar() ? v.Scalar() : "?") + "'",
                       "write `reglab: 1`", yaml_location(file, v));
  }
  if (const auto v = root["name"]) spec.name = scalar(v, file, "name");
  if (const auto v = root["plugin_paths"]) {
    if (!options.allow_plugin_paths)
      throw InputError("this pipeline adds plugin paths, which would load and run code from them",
                       "pass --allow-pipeline-plugin-paths if you trust it, or remove `plugin_paths`",
                       yaml_location(file, v));
    for (const auto& item : string_list(v, file, "plugin_paths")) {
      fs::path p(item);
      if (p.is_relative()) p = fs::path(file).parent_path() / p;
      spec.plugin_paths.push_back(p.string());
      registry.add_directory(p.string());
    }
  }
  if (const auto v = root["preprocess"]) spec.preprocess = parse_filters(v, "preprocess", file, registry);
  if (const auto v = root["coarse_preprocess"])
    spec.coarse_preprocess = parse_filters(v, "coarse_preprocess", file, registry);
  if (const auto v = root["detector"]) spec.detector = parse_stage(v, Kind::Detector, file, registry);
  if (const auto v = root["descriptor"]) spec.descriptor = parse_stage(v, Kind::Descriptor, file, registry);
  if (const auto v = root["aligner"]) spec.aligner = parse_stage(v, Kind::Aligner, file, registry);
  if (const auto v = root["refiner"]) spec.refiner = parse_stage(v, Kind::Refiner, file, registry);

  const bool d = spec.detector.has_value(), f = spec.descriptor.has_value(), a = spec.aligner.has_value();
  if (!spec.coarse_preprocess.empty() && !a)
    throw InputError("`coarse_preprocess` prepares the cloud of the coarse stages, and the pipeline has none",
                     "add `detector`, `descriptor` and `aligner`, or remove `coarse_preprocess`",
                     yaml_location(file, root["coarse_preprocess"]));
  if ((d || f || a) && !(d && f && a)) {
    const char* missing = !d ? "detector" : !f ? "descriptor" : "aligner";
    throw InputError(std::string("coarse alignment needs a detector, a descriptor and an aligner; `") + missing +
                         "` is missing",
                     std::string("add a `") + missing + "` stage, or remove the coarse stages to refine only",
                     {file, 1, 1});
  }
  if (!a && !spec.refiner.has_value())
    throw InputError("the pipeline has neither coarse alignment nor a refiner",
                     "add `detector`, `descriptor` and `aligner`, or a `refiner`", {file, 1, 1});
  return spec;
}

PipelineSpec load_default_pipeline(Registry& registry) {
  return parse_pipeline(default_pipeline_yaml(), kDefaultPipelineName, registry);
}

PipelineSpec load_pipeline(const std::string& file, Registry& registry, const PipelineLoadOptions& options) {
  return parse_pipeline(read_text_file(file), file, registry, options);
}

// ---- running ---------------------------------------------------------------

namespace {
// The plugin object of an optional stage, and its parameter table from the registry.
template <class Interface>
void create_stage(const std::optional<StageSpec>& stage, const Registry& registry, std::shared_ptr<Interface>& object,
                  ParamTable& table) {
  if (!stage) return;
  object = registry.create<Interface>(stage->plugin, stage->params);
  table = registry.require(Interface::kind, stage->plugin).info->params;
}
}  // namespace

Pipeline::Pipeline(const PipelineSpec& spec, const Registry& registry) : spec_(spec) {
  for (const auto& s : spec.preprocess) {
    filters_.push_back(registry.create<Filter>(s.plugin, s.params));
    filter_tables_.push_back(registry.require(Kind::Filter, s.plugin).info->params);
  }
  for (const auto& s : spec.coarse_preprocess) {
    coarse_filters_.push_back(registry.create<Filter>(s.plugin, s.params));
    coarse_filter_tables_.push_back(registry.require(Kind::Filter, s.plugin).info->params);
  }
  create_stage(spec.detector, registry, detector_, detector_table_);
  create_stage(spec.descriptor, registry, descriptor_, descriptor_table_);
  create_stage(spec.aligner, registry, aligner_, aligner_table_);
  create_stage(spec.refiner, registry, refiner_, refiner_table_);
}

namespace {
// An InputError a plugin raises without a location gets the YAML position of its stage.
template <class F>
auto at_stage(const StageSpec& stage, F f) {
  try {
    return f();
  } catch (const InputError& e) {
    if (!e.where().file.empty()) throw;
    throw InputError(e.message(), e.fix(), stage.where);
  }
}

}  // namespace

namespace {
bool uses_resolution(const StageSpec& stage) {
  for (const auto& [_, value] : stage.params.values())
    if (const auto* l = std::get_if<Length>(&value); l && l->in_resolution) return true;
  return false;
}

// "Nres" can only be range-checked once the resolution is known (a 1e5res radius
// would otherwise search for minutes): before the stage runs.
void check_stage(const std::optional<StageSpec>& stage, const ParamTable& table, double resolution) {
  if (stage && uses_resolution(*stage))
    check_resolved_lengths(table, stage->params, resolution, stage->where, stage->plugin);
}

bool same_positions(const Cloud& a, const Cloud& b) {
  if (a.size() != b.size()) return false;
  for (size_t i = 0; i < a.size(); ++i)
    if (std::memcmp(a[i].data, b[i].data, 3 * sizeof(float)) != 0) return false;
  return true;
}

// The resolution of the last cloud measured: a filter that does not move points
// (normals) leaves a cloud whose resolution is known, and measuring it again (a
// k-d tree over all points) was a tenth of the preprocessing.
struct MeasuredResolution {
  Cloud::ConstPtr cloud;
  double value = 0;
  double of(const Cloud::ConstPtr& c) {
    if (!cloud || !c || (cloud != c && !same_positions(*cloud, *c))) {
      cloud = c;
      value = cloud_resolution(c);
    }
    return value;
  }
};

Frame apply_filters(const Frame& frame, const std::vector<std::shared_ptr<Filter>>& filters,
                    const std::vector<StageSpec>& specs, const std::vector<ParamTable>& tables) {
  Frame f = frame;
  MeasuredResolution measured;
  for (size_t i = 0; i < filters.size(); ++i) {
    // each filter sees its own input measured, not a stale value; one that does not
    // resolve Nres is not given one (it measures itself if it must)
    f.resolution = 0;
    if (uses_resolution(specs[i])) {
      f.resolution = measured.of(f.cloud);
      check_stage(specs[i], tables[i], f.resolution);
    }
    f = at_stage(specs[i], [&] { return filters[i]->apply(f); });
    if (!f.cloud || count_finite(*f.cloud) == 0)
      throw InputError("frame '" + frame.id + "' has no points left after filter '" + specs[i].plugin + "'",
                       "loosen that filter's parameters", specs[i].where);
  }
  f.resolution = measured.of(f.cloud);
  return f;
}

// A few stray points far from the rest inflate the resolution, and with it every
// length in "res": say so, naming the frame (the run goes on; its verdict says
// whether the result stands).
void warn_far_points(const Frame& f) {
  const FarPoints far = far_points(*f.cloud);
  if (far.count == 0) return;
  const Eigen::Vector3d& e = far.rest_extent;
  spdlog::warn("frame '{}': {} of {} points lie far outside the others (which span {} x {} x {}; the farthest is {} "
               "from their median): they pull the resolution up to {}, and every length given in res with it; remove "
               "them in preprocess (range_crop, or statistical_outlier)",
               f.id, far.count, far.finite, fmt_length_m(e.x()), fmt_length_m(e.y()), fmt_length_m(e.z()),
               fmt_length_m(far.farthest), fmt_length_m(f.resolution));
}
}  // namespace

double Pipeline::voxel_leaf() const {
  for (const auto& f : filters_)
    if (const auto leaf = f->voxel_leaf(); leaf && !leaf->in_resolution) return leaf->value;
  return 0;
}

Frame Pipeline::preprocess(const Frame& frame) const {
  Frame f = apply_filters(frame, filters_, spec_.preprocess, filter_tables_);
  warn_far_points(f);
  return f;
}

Frame Pipeline::coarsen(const Frame& preprocessed) const {
  if (coarse_filters_.empty()) return preprocessed;
  return apply_filters(preprocessed, coarse_filters_, spec_.coarse_preprocess, coarse_filter_tables_);
}

namespace {
using timing::Clock;
using timing::seconds_since;

void log_resolved_lengths(const std::optional<StageSpec>& stage, const char* kind, double resolution) {
  if (!stage || !spdlog::should_log(spdlog::level::info)) return;
  for (const auto& [name, value] : stage->params.values())
    if (const auto* l = std::get_if<Length>(&value); l && l->in_resolution)
      spdlog::info("{} {}.{} = {} = {:.4g} m", kind, stage->plugin, name, l->str(), l->metres(resolution));
}

// DESIGN 9: a pose that puts one frame's surfaces where the other camera saw
// empty space is wrong, whatever its fitness (reglab/engine/free_space.hpp).
void check_free_space(PairResult& r, const PreparedFrame& s, const PreparedFrame& t, const Eigen::Isometry3d& T,
                      Verdict& verdict) {
  const double res = r.source.resolution;
  const auto side = [&](const DepthView& view, const char* camera, const Frame& points, const char* which,
                        const Eigen::Isometry3d& T_view_points) {
    if (!points.cloud) return;
    const FreeSpace f = free_space(view, *points.cloud, T_view_points, res);
    r.free_space_violation = std::max(r.free_space_violation, f.fraction());
    spdlog::debug("free space: {} of {} {} points the {} camera sees are in front of its measurements", f.violations,
                  f.seen, which, camera);
    if (verdict == Verdict::failed || f.violations < kFreeSpaceMinViolations || !(f.fraction() > kFreeSpaceMaxFraction))
      return;
    verdict = Verdict::failed;
    r.free_space_failed = true;
    char pct[32];
    std::snprintf(pct, sizeof pct, "%.1f", 100 * f.fraction());
    r.reason = std::string("the pose puts ") + pct + " % of the " + which + "'s points (" +
               std::to_string(f.violations) + " of " + std::to_string(f.seen) + " the " + camera +
               " camera sees) in front of what that camera measured: it saw empty space there, so the pose is wrong" +
               (r.reason.empty() ? std::string() : "; " + r.reason);
  };
  if (t.view) side(*t.view, "target", s.frame, "source", T);
  if (s.view) side(*s.view, "source", t.frame, "target", T.inverse());
}

}  // namespace

PreparedFrame Pipeline::detect_describe(Frame dense, Frame coarse) const {
  PreparedFrame p;
  p.frame = std::move(dense);
  p.coarse = std::move(coarse);
  if (!aligner_) return p;
  check_stage(spec_.detector, detector_table_, p.coarse.resolution);
  check_stage(spec_.descriptor, descriptor_table_, p.coarse.resolution);
  auto t0 = Clock::now();
  p.keypoints = at_stage(*spec_.detector, [&] { return detector_->detect(p.coarse); });
  p.detect_s = seconds_since(t0);
  t0 = Clock::now();
  p.descriptors = at_stage(*spec_.descriptor, [&] { return descriptor_->describe(p.coarse, p.keypoints); });
  p.describe_s = seconds_since(t0);
  return p;
}

PreparedFrame Pipeline::features(const Frame& preprocessed, double resolution, double coarse_resolution) const {
  Frame dense = preprocessed;
  if (resolution > 0) dense.resolution = resolution;
  const auto t0 = Clock::now();
  Frame coarse = aligner_ ? coarsen(dense) : dense;
  if (!coarse_filters_.empty() && coarse_resolution > 0) coarse.resolution = coarse_resolution;
  const double coarsen_s = seconds_since(t0);
  PreparedFrame p = detect_describe(std::move(dense), std::move(coarse));
  p.preprocess_s = coarsen_s;
  return p;
}

PreparedFrame Pipeline::prepare(const Frame& frame, double resolution, double coarse_resolution) const {
  const auto t0 = Clock::now();
  const Frame f = preprocess(frame);
  auto view = shared_depth_view(frame);
  const double preprocess_s = seconds_since(t0);
  PreparedFrame p = features(f, resolution, coarse_resolution);
  p.preprocess_s += preprocess_s;
  p.view = std::move(view);
  return p;
}

// A side with fewer points than registration needs cannot register, and the
// pair's resolution, the mean of both sides', would be set by its few points
// metres apart: metre radii for the other side's features (a 3-point source
// against a real capture took 100 s and 6 GB to fail). Fail it after
// preprocessing instead; the reason is empty when both sides have enough.
PairResult Pipeline::too_few_points(const Frame& source, const Frame& target) const {
  // a rigid transform needs 3 points; the shared ICP loop (plugins/common) 6
  const size_t needed = refiner_ ? 6 : 3;
  PairResult r;
  r.source = source;
  r.target = target;
  for (const auto& [side, frame] : {std::pair<const char*, const Frame*>{"source", &source}, {"target", &target}}) {
    const size_t n = count_finite(*frame->cloud);
    if (n < needed && r.reason.empty())
      r.reason = std::string("the ") + side + " has " + std::to_string(n) + " points after preprocessing; " +
                 "registration needs at least " + std::to_string(needed);
  }
  return r;
}

PairResult Pipeline::run(const Frame& source, const Frame& target, const Eigen::Isometry3d& T_init) const {
  return run_frames(source, target, T_init, nullptr, nullptr);
}

PairResult Pipeline::run(Frame&& source, Frame&& target, const Eigen::Isometry3d& T_init) const {
  if (&source == &target) return run_frames(source, target, T_init, nullptr, nullptr);  // one frame, both sides
  return run_frames(source, target, T_init, &source, &target);
}

PairResult Pipeline::run_frames(const Frame& source, const Frame& target, const Eigen::Isometry3d& T_init,
                                Frame* give_up_source, Frame* give_up_target) const {
  // Source and target are independent until alignment: prepare them concurrently,
  // since much of PCL's work (tree building, serial sections) leaves a core idle.
  // The pair's one resolution (dense, and coarse) is fixed between the phases.
  auto timed = [](auto f) {
    const auto t0 = Clock::now();
    auto out = f();
    return std::make_pair(std::move(out), seconds_since(t0));
  };
  // each side's camera view (the free-space check's evidence) is taken from the
  // raw frame with its preprocessing, and counted in it
  std::shared_ptr<const DepthView> source_view, target_view;
  const auto prepare_side = [&](const Frame& raw, std::shared_ptr<const DepthView>& view, Frame* give_up) {
    return timed([&] {
      view = shared_depth_view(raw);
      Frame f = preprocess(raw);
      if (give_up) give_up->cloud.reset();  // *give_up is raw, not read from here on
      return f;
    });
  };
  auto pre = run_both([&] { return prepare_side(source, source_view, give_up_source); },
                      [&] { return prepare_side(target, target_view, give_up_target); });
  Frame& s = pre.first.first;
  Frame& t = pre.second.first;
  if (PairResult r = too_few_points(s, t); !r.reason.empty()) {
    r.timings_s.emplace_back("preprocess", std::max(pre.first.second, pre.second.second));
    return r;
  }
  const double res = pair_resolution(s.resolution, t.resolution);
  spdlog::info("resolution: source {:.4g} m, target {:.4g} m; the pair resolves Nres against {:.4g} m", s.resolution,
               t.resolution, res);
  s.resolution = t.resolution = res;
  auto c = run_both([&] { return timed([&] { return aligner_ ? coarsen(s) : s; }); },
                [&] { return timed([&] { return aligner_ ? coarsen(t) : t; }); });
  if (!coarse_filters_.empty()) {
    const double coarse_res = pair_resolution(c.first.first.resolution, c.second.first.resolution);
    spdlog::info("coarse resolution: source {:.4g} m, target {:.4g} m; the coarse stages resolve Nres against {:.4g} m",
                 c.first.first.resolution, c.second.first.resolution, coarse_res);
    c.first.first.resolution = c.second.first.resolution = coarse_res;
  }
  auto prepared = run_both([&] { return detect_describe(s, std::move(c.first.first)); },
                       [&] { return detect_describe(t, std::move(c.second.first)); });
  prepared.first.preprocess_s = pre.first.second + c.first.second;
  prepared.second.preprocess_s = pre.second.second + c.second.second;
  prepared.first.view = std::move(source_view);
  prepared.second.view = std::move(target_view);
  return register_prepared(prepared.first, prepared.second, T_init);
}

PairResult Pipeline::register_prepared(const PreparedFrame& s, const PreparedFrame& t,
                                       const Eigen::Isometry3d& T_init) const {
  PairResult r;
  r.source = s.frame;
  r.target = t.frame;
  // one value for both sides of the pair, whatever each was prepared with
  r.source.resolution = r.target.resolution = pair_resolution(s.frame.resolution, t.frame.resolution);
  const double res = r.source.resolution;
  // the coarse stages' frames: the same cloud as the dense ones without coarse_preprocess
  Frame sc = s.coarse.cloud ? s.coarse : s.frame, tc = t.coarse.cloud ? t.coarse : t.frame;
  const double coarse_res =
      coarse_filters_.empty() ? res : pair_resolution(sc.resolution, tc.resolution);
  sc.resolution = tc.resolution = coarse_res;
  log_resolved_lengths(spec_.detector, "detector", coarse_res);
  log_resolved_lengths(spec_.descriptor, "descriptor", coarse_res);
  log_resolved_lengths(spec_.aligner, "aligner", coarse_res);
  log_resolved_lengths(spec_.refiner, "refiner", res);
  if (aligner_) check_stage(spec_.aligner, aligner_table_, coarse_res);
  check_stage(spec_.refiner, refiner_table_, res);
  const Frame& sd = coarse_filters_.empty() ? s.frame : s.coarse;
  const Frame& td = coarse_filters_.empty() ? t.frame : t.coarse;
  if (aligner_ && sd.resolution > 0 && td.resolution > 0 && std::abs(sd.resolution - td.resolution) > 0.05 * coarse_res)
    spdlog::warn("source and target were described at resolutions {:.4g} m and {:.4g} m: prepare both with one "
                 "resolution (Pipeline::prepare's argument) so that their Nres radii agree",
                 sd.resolution, td.resolution);
  r.timings_s.emplace_back("preprocess", std::max(s.preprocess_s, t.preprocess_s));
  Eigen::Isometry3d T = T_init;
  Verdict verdict = Verdict::ok;
  if (aligner_) {
    r.timings_s.emplace_back("detect", std::max(s.detect_s, t.detect_s));
    r.timings_s.emplace_back("describe", std::max(s.describe_s, t.describe_s));
    r.source_keypoints = s.keypoints.size();
    r.target_keypoints = t.keypoints.size();
    spdlog::info("key points: source {}, target {}", s.keypoints.size(), t.keypoints.size());
    const auto t0 = Clock::now();
    r.align = at_stage(*spec_.aligner, [&] {
      return aligner_->align({&sc, &s.keypoints, &s.descriptors}, {&tc, &t.keypoints, &t.descriptors});
    });
    r.timings_s.emplace_back("align", seconds_since(t0));
    if (r.align->converged) {
      T = r.align->T_target_source;
    } else {
      verdict = Verdict::failed;
      r.reason = "coarse alignment failed: " + r.align->reason;
    }
  }
  if (refiner_) {
    const auto t0 = Clock::now();
    r.refine = at_stage(*spec_.refiner, [&] { return refiner_->refine(r.source, r.target, T); });
    r.timings_s.emplace_back("refine", seconds_since(t0));
    T = r.refine->T_target_source;
    r.fitness = r.refine->fitness;
    r.inlier_rmse = r.refine->inlier_rmse;
    const Verdict refined = verdict_of(*r.refine);
    if (refined != Verdict::ok) {
      if (!r.reason.empty()) r.reason += "; ";
      r.reason += (refined == Verdict::weak ? "refinement weak: " : "refinement did not converge: ") + r.refine->reason;
    }
    if (refined == Verdict::failed) verdict = Verdict::failed;
    if (refined == Verdict::weak && verdict == Verdict::ok) {
      verdict = Verdict::weak;
      r.weak_motion = r.refine->weakest_motion_words;
      r.weak_twist = r.refine->weakest_motion;
      r.weak_motions = std::max(1, r.refine->weak_motions);
    }
  } else {
    const Fit fit = evaluate_fit(*r.source.cloud, *r.target.cloud, T, 3 * res);
    r.fitness = fit.fitness;
    r.inlier_rmse = fit.inlier_rmse;
  }
  if (verdict != Verdict::failed) check_free_space(r, s, t, T, verdict);
  if (verdict == Verdict::failed) {
    r.weak_motion.clear();
    r.weak_twist.setZero();
    r.weak_motions = 0;
  }
  r.T_target_source = T;
  r.verdict = verdict;
  r.converged = verdict == Verdict::ok;
  return r;
}

}  // namespace reglab
