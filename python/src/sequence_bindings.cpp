// reglab.simulate (the kinect2 source's simulate mode, as `reglab simulate`) and
// reglab.reconstruct (the sequence engine, as `reglab reconstruct`).
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cstdint>

#include "bindings.hpp"
#include "reglab/engine/data.hpp"
#include "reglab/input_output.hpp"
#include "reglab/engine/sequence.hpp"
#include "reglab/threads.hpp"

namespace reglab::python {

using namespace pybind11::literals;

namespace {

// Frames given as a list, for run_sequence.
class ListSource : public Source {
 public:
  explicit ListSource(std::vector<Frame> frames) : frames_(std::move(frames)) {}
  std::optional<Frame> next() override {
    if (next_ >= frames_.size()) return std::nullopt;
    return frames_[next_++];
  }
  std::optional<size_t> size() const override { return frames_.size(); }

 private:
  std::vector<Frame> frames_;
  size_t next_ = 0;
};

// A Python callback's exception (or Ctrl-C) thrown through C++ work.
struct Interrupted {};

// A kinect2 parameter from a keyword argument: text as the YAML would give it.
std::string param_text(py::handle v, const std::string& key) {
  if (py::isinstance<py::bool_>(v)) return v.cast<bool>() ? "true" : "false";
  if (py::isinstance<py::int_>(v) || py::isinstance<py::float_>(v)) return py::repr(v);
  if (py::isinstance<py::str>(v)) return v.cast<std::string>();
  if (py::isinstance(v, py::module_::import("os").attr("PathLike"))) return path_argument(v, key);
  throw py::type_error(key + ": a " + std::string(py::str(py::type::handle_of(v).attr("__name__"))) +
                       " is not a kinect2 parameter value; give str, int, float, bool or a list of them");
}

Params simulate_params(const ParamTable& table, std::map<std::string, std::string> values, const py::kwargs& extra) {
  std::map<std::string, std::vector<std::string>> lists;
  for (const auto& [k, v] : extra) {
    const std::string key = py::str(k);
    if (py::isinstance<py::list>(v) || py::isinstance<py::tuple>(v)) {
      std::vector<std::string> items;
      for (py::handle item : v) items.push_back(param_text(item, key));
      lists[key] = items;
    } else {
      values[key] = param_text(v, key);
    }
  }
  Params p = table.with(values, "simulate");
  for (const auto& [key, items] : lists) table.set_list(p, key, items, {}, "simulate");
  return p;
}

// Calls progress(args...) with the GIL; its exception (or a pending Ctrl-C) stops the work.
template <class... Args>
void report(py::handle progress, Interruption& interruption, Args&&... args) {
  if (!progress.is_none()) {
    py::gil_scoped_acquire gil;
    try {
      progress(std::forward<Args>(args)...);
    } catch (py::error_already_set& e) {
      interruption.keep(std::move(e));
    }
  }
  if (interruption.check()) throw Interrupted{};
}

std::vector<Frame> simulate(int views, const std::string& scene, const std::string& trajectory, long long seed,
                            bool noise, long long max_frames, py::handle poses, py::handle output,
                            py::handle plugin_paths, py::handle progress, const py::kwargs& extra) {
  if (max_frames < 0) throw py::value_error("max_frames: " + std::to_string(max_frames) + " is negative (0 = all)");
  const auto registry = registry_for(path_list(plugin_paths, "plugin_paths"));
  const PluginEntry& entry = registry->require(Kind::Source, "kinect2");
  std::map<std::string, std::string> values = {{"mode", "simulate"},
                                               {"scene", scene},
                                               {"views", std::to_string(views)},
                                               {"trajectory", trajectory},
                                               {"seed", std::to_string(seed)}};
  if (!poses.is_none()) values["poses"] = path_argument(poses, "poses");
  if (!noise) values["noise"] = "false";
  if (!output.is_none()) {
    const std::string dir = path_argument(output, "output");
    prepare_output_dir(dir, {"rgb.txt", "depth.txt", "groundtruth.txt", "trajectory.log", "intrinsics.yaml"});
    values["record"] = dir;
  }
  const Params params = simulate_params(entry.info->params, values, extra);
  std::vector<Frame> frames;
  Interruption interruption;
  try {
    py::gil_scoped_release release;
    auto source = registry->create<Source>("kinect2", params);
    const size_t limit = max_frames > 0 ? static_cast<size_t>(max_frames) : SIZE_MAX;
    const size_t n = std::min(source->size().value_or(0), limit);
    while (frames.size() < limit) {
      auto frame = source->next();
      if (!frame) break;
      frames.push_back(std::move(*frame));
      report(progress, interruption, frames.size(), n);
    }
  } catch (const Interrupted&) {
    interruption.rethrow();
  }
  return frames;
}

// --voxel as `reglab reconstruct` reads it: a metric length in [0.1 mm, 10 m].
double voxel_argument(py::handle voxel) {
  if (py::isinstance<py::float_>(voxel) || (py::isinstance<py::int_>(voxel) && !py::isinstance<py::bool_>(voxel)))
    voxel = py::str(py::repr(voxel));
  if (!py::isinstance<py::str>(voxel))
    throw py::type_error("voxel: expected a length (0.01 or '1cm'), got " +
                         std::string(py::str(py::type::handle_of(voxel).attr("__name__"))));
  const std::string text = voxel.cast<std::string>();
  ParamSpec spec;
  spec.name = "voxel";
  spec.type = ParamType::Length;
  spec.min = 1e-4;
  spec.max = 10;
  const ParamTable table{spec};
  const Length l = std::get<Length>(table.parse_value(spec, text, {"voxel"}));
  if (l.in_resolution) throw InputError("voxel must be metric, not '" + text + "'", "write e.g. 1cm or 0.01", {"voxel"});
  return l.value;
}

std::string choice(py::handle v, const std::string& name, const std::vector<std::string>& choices) {
  const std::string text = py::isinstance<py::str>(v) ? v.cast<std::string>() : std::string();
  for (const auto& c : choices)
    if (text == c) return c;
  std::string all;
  for (const auto& c : choices) all += (all.empty() ? "'" : ", '") + c + "'";
  throw py::value_error(name + ": " + std::string(py::repr(v)) + " is not one of " + all);
}

py::object metrics_dict(const std::optional<TrajectoryMetrics>& m) {
  if (!m) return py::none();
  return py::dict("cumulative_error_m"_a = m->cumulative_error_m, "rotation_error_deg"_a = m->rotation_error_deg,
                  "ate_rmse_m"_a = m->ate_rmse_m, "ate_mean_m"_a = m->ate_mean_m, "ate_max_m"_a = m->ate_max_m,
                  "rpe_delta"_a = m->rpe_delta, "rpe_translation_rmse_m"_a = m->rpe_translation_rmse_m,
                  "rpe_translation_mean_m"_a = m->rpe_translation_mean_m,
                  "rpe_rotation_rmse_deg"_a = m->rpe_rotation_rmse_deg,
                  "rpe_rotation_mean_deg"_a = m->rpe_rotation_mean_deg, "final_drift_m"_a = m->final_drift_m,
                  "final_rotation_drift_deg"_a = m->final_rotation_drift_deg);
}

// (N, 4, 4) of one pose per view.
template <class Get>
py::array_t<double> pose_stack(const SequenceResult& r, Get get) {
  py::array_t<double> a({static_cast<py::ssize_t>(r.views.size()), py::ssize_t(4), py::ssize_t(4)});
  auto v = a.mutable_unchecked<3>();
  for (size_t k = 0; k < r.views.size(); ++k) {
    const Eigen::Matrix4d m = get(r.views[k]).matrix();
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < 4; ++j) v(static_cast<py::ssize_t>(k), i, j) = m(i, j);
  }
  return a;
}

py::list view_list(const SequenceResult& r) {
  py::list out;
  for (const ViewRecord& v : r.views)
    out.append(py::dict("index"_a = v.index, "id"_a = v.id, "timestamp"_a = v.timestamp,
                        "registered"_a = v.registered, "reason"_a = v.reason, "fitness"_a = v.fitness,
                        "inlier_rmse"_a = v.inlier_rmse, "points"_a = v.points, "keyframe"_a = v.keyframe,
                        "coarse_fallback"_a = v.coarse_fallback, "degenerate"_a = v.degenerate,
                        "seconds"_a = v.seconds, "cpu_seconds"_a = v.cpu_seconds));
  return out;
}

void bind_reconstruction(py::module_& m) {
  py::class_<SequenceResult>(m, "Reconstruction", R"doc(
What reglab.reconstruct() returns: the trajectory (odometry and after the pose
graph), per-view records, trajectory metrics against the ground truth, and
the merged model cloud.
)doc")
      .def_property_readonly(
          "poses", [](const SequenceResult& r) { return pose_stack(r, [](const ViewRecord& v) { return v.pose; }); },
          "(N, 4, 4) T_world_frame of every view after the pose graph (the odometry's without loop closure).")
      .def_property_readonly(
          "odometry",
          [](const SequenceResult& r) { return pose_stack(r, [](const ViewRecord& v) { return v.odometry; }); },
          "(N, 4, 4) T_world_frame from the odometry alone.")
      .def_property_readonly(
          "truth",
          [](const SequenceResult& r) -> py::object {
            for (const auto& v : r.views)
              if (!v.truth) return py::none();
            return pose_stack(r, [](const ViewRecord& v) { return *v.truth; });
          },
          "(N, 4, 4) ground-truth poses, or None when a view has none.")
      .def_property_readonly("views", &view_list, "One dict per view: registered, reason, fitness, points, ...")
      .def_property_readonly(
          "metrics",
          [](const SequenceResult& r) -> py::object {
            if (!r.odometry_metrics) return py::none();
            return py::dict("odometry"_a = metrics_dict(r.odometry_metrics),
                            "pose_graph"_a = r.graph ? metrics_dict(r.metrics) : py::object(py::none()));
          },
          "{'odometry': {...}, 'pose_graph': {...} or None} with cumulative_error_m, ate_rmse_m, rpe_*, "
          "final_drift_m, ...; None without ground truth.")
      .def_property_readonly("model", [](const SequenceResult& r) { return r.model; },
                             "The merged, voxelised model Cloud.")
      .def_readonly("failures", &SequenceResult::failures, "Views that failed to register.")
      .def_readonly("keyframes", &SequenceResult::keyframes)
      .def_readonly("coarse_fallbacks", &SequenceResult::coarse_fallbacks)
      .def_readonly("degenerate_views", &SequenceResult::degenerate_views)
      .def_readonly("resolution", &SequenceResult::resolution, "The one resolution (m) all frames used.")
      .def_readonly("seconds", &SequenceResult::seconds)
      .def_property_readonly("loop_closures",
                             [](const SequenceResult& r) {
                               size_t n = 0;
                               for (const auto& c : r.loop_candidates) n += c.accepted;
                               return n;
                             },
                             "Accepted loop candidates.")
      .def("__repr__", [](const SequenceResult& r) {
        return "<reglab.Reconstruction " + std::to_string(r.views.size()) + " views, " + std::to_string(r.failures) +
               " failed>";
      });
}

struct ReconstructArgs {
  SequenceOptions so;
  std::string output, odometry, guess;
  int threads = 0;
};

SequenceResult run_reconstruction(const PyPipeline& p, Source& source, const ReconstructArgs& a,
                                  const std::string& data_file, py::handle progress) {
  Interruption interruption;
  SequenceOptions so = a.so;
  so.progress = [&](size_t k, const std::string& msg) { report(progress, interruption, k, msg); };
  SequenceResult r;
  try {
    py::gil_scoped_release release;
    std::optional<ThreadBudget> scope;
    if (a.threads > 0) scope.emplace(a.threads);
    r = run_sequence(so, source, *p.pipeline, *p.registry);
    if (!a.output.empty()) {
      const nlohmann::json config = {{"odometry", a.odometry},    {"coarse", so.coarse},
                                     {"guess", a.guess},          {"loop_closure", so.loop_closure},
                                     {"voxel_m", so.model_voxel_m}, {"threads", thread_budget()}};
      write_sequence_outputs(r, a.output, {p.spec.name, data_file, config.dump()});
    }
  } catch (const Interrupted&) {
    interruption.rethrow();
  }
  return r;
}

SequenceResult reconstruct(py::handle pipeline, py::handle frames, py::handle data, py::handle output,
                           py::handle odometry, bool coarse, py::handle guess, bool loop_closure, py::handle voxel,
                           long long max_frames, py::handle threads, py::handle progress, py::handle plugin_paths) {
  ReconstructArgs a;
  a.odometry = choice(odometry, "odometry", {"frame-to-frame", "frame-to-model"});
  a.guess = choice(guess, "guess", {"previous", "velocity"});
  if (max_frames < 0) throw py::value_error("max_frames: " + std::to_string(max_frames) + " is negative (0 = all)");
  a.so.odometry = a.odometry == "frame-to-model" ? OdometryMode::FrameToModel : OdometryMode::FrameToFrame;
  a.so.coarse = coarse;
  a.so.guess = a.guess == "velocity" ? MotionGuess::ConstantVelocity : MotionGuess::Previous;
  a.so.loop_closure = loop_closure;
  a.so.max_frames = static_cast<size_t>(max_frames);
  a.so.model_voxel_m = voxel_argument(voxel);
  a.threads = thread_argument(threads);
  if (frames.is_none() == data.is_none())
    throw py::value_error("give the views as frames=[...] or as data='DATA.yaml' (a source plugin), one of the two");
  if (!output.is_none()) {
    a.output = path_argument(output, "output");
    prepare_output_dir(a.output, {"trajectory.tum", "trajectory.log", "poses.json", "pose_graph.json", "model.ply",
                                  "metrics.json", "trajectory.png", "model_top.png"});
  }
  const PyPipeline p = pipeline_argument(pipeline, plugin_paths);
  if (data.is_none()) {
    std::vector<Frame> list;
    for (py::handle f : frames) list.push_back(frame_from_object(f, "frames[" + std::to_string(list.size()) + "]"));
    ListSource source(std::move(list));
    return run_reconstruction(p, source, a, "", progress);
  }
  const std::string file = path_argument(data, "data");
  const DataSpec spec = load_data(file, *p.registry);
  auto source = p.registry->create<Source>(spec.source.plugin, spec.source.params);
  try {
    return run_reconstruction(p, *source, a, file, progress);
  } catch (const InputError& e) {
    // an error without a place happened in the data: point at the data block (as the CLI)
    if (e.where().file.empty()) throw InputError(e.message(), e.fix(), spec.where);
    throw;
  }
}

}  // namespace

void bind_sequences(py::module_& m) {
  bind_reconstruction(m);
  m.def("simulate", &simulate, "views"_a = 24, "scene"_a = "room", "trajectory"_a = "pan360", "seed"_a = 1,
        "noise"_a = true, "max_frames"_a = 0, "poses"_a = py::none(), "output"_a = py::none(), "plugin_paths"_a = py::none(),
        "progress"_a = py::none(), R"doc(Simulated Kinect V2 frames with ground-truth poses (a list of Frames).

The kinect2 source's simulate mode, as `reglab simulate`: the built-in room
(scene='room') or a .ply/.obj mesh, ray-cast at 512 x 424 with the sensor's
noise (noise=False: exact depth), along a 360-degree pan ('pan360'), a 'path'
or given 'poses' (a TUM / .log file). Each Frame has an organized Cloud, its
pose (T_world_frame) and the camera intrinsics. Any other kinect2 parameter is
a keyword argument (tilt='-20deg', waypoints=['0 0 1.4 0', '1 0 1.4 90'], ...;
`reglab plugins kinect2` lists them). max_frames: only the first N views of
the trajectory (0 = all). output: also write the frames there as `reglab
simulate -o` does. progress(done, total) is called after each frame.)doc");
  m.def("reconstruct", &reconstruct, "pipeline"_a, "frames"_a = py::none(), "data"_a = py::none(),
        "output"_a = py::none(), "odometry"_a = "frame-to-frame", "coarse"_a = true, "guess"_a = "previous",
        "loop_closure"_a = true, "voxel"_a = "1cm", "max_frames"_a = 0, "threads"_a = py::none(),
        "progress"_a = py::none(), "plugin_paths"_a = py::none(),
        R"doc(Multi-view reconstruction, as `reglab reconstruct`; returns a Reconstruction.

pipeline: a reglab.Pipeline, a pipeline YAML file or a dict.
frames: the views in order (Frames, Clouds or arrays), or
data: a YAML data file naming a source plugin (frames are then read one at a time).
odometry: 'frame-to-frame' (each view onto the previous) or 'frame-to-model'.
coarse: False registers with the refiner alone, seeded by `guess`
    ('previous' pose or constant 'velocity').
loop_closure: detect revisits and optimise a pose graph.
voxel: the model's voxel (0.01 or '1cm'); max_frames: stop after that many (0 = all).
output: also write trajectory.tum, poses.json, model.ply, metrics.json, ... there.
progress(view, message) is called per view; Ctrl-C stops the run (KeyboardInterrupt).)doc");
}

}  // namespace reglab::python
