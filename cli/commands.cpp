#include "commands.hpp"

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "reglab/input_output.hpp"
#include "reglab/cloud.hpp"
#include "reglab/engine/data.hpp"
#include "reglab/metrics.hpp"
#include "reglab/engine/pipeline.hpp"
#include "reglab/registry.hpp"
#include "reglab/engine/study.hpp"
#include "reglab/threads.hpp"
#include "reglab/yaml_util.hpp"

namespace fs = std::filesystem;
using nlohmann::json;

namespace reglab::cli {

std::string json_text(const nlohmann::json& j, int indent) {
  return j.dump(indent, ' ', false, nlohmann::json::error_handler_t::replace);
}

int failed_exit(const std::string& what) {
  std::cerr << "reglab: failed: " << what << "\n";
  return 1;
}

namespace {

json params_json(const ParamTable& table) {
  json arr = json::array();
  for (const auto& s : table.specs()) {
    json p = {{"name", s.name}, {"type", to_string(s.type)}, {"default", s.default_str()}, {"doc", s.doc}};
    if (!s.unit.empty()) p["unit"] = s.unit;
    if (s.min) p["min"] = *s.min;
    if (s.max) p["max"] = *s.max;
    if (!s.choices.empty()) p["choices"] = s.choices;
    if (!s.range_str().empty()) p["range"] = s.range_str();  // as printed: angles in deg, lengths in m
    arr.push_back(p);
  }
  return arr;
}

json matrix_json(const Eigen::Isometry3d& T) {
  json m = json::array();
  for (int r = 0; r < 4; ++r) {
    json row = json::array();
    for (int c = 0; c < 4; ++c) row.push_back(T.matrix()(r, c));
    m.push_back(row);
  }
  return m;
}

}  // namespace

void print_plugin_table(const PluginInfo& info, const std::string& library) {
  std::cout << info.name << " (" << to_string(info.kind) << ", version " << info.version << ")\n  " << info.summary
            << "\n  library: " << library << "\n";
  if (info.params.specs().empty()) {
    std::cout << "  no parameters\n";
    return;
  }
  size_t w = 4;
  for (const auto& s : info.params.specs()) w = std::max(w, s.name.size());
  std::cout << "\n  " << std::left << std::setw(static_cast<int>(w)) << "name" << "  " << std::setw(7) << "type"
            << "  " << std::setw(12) << "default" << "  " << std::setw(24) << "range" << "  doc\n";
  for (const auto& s : info.params.specs())
    std::cout << "  " << std::setw(static_cast<int>(w)) << s.name << "  " << std::setw(7) << to_string(s.type) << "  "
              << std::setw(12) << s.default_str() << "  " << std::setw(24) << s.range_str() << "  " << s.doc << "\n";
  std::cout << "\n  lengths accept 0.03, 3cm, 30mm or 6res (multiples of the measured cloud resolution)\n";
}

namespace {

// Where the plugins came from: every folder searched, in order, with what it
// gave; a folder other than the main one names its plugins.
void print_origins(const Registry& registry) {
  std::map<std::string, std::vector<std::string>> by_folder;
  for (const auto& e : registry.entries())
    by_folder[std::filesystem::path(e.library).parent_path().string()].push_back(e.info->name);
  size_t most = 0;
  for (const auto& [folder, names] : by_folder) most = std::max(most, names.size());
  std::cout << "\nplugin folders, searched in this order:\n";
  for (const auto& d : registry.directories()) {
    const auto it = by_folder.find(d);
    std::cout << "  " << d << ": ";
    if (it == by_folder.end()) {
      std::cout << (std::filesystem::is_directory(d) ? "no plugins" : "absent") << "\n";
      continue;
    }
    std::cout << it->second.size() << (it->second.size() == 1 ? " plugin" : " plugins");
    if (it->second.size() < most) {
      std::string names;
      for (const auto& n : it->second) names += (names.empty() ? "" : ", ") + n;
      std::cout << " (" << names << ")";
    }
    std::cout << "\n";
  }
}

}  // namespace

int cmd_plugins(const Global& g, const PluginsOptions& o) {
  const Registry registry = Registry::with_default_paths(g.plugin_paths);
  std::optional<Kind> kind;
  if (!o.kind.empty()) {
    kind = kind_from_string(o.kind);
    if (!kind)
      throw InputError("unknown plugin kind '" + o.kind + "'",
                       "use one of source, filter, detector, descriptor, aligner, refiner");
  }
  std::vector<const PluginEntry*> shown;
  for (const auto& e : registry.entries())
    if ((!kind || e.info->kind == *kind) && (o.name.empty() || e.info->name == o.name)) shown.push_back(&e);
  if (!o.name.empty() && shown.empty()) {
    std::vector<std::string> all;
    for (const auto& e : registry.entries()) all.push_back(e.info->name);
    const std::string guess = did_you_mean(o.name, all);
    throw InputError("no plugin named '" + o.name + "'",
                     guess.empty() ? "run `reglab plugins` to list them" : "did you mean '" + guess + "'?");
  }
  if (g.json) {
    json arr = json::array();
    for (const auto* e : shown)
      arr.push_back({{"name", e->info->name},
                     {"kind", to_string(e->info->kind)},
                     {"version", e->info->version},
                     {"library", e->library},
                     {"summary", e->info->summary},
                     {"params", params_json(e->info->params)}});
    std::cout << json_text(arr) << "\n";
    return 0;
  }
  if (!o.name.empty()) {
    for (const auto* e : shown) print_plugin_table(*e->info, e->library);
    return 0;
  }
  for (Kind k : {Kind::Source, Kind::Filter, Kind::Detector, Kind::Descriptor, Kind::Aligner, Kind::Refiner}) {
    bool header = false;
    for (const auto* e : shown) {
      if (e->info->kind != k) continue;
      if (!header) std::cout << to_string(k) << ":\n", header = true;
      std::cout << "  " << std::left << std::setw(22) << e->info->name << e->info->summary << "\n";
    }
  }
  print_origins(registry);
  if (!registry.diagnostics().empty()) {
    std::cout << "\nnot loaded:\n";
    for (const auto& d : registry.diagnostics()) std::cout << "  " << d << "\n";
  }
  if (shown.empty()) std::cout << "no plugins found\n";
  return 0;
}

int cmd_validate(const Global& g, const std::string& file) {
  Registry registry = Registry::with_default_paths(g.plugin_paths);
  if (is_study_text(read_text_file(file))) {
    const StudySpec study = load_study(file, registry);
    const auto cells = expand_cells(study);
    std::cout << file << ": valid study '" << study.name << "': " << cells.size() << " cells in "
              << study.experiments.size() << " experiment(s); estimate " << std::setprecision(3)
              << estimate_seconds(study, cells) / 60.0 << " min on 2 cores (one job)\n";
    return 0;
  }
  const PipelineSpec spec = load_pipeline(file, registry, {g.allow_pipeline_plugin_paths});
  std::cout << file << ": valid pipeline '" << spec.name << "'\n";
  auto line = [](const char* what, const StageSpec& s) { std::cout << "  " << what << ": " << s.plugin << "\n"; };
  for (const auto& f : spec.preprocess) line("filter", f);
  for (const auto& f : spec.coarse_preprocess) line("coarse filter", f);
  if (spec.detector) line("detector", *spec.detector);
  if (spec.descriptor) line("descriptor", *spec.descriptor);
  if (spec.aligner) line("aligner", *spec.aligner);
  if (spec.refiner) line("refiner", *spec.refiner);
  return 0;
}

namespace {

// The two frames of a run, from files (--source/--target) or a data block (--data).
struct RunInput {
  Frame source, target;
  std::string source_name, target_name;
  std::optional<Eigen::Isometry3d> truth_from_data;  // from the frames' ground-truth poses
};

const std::vector<std::string> kOutputFiles = {"aligned_source.ply", "merged.ply", "result.json"};

// Writes the outputs so that result.json exists only for a finished run:
// the previous result goes first, each file is written atomically (cloud.hpp),
// and result.json comes last.
void write_outputs(const std::string& dir, const Cloud& aligned, const Cloud& merged, const json& result) {
  const fs::path d(dir);
  std::error_code ec;
  if (fs::is_regular_file(fs::symlink_status(d / "result.json", ec))) fs::remove(d / "result.json", ec);
  save_cloud((d / "aligned_source.ply").string(), aligned);
  save_cloud((d / "merged.ply").string(), merged);
  write_file_atomic((d / "result.json").string(), json_text(result) + "\n");
}

RunInput read_input(const RunOptions& o, Registry& registry) {
  RunInput in;
  if (!o.data.empty()) {
    if (!o.source.empty() || !o.target.empty())
      throw InputError("--data and --source/--target are alternatives",
                       "give either --data DATA.yaml or --source and --target");
    const DataSpec data = load_data(o.data, registry);
    FramePair pair = load_pair(data, registry);
    in.source_name = data.source.plugin + "[" + std::to_string(data.source_frame) + "] " + pair.source.id;
    in.target_name = data.source.plugin + "[" + std::to_string(data.target_frame) + "] " + pair.target.id;
    in.source = std::move(pair.source);
    in.target = std::move(pair.target);
    in.truth_from_data = pair.T_target_source;
    return in;
  }
  if (o.source.empty() || o.target.empty())
    throw InputError("run needs --source and --target, or --data",
                     "give --source S.pcd --target T.pcd, or --data DATA.yaml (a source plugin and frame indices)");
  // the two files read concurrently (run_both: one after the other on a budget of
  // one thread); the source's error is reported first, as when read in turn
  auto frames = run_both([&] { return load_frame(o.source); }, [&] { return load_frame(o.target); });
  in.source = std::move(frames.first);
  in.target = std::move(frames.second);
  in.source_name = o.source;
  in.target_name = o.target;
  return in;
}

// ok: 0; weak: 0 with one warning line naming the motion (stderr, silenced by
// -q like every warning), 1 under --strict; failed: 1.
int run_exit_code(const PairResult& r, bool strict, const std::string& pair) {
  if (r.verdict == Verdict::ok) return 0;
  if (r.verdict == Verdict::failed)
    return failed_exit("the registration " + pair + " failed" + (r.reason.empty() ? "" : ": " + r.reason));
  const Eigen::Matrix<double, 6, 1>& w = r.weak_twist;
  char twist[160];
  std::snprintf(twist, sizeof twist, "(%.3g, %.3g, %.3g, %.3g, %.3g, %.3g)", w[0], w[1], w[2], w[3], w[4], w[5]);
  const std::string more =
      r.weak_motions > 1 ? " and " + std::to_string(r.weak_motions - 1) + " more motion(s) about as weak" : "";
  spdlog::warn("weak registration: the data hardly constrain {} (unit twist rx ry rz tx ty tz {}, target frame){}: "
               "along it the result is about the initial estimate's; {}",
               r.weak_motion.empty() ? "one motion" : r.weak_motion, twist, more,
               strict ? "--strict: exit 1" : "the result stands (exit 0; --strict makes it exit 1)");
  return strict ? failed_exit("the registration " + pair + " is weak (" +
                               (r.weak_motion.empty() ? "one motion" : r.weak_motion) + " hardly constrained), and --strict")
                : 0;
}

}  // namespace

int cmd_run(const Global& g, const RunOptions& o) {
  Registry registry = Registry::with_default_paths(g.plugin_paths);
  const PipelineSpec spec = o.pipeline.empty() ? load_default_pipeline(registry)
                                               : load_pipeline(o.pipeline, registry, {g.allow_pipeline_plugin_paths});
  std::optional<Eigen::Isometry3d> truth;
  if (!o.truth.empty()) truth = load_transform(o.truth);
  Eigen::Isometry3d init = Eigen::Isometry3d::Identity();
  if (!o.init.empty()) init = load_transform(o.init);
  if (!o.init.empty() && spec.aligner)
    // an aligner replaces the initial transform, so --init would be ignored
    // without a word: refuse rather than silently run something else
    throw InputError("--init is ignored by this pipeline: its aligner '" + spec.aligner->plugin +
                         "' computes the initial transform itself",
                     "drop --init, or use a refine-only pipeline (no detector, descriptor, aligner) to refine from it",
                     {o.init});
  if (o.output_given) prepare_output_dir(o.output, kOutputFiles);
  RunInput in = read_input(o, registry);
  const bool truth_from_data = !truth && in.truth_from_data;
  if (truth_from_data) truth = in.truth_from_data;
  const Pipeline pipeline(spec, registry);
  // total: the wall time of the registration itself (file I/O excluded), not the
  // sum of the stages (the two sides' stages overlap in time)
  // the outputs are made of the raw clouds; without them the pipeline may free
  // each raw cloud once it is preprocessed
  const bool writes = !o.output.empty();
  const auto t0 = std::chrono::steady_clock::now();
  const PairResult r = writes ? pipeline.run(in.source, in.target, init)
                              : pipeline.run(std::move(in.source), std::move(in.target), init);
  const double total = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  json out = {{"pipeline", spec.name},
              {"source", in.source_name},
              {"target", in.target_name},
              {"T_target_source", matrix_json(r.T_target_source)},
              {"fitness", r.fitness},
              {"inlier_rmse", r.inlier_rmse},
              {"verdict", to_string(r.verdict)},
              {"converged", r.converged},
              {"source_points", r.source.cloud->size()},
              {"target_points", r.target.cloud->size()},
              {"source_keypoints", r.source_keypoints},
              {"target_keypoints", r.target_keypoints}};
  if (!o.data.empty()) out["data"] = o.data;
  if (!r.converged) out["reason"] = r.reason;
  if (r.verdict == Verdict::weak)
    out["weak_motion"] = {{"words", r.weak_motion},
                          {"twist", std::vector<double>(r.weak_twist.data(), r.weak_twist.data() + 6)},
                          {"count", r.weak_motions}};
  json timings = json::object();
  for (const auto& [stage, s] : r.timings_s) timings[stage] = s;
  timings["total"] = total;
  out["timings_s"] = timings;
  if (r.align) out["coarse_inliers"] = r.align->inliers.size();
  if (r.refine) {
    out["refine_iterations"] = r.refine->iterations;
    out["rmse_per_iteration"] = r.refine->rmse_per_iteration;
    if (r.refine->degeneracy_ratio >= 0) out["degeneracy_ratio"] = r.refine->degeneracy_ratio;
  }
  if (r.free_space_violation >= 0) out["free_space_violation"] = r.free_space_violation;
  if (truth) {
    out["T_target_source_truth"] = matrix_json(*truth);
    out["rotation_error_deg"] = rotation_error_deg(r.T_target_source, *truth);
    out["translation_error_m"] = translation_error_m(r.T_target_source, *truth);
  }

  if (writes) {
    auto aligned = transformed(*remove_non_finite(*in.source.cloud), r.T_target_source);
    Cloud merged = *remove_non_finite(*in.target.cloud);
    merged += *aligned;
    write_outputs(o.output, *aligned, merged, out);
  }

  if (g.json) {
    std::cout << json_text(out) << "\n";
  } else {
    std::cout << "pipeline " << spec.name << ": " << in.source_name << " -> " << in.target_name << "\n";
    std::cout << "points after preprocessing: source " << r.source.cloud->size() << ", target "
              << r.target.cloud->size();
    if (spec.detector) std::cout << "; key points: " << r.source_keypoints << ", " << r.target_keypoints;
    std::cout << "\nT_target_source:\n" << std::fixed << std::setprecision(6);
    for (int i = 0; i < 4; ++i) {
      std::cout << " ";
      for (int j = 0; j < 4; ++j) std::cout << " " << std::setw(10) << r.T_target_source.matrix()(i, j);
      std::cout << "\n";
    }
    std::cout << std::defaultfloat << std::setprecision(4);
    std::cout << "fitness:     " << r.fitness << "\ninlier_rmse: " << fmt_length_m(r.inlier_rmse) << "\nverdict:     "
              << to_string(r.verdict) << (r.converged ? "" : " (" + r.reason + ")") << "\ntimings:    ";
    for (const auto& [stage, s] : r.timings_s) std::cout << " " << stage << " " << std::setprecision(3) << s << " s,";
    std::cout << " total " << total << " s\n";
    if (truth)
      std::cout << std::setprecision(4) << "rotation error:    " << out["rotation_error_deg"].get<double>()
                << " deg\ntranslation error: " << fmt_length_m(out["translation_error_m"].get<double>())
                << (truth_from_data ? " (ground truth from the frames' poses)" : "") << "\n";
    if (writes) std::cout << "wrote " << o.output << "/{aligned_source.ply, merged.ply, result.json}\n";
  }
  return run_exit_code(r, o.strict, in.source_name + " -> " + in.target_name);
}

}  // namespace reglab::cli
