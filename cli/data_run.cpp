// `reglab run PIPELINE --data DATA.yaml`: the pair comes from a source plugin
// (frames by index); when both frames carry T_world_frame the ground truth
// T_target_source = T_world_target^-1 * T_world_source is reported against.
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "reglab/cloud.hpp"
#include "reglab/data.hpp"
#include "reglab/metrics.hpp"
#include "reglab/pipeline.hpp"

namespace fs = std::filesystem;
using nlohmann::json;

namespace reglab::cli {

namespace {
json matrix_to_json(const Eigen::Isometry3d& T) {
  json m = json::array();
  for (int r = 0; r < 4; ++r) {
    json row = json::array();
    for (int c = 0; c < 4; ++c) row.push_back(T.matrix()(r, c));
    m.push_back(row);
  }
  return m;
}
}  // namespace

int cmd_run_data(const Global& g, const RunOptions& o, const std::string& data_file) {
  if (!o.source.empty() || !o.target.empty())
    throw InputError("--data and --source/--target are alternatives", "give either --data DATA.yaml or --source and --target");
  Registry registry = Registry::with_default_paths(g.plugin_paths);
  const PipelineSpec spec = load_pipeline(o.pipeline, registry, {g.allow_pipeline_plugin_paths});
  const DataSpec data = load_data(data_file, registry);
  std::optional<Eigen::Isometry3d> truth;
  if (!o.truth.empty()) truth = load_transform(o.truth);
  Eigen::Isometry3d init = Eigen::Isometry3d::Identity();
  if (!o.init.empty()) init = load_transform(o.init);
  if (!o.output.empty()) {
    std::error_code ec;
    if (fs::exists(o.output, ec) && !fs::is_directory(o.output, ec))
      throw InputError("the output path exists and is not a directory", "give a directory for -o", {o.output});
  }
  const FramePair pair = load_pair(data, registry);
  if (!truth) truth = pair.T_target_source;
  const Pipeline pipeline(spec, registry);
  const PairResult r = pipeline.run(pair.source, pair.target, init);

  double total = 0;
  for (const auto& [_, s] : r.timings_s) total += s;
  const std::string src_name = data.source.plugin + "[" + std::to_string(data.source_frame) + "] " + pair.source.id;
  const std::string tgt_name = data.source.plugin + "[" + std::to_string(data.target_frame) + "] " + pair.target.id;
  json out = {{"pipeline", spec.name},
              {"data", data_file},
              {"source", src_name},
              {"target", tgt_name},
              {"T_target_source", matrix_to_json(r.T_target_source)},
              {"fitness", r.fitness},
              {"inlier_rmse", r.inlier_rmse},
              {"converged", r.converged},
              {"source_points", r.source.cloud->size()},
              {"target_points", r.target.cloud->size()},
              {"source_keypoints", r.source_keypoints},
              {"target_keypoints", r.target_keypoints}};
  if (!r.converged) out["reason"] = r.reason;
  json timings = json::object();
  for (const auto& [stage, s] : r.timings_s) timings[stage] = s;
  timings["total"] = total;
  out["timings_s"] = timings;
  if (r.align) out["coarse_inliers"] = r.align->inliers.size();
  if (r.refine) out["refine_iterations"] = r.refine->iterations;
  if (truth) {
    out["T_target_source_truth"] = matrix_to_json(*truth);
    out["rotation_error_deg"] = rotation_error_deg(r.T_target_source, *truth);
    out["translation_error_m"] = translation_error_m(r.T_target_source, *truth);
  }
  if (!o.output.empty()) {
    fs::create_directories(o.output);
    auto aligned = transformed(*remove_non_finite(*pair.source.cloud), r.T_target_source);
    save_cloud((fs::path(o.output) / "aligned_source.ply").string(), *aligned);
    Cloud merged = *remove_non_finite(*pair.target.cloud);
    merged += *aligned;
    save_cloud((fs::path(o.output) / "merged.ply").string(), merged);
    std::ofstream((fs::path(o.output) / "result.json").string()) << out.dump(2) << "\n";
  }
  if (g.json) {
    std::cout << out.dump(2) << "\n";
  } else {
    std::cout << "pipeline " << spec.name << ": " << src_name << " -> " << tgt_name << "\n";
    std::cout << "points after preprocessing: source " << r.source.cloud->size() << ", target "
              << r.target.cloud->size();
    if (spec.detector) std::cout << "; key points: " << r.source_keypoints << ", " << r.target_keypoints;
    std::cout << "\nT_target_source:\n" << std::fixed << std::setprecision(6);
    for (int i = 0; i < 4; ++i) {
      std::cout << " ";
      for (int j = 0; j < 4; ++j) std::cout << " " << std::setw(10) << r.T_target_source.matrix()(i, j);
      std::cout << "\n";
    }
    std::cout << "fitness:     " << r.fitness << "\ninlier_rmse: " << r.inlier_rmse << " m\nconverged:   "
              << (r.converged ? "yes" : "no (" + r.reason + ")") << "\ntimings:    ";
    for (const auto& [stage, s] : r.timings_s) std::cout << " " << stage << " " << std::setprecision(3) << s << " s,";
    std::cout << " total " << total << " s\n";
    if (truth)
      std::cout << std::setprecision(4) << "rotation error:    " << out["rotation_error_deg"].get<double>()
                << " deg\ntranslation error: " << out["translation_error_m"].get<double>() << " m"
                << (o.truth.empty() ? " (ground truth from the frames' poses)" : "") << "\n";
    if (!o.output.empty()) std::cout << "wrote " << o.output << "/{aligned_source.ply, merged.ply, result.json}\n";
  }
  return r.converged ? 0 : 1;
}

int cmd_run_or_data(const Global& g, const RunOptions& o, const std::string& data_file) {
  if (!data_file.empty()) return cmd_run_data(g, o, data_file);
  if (o.source.empty() || o.target.empty())
    throw InputError("run needs --source and --target, or --data",
                     "give --source S.pcd --target T.pcd, or --data DATA.yaml (a source plugin and frame indices)");
  return cmd_run(g, o);
}

}  // namespace reglab::cli
