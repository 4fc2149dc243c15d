// reglab.Pipeline (from a YAML file or a dict of the same schema), its
// register() and the result, the plugin tables, and data blocks (load_pair).
#include <chrono>
#include <map>

#include "bindings.hpp"
#include "errors.hpp"
#include "reglab/cloud.hpp"
#include "reglab/engine/data.hpp"
#include "reglab/metrics.hpp"
#include "reglab/engine/pipeline.hpp"
#include "reglab/threads.hpp"
#include "reglab/yaml_util.hpp"

namespace reglab::python {

using namespace pybind11::literals;

namespace {

constexpr const char* kDictFile = "<dict>";

// ---- a dict as YAML ------------------------------------------------------------

// Renders a Python dict as one line of flow-style YAML for parse_pipeline(),
// so a dict is validated by the same code, with the same messages, as a file.
// Every node's column is remembered with its key path, so an error the parser
// places at line 1, column C names the dict entry ("refiner.icp.max_iterations").
class DictYaml {
 public:
  explicit DictYaml(py::handle root) { emit(root, ""); }
  const std::string& text() const { return text_; }
  // The key path of the node starting at or last before `column` (1-based).
  std::string path_at(int column) const {
    auto it = paths_.upper_bound(column - 1);
    if (it == paths_.begin()) return {};
    return std::prev(it)->second;
  }

 private:
  std::string text_;
  std::map<int, std::string> paths_;

  void mark(const std::string& path) { paths_[static_cast<int>(text_.size())] = path; }

  void quoted(const std::string& s) {
    text_ += '"';
    for (unsigned char c : s) {
      if (c == '"' || c == '\\') {
        text_ += '\\';
        text_ += static_cast<char>(c);
      } else if (c < 0x20 || c == 0x7f) {
        static const char* hex = "0123456789abcdef";
        text_ += "\\x";
        text_ += hex[c >> 4];
        text_ += hex[c & 15];
      } else {
        text_ += static_cast<char>(c);
      }
    }
    text_ += '"';
  }

  static std::string join(const std::string& path, const std::string& key) {
    return path.empty() ? key : path + "." + key;
  }

  void emit(py::handle v, const std::string& path);
  void emit_dict(const py::dict& d, const std::string& path) {
    mark(path);
    text_ += '{';
    bool first = true;
    for (const auto& [k, value] : d) {
      if (!py::isinstance<py::str>(k))
        throw py::type_error("pipeline" + (path.empty() ? "" : " " + path) + ": keys must be strings, not " +
                             std::string(py::str(py::type::handle_of(k).attr("__name__"))));
      if (!first) text_ += ", ";
      first = false;
      const std::string key_path = join(path, k.cast<std::string>());
      mark(key_path);
      quoted(k.cast<std::string>());
      text_ += ": ";
      emit(value, key_path);
    }
    text_ += '}';
  }
};

void DictYaml::emit(py::handle v, const std::string& path) {
  const py::module_ np = py::module_::import("numpy");
  if (py::isinstance<py::dict>(v)) return emit_dict(py::reinterpret_borrow<py::dict>(v), path);
  if (py::isinstance(v, np.attr("generic"))) return emit(v.attr("item")(), path);
  mark(path);
  if (v.is_none()) {
    text_ += '~';
  } else if (py::isinstance<py::bool_>(v)) {
    text_ += v.cast<bool>() ? "true" : "false";
  } else if (py::isinstance<py::int_>(v) || py::isinstance<py::float_>(v)) {
    text_ += py::repr(v).cast<std::string>();
  } else if (py::isinstance<py::str>(v)) {
    quoted(v.cast<std::string>());
  } else if (py::isinstance<py::list>(v) || py::isinstance<py::tuple>(v)) {
    text_ += '[';
    size_t i = 0;
    for (py::handle item : v) {
      if (i) text_ += ", ";
      emit(item, path + "[" + std::to_string(i++) + "]");
    }
    text_ += ']';
  } else if (py::isinstance(v, py::module_::import("os").attr("PathLike"))) {
    quoted(py::str(py::module_::import("os").attr("fspath")(v)));
  } else {
    throw py::type_error("pipeline" + (path.empty() ? "" : " " + path) + ": a " +
                         std::string(py::str(py::type::handle_of(v).attr("__name__"))) +
                         " is not a pipeline value; give str, int, float, bool, None, a list or a dict");
  }
}

// ---- the Python-side pipeline ------------------------------------------------

template <class Parse>
PyPipeline make_pipeline(py::handle plugin_paths, Parse parse) {
  PyPipeline p;
  p.registry = std::make_shared<Registry>(*registry_for(path_list(plugin_paths, "plugin_paths")));
  p.spec = parse(*p.registry);
  p.pipeline = std::make_shared<const Pipeline>(p.spec, *p.registry);
  return p;
}

PyPipeline pipeline_from_dict(py::handle d, py::handle plugin_paths, bool allow_plugin_paths) {
  if (!py::isinstance<py::dict>(d))
    throw py::type_error("pipeline: expected a dict with the YAML file's keys (reglab, name, preprocess, detector, "
                         "descriptor, aligner, refiner), got " +
                         std::string(py::str(py::type::handle_of(d).attr("__name__"))) +
                         "; for a file use reglab.Pipeline.from_yaml(path)");
  const DictYaml yaml(d);
  try {
    return make_pipeline(plugin_paths, [&](Registry& r) {
      return parse_pipeline(yaml.text(), kDictFile, r, {allow_plugin_paths});
    });
  } catch (const InputError& e) {
    if (e.where().file != kDictFile) throw;
    throw KeyedInputError(e, kDictFile, e.where().line == 1 ? yaml.path_at(e.where().column) : "");
  }
}

std::string stage_text(const StageSpec& s, const Registry& registry, Kind kind) {
  std::string text = s.plugin;
  const ParamTable& table = registry.require(kind, s.plugin).info->params;
  std::string params;
  for (const auto& spec : table.specs()) {
    if (!s.params.given(spec.name)) continue;
    params += (params.empty() ? "" : ", ") + spec.name + ": " + s.params.value_str(spec.name);
  }
  return params.empty() ? text : text + " {" + params + "}";
}

std::string pipeline_repr(const PyPipeline& p) {
  const Registry& r = *p.registry;
  std::string s = "<reglab.Pipeline '" + p.spec.name + "'";
  for (const auto& f : p.spec.preprocess) s += "\n  preprocess: " + stage_text(f, r, Kind::Filter);
  for (const auto& f : p.spec.coarse_preprocess) s += "\n  coarse_preprocess: " + stage_text(f, r, Kind::Filter);
  if (p.spec.detector) s += "\n  detector: " + stage_text(*p.spec.detector, r, Kind::Detector);
  if (p.spec.descriptor) s += "\n  descriptor: " + stage_text(*p.spec.descriptor, r, Kind::Descriptor);
  if (p.spec.aligner) s += "\n  aligner: " + stage_text(*p.spec.aligner, r, Kind::Aligner);
  if (p.spec.refiner) s += "\n  refiner: " + stage_text(*p.spec.refiner, r, Kind::Refiner);
  return s + ">";
}

// ---- a registration's result ---------------------------------------------------

struct Registration {
  PairResult r;
  double total_s = 0, started_at = 0, finished_at = 0;
  std::optional<Eigen::Isometry3d> truth;
  std::string pipeline, source, target;
};

double monotonic_s(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(t.time_since_epoch()).count();
}

py::list matrix_rows(const Eigen::Isometry3d& T) {
  py::list rows;
  for (int r = 0; r < 4; ++r) {
    py::list row;
    for (int c = 0; c < 4; ++c) row.append(T.matrix()(r, c));
    rows.append(row);
  }
  return rows;
}

py::dict timings_dict(const Registration& g) {
  py::dict d;
  for (const auto& [stage, s] : g.r.timings_s) d[py::str(stage)] = s;
  d["total"] = g.total_s;
  return d;
}

// The weak motion of a weak verdict, as `reglab run --json` gives it.
py::dict weak_motion_dict(const PairResult& r) {
  return py::dict("words"_a = r.weak_motion,
                  "twist"_a = std::vector<double>(r.weak_twist.data(), r.weak_twist.data() + 6),
                  "count"_a = r.weak_motions);
}

// The keys and values of `reglab run --json` / result.json.
py::dict result_dict(const Registration& g) {
  const PairResult& r = g.r;
  py::dict d("pipeline"_a = g.pipeline, "source"_a = g.source, "target"_a = g.target,
             "T_target_source"_a = matrix_rows(r.T_target_source), "fitness"_a = r.fitness,
             "inlier_rmse"_a = r.inlier_rmse, "verdict"_a = to_string(r.verdict), "converged"_a = r.converged,
             "source_points"_a = r.source.cloud->size(),
             "target_points"_a = r.target.cloud->size(), "source_keypoints"_a = r.source_keypoints,
             "target_keypoints"_a = r.target_keypoints);
  if (!r.converged) d["reason"] = r.reason;
  if (r.verdict == Verdict::weak) d["weak_motion"] = weak_motion_dict(r);
  d["timings_s"] = timings_dict(g);
  if (r.align) d["coarse_inliers"] = r.align->inliers.size();
  if (r.refine) {
    d["refine_iterations"] = r.refine->iterations;
    d["rmse_per_iteration"] = r.refine->rmse_per_iteration;
    if (r.refine->degeneracy_ratio >= 0) d["degeneracy_ratio"] = r.refine->degeneracy_ratio;
  }
  if (r.free_space_violation >= 0) d["free_space_violation"] = r.free_space_violation;
  if (g.truth) {
    d["T_target_source_truth"] = matrix_rows(*g.truth);
    d["rotation_error_deg"] = rotation_error_deg(r.T_target_source, *g.truth);
    d["translation_error_m"] = translation_error_m(r.T_target_source, *g.truth);
  }
  return d;
}

Registration register_pair(const PyPipeline& p, py::handle source, py::handle target, py::handle init,
                           py::handle truth, py::handle threads) {
  Registration g;
  const Frame s = frame_from_object(source, "source");
  const Frame t = frame_from_object(target, "target");
  if (!truth.is_none())
    g.truth = isometry_from_object(truth, "truth");
  else if (s.T_world_frame && t.T_world_frame)
    g.truth = t.T_world_frame->inverse() * *s.T_world_frame;  // as load_pair() for `run --data`
  Eigen::Isometry3d T_init = Eigen::Isometry3d::Identity();
  if (!init.is_none()) {
    T_init = isometry_from_object(init, "init");
    if (p.spec.aligner)
      throw InputError("init is ignored by this pipeline: its aligner '" + p.spec.aligner->plugin +
                           "' computes the initial transform itself",
                       "drop init, or use a refine-only pipeline (no detector, descriptor, aligner) to refine from it",
                       {"init"});
  }
  const int budget = thread_argument(threads);
  g.pipeline = p.spec.name;
  g.source = s.id;
  g.target = t.id;
  {
    py::gil_scoped_release release;
    std::optional<ThreadBudget> scope;
    if (budget > 0) scope.emplace(budget);
    const auto t0 = std::chrono::steady_clock::now();
    g.r = p.pipeline->run(s, t, T_init);
    const auto t1 = std::chrono::steady_clock::now();
    g.total_s = std::chrono::duration<double>(t1 - t0).count();
    g.started_at = monotonic_s(t0);
    g.finished_at = monotonic_s(t1);
  }
  return g;
}

void bind_registration(py::module_& m) {
  py::class_<Registration>(m, "Registration", R"doc(
The result of Pipeline.register(): the transform mapping source coordinates
into the target frame, its quality, the stage timings and, with a ground truth,
the errors. as_dict() gives the keys of `reglab run --json`.
)doc")
      .def_property_readonly("T", [](const Registration& g) { return to_numpy(g.r.T_target_source); },
                             "T_target_source, 4x4 float64: maps source points into the target frame.")
      .def_property_readonly("fitness", [](const Registration& g) { return g.r.fitness; },
                             "Fraction of source points with a target point within the refiner's distance.")
      .def_property_readonly("inlier_rmse", [](const Registration& g) { return g.r.inlier_rmse; },
                             "RMSE of those pairs, metres.")
      .def_property_readonly("verdict", [](const Registration& g) { return to_string(g.r.verdict); },
                             "'ok'; 'weak' (the result stands, but one named motion is hardly constrained: see "
                             "weak_motion); or 'failed' (see reason).")
      .def_property_readonly(
          "weak_motion",
          [](const Registration& g) -> py::object {
            return g.r.verdict == Verdict::weak ? py::object(weak_motion_dict(g.r)) : py::none();
          },
          "For a weak verdict: {'words', 'twist' (rx, ry, rz, tx, ty, tz unit twist), 'count'}; else None.")
      .def_property_readonly("converged", [](const Registration& g) { return g.r.converged; },
                             "True when the verdict is 'ok'.")
      .def_property_readonly(
          "reason", [](const Registration& g) -> py::object {
            if (g.r.converged) return py::none();
            return py::str(g.r.reason);
          },
          "Why it did not converge (None when it did).")
      .def_property_readonly("timings", &timings_dict,
                             "Seconds per stage in order, and 'total' (the registration's wall time).")
      .def_property_readonly(
          "information",
          [](const Registration& g) {
            return to_numpy(Eigen::MatrixXd(g.r.refine ? g.r.refine->information : Eigen::Matrix<double, 6, 6>::Zero()));
          },
          "6x6 information matrix of the final ICP pairs, (rx, ry, rz, tx, ty, tz); zeros without a refiner.")
      .def_property_readonly(
          "truth", [](const Registration& g) -> py::object { return g.truth ? py::object(to_numpy(*g.truth)) : py::none(); },
          "The ground-truth T_target_source used for the errors, or None.")
      .def_property_readonly(
          "rotation_error_deg",
          [](const Registration& g) -> py::object {
            if (!g.truth) return py::none();
            return py::float_(rotation_error_deg(g.r.T_target_source, *g.truth));
          },
          "Angle of T's rotation against the truth's, degrees (None without truth).")
      .def_property_readonly(
          "translation_error_m",
          [](const Registration& g) -> py::object {
            if (!g.truth) return py::none();
            return py::float_(translation_error_m(g.r.T_target_source, *g.truth));
          },
          "Distance between T's and the truth's translations, metres (None without truth).")
      .def_property_readonly("source_keypoints", [](const Registration& g) { return g.r.source_keypoints; })
      .def_property_readonly("target_keypoints", [](const Registration& g) { return g.r.target_keypoints; })
      .def_property_readonly("source_cloud", [](const Registration& g) { return std::const_pointer_cast<Cloud>(g.r.source.cloud); },
                             "The source after preprocessing (what the refiner registered).")
      .def_property_readonly("target_cloud", [](const Registration& g) { return std::const_pointer_cast<Cloud>(g.r.target.cloud); },
                             "The target after preprocessing.")
      .def_readonly("started_at", &Registration::started_at,
                    "When the C++ work began, in seconds on time.monotonic()'s clock.")
      .def_readonly("finished_at", &Registration::finished_at,
                    "When it ended (time.monotonic()'s clock): concurrent registrations overlap in time.")
      .def("as_dict", &result_dict, "The result as `reglab run --json` prints it (T_target_source as nested lists).")
      .def("__repr__", [](const Registration& g) {
        std::string s = "<reglab.Registration fitness " + std::to_string(g.r.fitness) + ", " +
                        (g.r.converged ? "converged" : "not converged: " + g.r.reason);
        if (g.truth)
          s += ", error " + std::to_string(rotation_error_deg(g.r.T_target_source, *g.truth)) + " deg / " +
               std::to_string(translation_error_m(g.r.T_target_source, *g.truth)) + " m";
        return s + ">";
      });
}

void bind_pipeline_class(py::module_& m) {
  py::class_<PyPipeline>(m, "Pipeline", R"doc(
A registration pipeline: preprocess filters -> detector -> descriptor ->
aligner -> refiner, as in a pipeline YAML file (DESIGN section 5).

    p = reglab.Pipeline.from_yaml("pipelines/paper-best.yaml")
    p = reglab.Pipeline({"preprocess": [{"voxel_grid": {"leaf": "1cm"}}],
                         "refiner": {"icp_point_to_plane": {"max_iterations": 50}}})
    result = p.register(source, target, truth=T)

A dict has the file's schema and is validated by the same code: a mistake
raises reglab.InputError with the file's message and fix, its `key` naming the
dict entry. Plugins come from the build tree's or the installed plugin folder,
REGLAB_PLUGIN_PATH and `plugin_paths` (searched first).
)doc")
      .def(py::init([](py::handle spec, py::handle plugin_paths, bool allow_plugin_paths) {
             return pipeline_from_dict(spec, plugin_paths, allow_plugin_paths);
           }),
           "spec"_a, "plugin_paths"_a = py::none(), "allow_plugin_paths"_a = false,
           R"doc(A pipeline from a dict with the YAML file's keys (reglab, name, preprocess,
coarse_preprocess, detector, descriptor, aligner, refiner, plugin_paths).

Values may be str ("3cm", "6res"), int, float, bool or lists. allow_plugin_paths
lets the dict's `plugin_paths` load libraries (the CLI's --allow-pipeline-plugin-paths).)doc")
      .def_static(
          "from_yaml",
          [](py::handle path, py::handle plugin_paths, bool allow_plugin_paths) {
            const std::string file = path_argument(path, "path");
            return make_pipeline(plugin_paths,
                                 [&](Registry& r) { return load_pipeline(file, r, {allow_plugin_paths}); });
          },
          "path"_a, "plugin_paths"_a = py::none(), "allow_plugin_paths"_a = false,
          "Reads and validates a pipeline YAML file (errors: reglab.InputError with file, line, column and fix).")
      .def_static(
          "default",
          [](py::handle plugin_paths) {
            return make_pipeline(plugin_paths, [](Registry& r) { return load_default_pipeline(r); });
          },
          "plugin_paths"_a = py::none(), "pipelines/default.yaml as built into reglab (what `reglab run` uses).")
      .def_property_readonly("name", [](const PyPipeline& p) { return p.spec.name; })
      .def_property_readonly("file", [](const PyPipeline& p) { return p.spec.file; },
                             "The file it was read from ('<dict>' for a dict).")
      .def_property_readonly("has_coarse", [](const PyPipeline& p) { return p.spec.aligner.has_value(); },
                             "True when it has a detector, descriptor and aligner (init is then refused).")
      .def("register", &register_pair, "source"_a, "target"_a, "init"_a = py::none(), "truth"_a = py::none(),
           "threads"_a = py::none(), R"doc(Registers source onto target; returns a Registration.

source, target: a reglab.Cloud, a reglab.Frame, an (N, 3) float array or an
    open3d.geometry.PointCloud (arrays are copied; Clouds and Frames are not).
init: 4x4 initial T_target_source for a refine-only pipeline (refused, as by
    `reglab run --init`, when the pipeline has an aligner).
truth: 4x4 ground-truth T_target_source; the errors are then in the result.
    Without it, two Frames with poses give it (as `reglab run --data`).
threads: the thread budget of this call (None/0: the process's, all cores).

The GIL is released while C++ works: registrations in several Python threads
run in parallel. The same inputs give the same result as `reglab run`, bit for bit.)doc")
      .def("__repr__", &pipeline_repr);
}

py::list plugin_params(const ParamTable& table) {
  py::list out;
  for (const auto& s : table.specs()) {
    py::dict p("name"_a = s.name, "type"_a = to_string(s.type), "default"_a = s.default_str(), "doc"_a = s.doc);
    if (!s.unit.empty()) p["unit"] = s.unit;
    if (s.min) p["min"] = *s.min;
    if (s.max) p["max"] = *s.max;
    if (!s.choices.empty()) p["choices"] = s.choices;
    if (!s.range_str().empty()) p["range"] = s.range_str();
    out.append(p);
  }
  return out;
}

py::list plugins(py::handle kind, py::handle plugin_paths) {
  const auto registry = registry_for(path_list(plugin_paths, "plugin_paths"));
  std::optional<Kind> k;
  if (!kind.is_none()) {
    const std::string text = py::str(kind);
    k = kind_from_string(text);
    if (!k)
      throw InputError("unknown plugin kind '" + text + "'",
                       "use one of source, filter, detector, descriptor, aligner, refiner");
  }
  py::list out;
  for (const auto& e : registry->entries())
    if (!k || e.info->kind == *k)
      out.append(py::dict("name"_a = e.info->name, "kind"_a = to_string(e.info->kind), "version"_a = e.info->version,
                          "library"_a = e.library, "summary"_a = e.info->summary,
                          "params"_a = plugin_params(e.info->params)));
  return out;
}

py::tuple load_pair_py(py::handle path, py::handle plugin_paths) {
  const std::string file = path_argument(path, "data");
  const auto registry = registry_for(path_list(plugin_paths, "plugin_paths"));
  FramePair pair;
  {
    py::gil_scoped_release release;
    const DataSpec data = load_data(file, *registry);
    pair = load_pair(data, *registry);
  }
  const py::object truth = pair.T_target_source ? py::object(to_numpy(*pair.T_target_source)) : py::none();
  return py::make_tuple(std::move(pair.source), std::move(pair.target), truth);
}

}  // namespace

PyPipeline pipeline_argument(py::handle pipeline, py::handle plugin_paths) {
  if (py::isinstance<PyPipeline>(pipeline)) return pipeline.cast<PyPipeline>();
  if (py::isinstance<py::dict>(pipeline)) return pipeline_from_dict(pipeline, plugin_paths, false);
  if (py::isinstance<py::str>(pipeline) || py::isinstance(pipeline, py::module_::import("os").attr("PathLike"))) {
    const std::string file = path_argument(pipeline, "pipeline");
    return make_pipeline(plugin_paths, [&](Registry& r) { return load_pipeline(file, r); });
  }
  throw py::type_error("pipeline: expected a reglab.Pipeline, a pipeline YAML file or a dict, got " +
                       std::string(py::str(py::type::handle_of(pipeline).attr("__name__"))));
}

void bind_pipelines(py::module_& m) {
  bind_registration(m);
  bind_pipeline_class(m);
  m.def("plugins", &plugins, "kind"_a = py::none(), "plugin_paths"_a = py::none(), R"doc(The plugin tables, as dicts.

One dict per plugin, in the registry's order: name, kind, version, library,
summary and params (a list of dicts: name, type, default, doc and, when set,
unit, min, max, choices, range), the same as `reglab plugins --json`.
kind: only that kind (source, filter, detector, descriptor, aligner, refiner).
plugin_paths: extra plugin folders, searched first.)doc");
  m.def("load_pair", &load_pair_py, "data"_a, "plugin_paths"_a = py::none(), R"doc(The two frames of a data file.

Reads a YAML file with a `data:` block (a source plugin and frame indices, as
`reglab run --data`) and returns (source, target, truth): two Frames and the
ground-truth T_target_source from their poses (None when the source has none).)doc");
}

}  // namespace reglab::python
