// `reglab reconstruct PIPELINE.yaml --data DATA.yaml -o DIR`: multi-view
// reconstruction (DESIGN 6b). Thin: options -> SequenceOptions, run_sequence,
// write_sequence_outputs, a short table.
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "options.hpp"
#include "reglab/input_output.hpp"
#include "reglab/engine/data.hpp"
#include "reglab/errors.hpp"
#include "reglab/params.hpp"
#include "reglab/engine/sequence.hpp"
#include "reglab/threads.hpp"

namespace fs = std::filesystem;

namespace reglab::cli {

namespace {
struct ReconstructOptions {
  std::string pipeline, data, output, odometry = "frame-to-frame", guess = "previous", voxel = "1cm";
  bool no_coarse = false, loop_closure = true;
  size_t max_frames = 0;
  int threads = 0;
};
ReconstructOptions reconstruct_options;

double parse_length(const std::string& text, const std::string& what) {
  ParamSpec spec;
  spec.name = what;
  spec.type = ParamType::Length;
  spec.min = 1e-4;
  spec.max = 10;
  const ParamTable table{spec};
  const ParamValue v = table.parse_value(spec, text, {what});
  const Length l = std::get<Length>(v);
  if (l.in_resolution) throw InputError(what + " must be metric, not '" + text + "'", "write e.g. 1cm or 0.01", {what});
  return l.value;
}
}  // namespace

CLI::App* add_reconstruct_command(CLI::App& app, Global& g) {
  auto& o = reconstruct_options;
  auto* sub = app.add_subcommand("reconstruct", "multi-view reconstruction: odometry, loop closure, pose graph, merged model");
  sub->add_option("PIPELINE", o.pipeline, "pipeline YAML file (preprocessing, coarse stages, refiner)")->required();
  sub->add_option("--data", o.data, "YAML data block naming the source of the sequence")->required();
  sub->add_option("-o,--output", o.output, "output folder")->required();
  sub->add_option("--odometry", o.odometry, "frame-to-frame (each view onto the previous) or frame-to-model")
      ->check(CLI::IsMember({"frame-to-frame", "frame-to-model"}))
      ->capture_default_str();
  sub->add_flag("--no-coarse", o.no_coarse, "odometry with the refiner alone (the paper's 'without initial alignment')");
  sub->add_option("--guess", o.guess, "without coarse alignment, seed the refiner with the previous pose or a constant-velocity guess")
      ->check(CLI::IsMember({"previous", "velocity"}))
      ->capture_default_str();
  sub->add_flag("--loop-closure,!--no-loop-closure", o.loop_closure, "detect revisits and optimise a pose graph (default on)");
  sub->add_option("--voxel", o.voxel, "voxel of the running and merged model")->capture_default_str();
  sub->add_option("--max-frames", o.max_frames, "stop after this many frames (0 = all)")
      ->check(integer_in(0, 1000000000))
      ->capture_default_str();
  // the global --threads' range: 100000 threads crashed inside OpenMP
  sub->add_option("--threads", o.threads, "thread budget (0 = all cores)")
      ->check(integer_in(0, kMaxThreads))
      ->capture_default_str();
  sub->add_flag("--allow-pipeline-plugin-paths", g.allow_pipeline_plugin_paths,
                "let the pipeline add plugin directories (loading a library runs its code)");
  return sub;
}

int cmd_reconstruct(const Global& g) {
  const auto& o = reconstruct_options;
  prepare_output_dir(o.output, {"trajectory.tum", "trajectory.log", "poses.json", "pose_graph.json", "model.ply",
                                "metrics.json", "trajectory.png", "model_top.png"});
  if (o.threads > 0) set_process_thread_budget(o.threads);
  Registry registry = Registry::with_default_paths(g.plugin_paths);
  const PipelineSpec spec = load_pipeline(o.pipeline, registry, {g.allow_pipeline_plugin_paths});
  const DataSpec data = load_data(o.data, registry);
  const Pipeline pipeline(spec, registry);

  SequenceOptions so;
  so.odometry = o.odometry == "frame-to-model" ? OdometryMode::FrameToModel : OdometryMode::FrameToFrame;
  so.coarse = !o.no_coarse;
  so.guess = o.guess == "velocity" ? MotionGuess::ConstantVelocity : MotionGuess::Previous;
  so.loop_closure = o.loop_closure;
  so.max_frames = o.max_frames;
  so.model_voxel_m = parse_length(o.voxel, "--voxel");
  const bool tty = ::isatty(2) != 0;
  so.progress = [&](size_t k, const std::string& msg) {
    if (tty) std::cerr << "\rreconstruct: view " << k << ": " << msg << "        " << std::flush;
    else if (msg.rfind("FAILED", 0) == 0 || (k + 1) % 10 == 0) std::cerr << "reconstruct: view " << k << ": " << msg << "\n";
  };

  auto source = registry.create<Source>(data.source.plugin, data.source.params);
  SequenceResult r;
  try {
    r = run_sequence(so, *source, pipeline, registry);
  } catch (const InputError& e) {
    if (tty) std::cerr << "\n";
    // an error without a place happened in the data: point at the data block
    if (e.where().file.empty()) throw InputError(e.message(), e.fix(), data.where);
    throw;
  }
  if (tty) std::cerr << "\n";

  const nlohmann::json config = {{"odometry", o.odometry}, {"coarse", !o.no_coarse}, {"guess", o.guess},
                                 {"loop_closure", o.loop_closure}, {"voxel_m", so.model_voxel_m},
                                 {"threads", thread_budget()}};
  write_sequence_outputs(r, o.output, {spec.name, o.data, config.dump()});

  size_t accepted = 0;
  for (const auto& c : r.loop_candidates) accepted += c.accepted;
  double mean_s = 0, mean_cpu = 0;
  for (const auto& v : r.views) {
    mean_s += v.seconds;
    mean_cpu += v.cpu_seconds;
  }
  mean_s /= static_cast<double>(r.views.size());
  mean_cpu /= static_cast<double>(r.views.size());
  std::cout << "reconstruct " << spec.name << ": " << r.views.size() << " views, " << o.odometry
            << (o.no_coarse || !spec.aligner ? ", no coarse alignment" : ", coarse alignment")
            << (o.loop_closure ? ", loop closure" : ", no loop closure") << "\n";
  std::cout << std::fixed << std::setprecision(3) << "views failed: " << r.failures << "; keyframes: " << r.keyframes
            << "; loop candidates: " << r.loop_candidates.size() << ", accepted: " << accepted;
  if (r.graph) std::cout << ", pruned by the pose graph: " << r.graph->pruned;
  if (r.coarse_fallbacks) std::cout << "; coarse stages bypassed (refined from the guess): " << r.coarse_fallbacks;
  if (r.degenerate_views)
    std::cout << "; one motion left free by the geometry, fixed by the motion model: " << r.degenerate_views;
  std::cout << "\ntime per view: " << mean_s << " s wall, " << mean_cpu << " s CPU (total " << r.seconds << " s)\n";
  if (r.metrics) {
    auto row = [](const char* name, const TrajectoryMetrics& m) {
      std::cout << std::left << std::setw(12) << name << std::right << std::setw(10) << m.ate_rmse_m * 100
                << std::setw(12) << m.rpe_translation_rmse_m * 100 << std::setw(12) << m.rpe_rotation_rmse_deg
                << std::setw(12) << m.final_drift_m * 100 << std::setw(12) << m.final_rotation_drift_deg << "\n";
    };
    std::cout << std::left << std::setw(12) << "" << std::right << std::setw(10) << "ATE cm" << std::setw(12)
              << "RPE cm" << std::setw(12) << "RPE deg" << std::setw(12) << "drift cm" << std::setw(12) << "drift deg"
              << "\n";
    row("odometry", *r.odometry_metrics);
    if (r.graph) row("pose graph", *r.metrics);
  } else {
    std::cout << "no ground truth in the source: trajectory metrics not computed\n";
  }
  std::cout << "wrote " << o.output
            << "/{trajectory.tum, trajectory.log, poses.json, pose_graph.json, model.ply, metrics.json, "
               "trajectory.png, model_top.png}\n";
  return 0;
}

}  // namespace reglab::cli
