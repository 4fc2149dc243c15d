// Study files: parsing, validation (everything before the first cell runs) and
// expansion into cells with stable ids and per-cell seeds.
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <set>
#include <tuple>

#include "reglab/engine/study.hpp"
#include "reglab/yaml_util.hpp"
#include "kind.hpp"
#include "study_internal.hpp"

namespace fs = std::filesystem;
using nlohmann::json;

namespace reglab {

namespace {

// the keys of a study file and of an experiment, then every kind's option keys
std::vector<std::string> with_kind_options(std::vector<std::string> keys) {
  for (const auto& k : kind_option_keys()) keys.push_back(k);
  return keys;
}
std::vector<std::string> top_keys() {
  return with_kind_options({"reglab", "study", "description", "kind", "seed", "repeats", "data", "transforms",
                            "matrix", "sweep", "experiments"});
}
std::vector<std::string> experiment_keys() {
  return with_kind_options({"name", "kind", "data", "transforms", "matrix", "sweep", "repeats", "description"});
}
const std::vector<std::string> kStages = {"detector", "descriptor", "aligner", "refiner"};

std::string resolve_relative(const std::string& file, const std::string& path) {
  if (path.empty() || fs::path(path).is_absolute()) return path;
  const fs::path base = fs::path(file).parent_path();
  std::error_code ec;
  if (!base.empty() && fs::exists(base / path, ec)) return (base / path).lexically_normal().string();
  return path;
}

}  // namespace

long long yaml_integer(const YAML::Node& n, const std::string& file, const std::string& key, long long min) {
  const std::string s = scalar(n, file, key);
  char* end = nullptr;
  const long long v = std::strtoll(s.c_str(), &end, 10);
  if (s.empty() || *end != '\0' || v < min)
    throw InputError("`" + key + "` must be an integer >= " + std::to_string(min) + ", not '" + s + "'",
                     "write e.g. `" + key + ": " + std::to_string(std::max(min, 1LL)) + "`", yaml_location(file, n));
  return v;
}

bool yaml_boolean(const YAML::Node& v, const std::string& file, const std::string& key) {
  const std::string t = scalar(v, file, key);
  if (t == "true" || t == "on" || t == "yes") return true;
  if (t == "false" || t == "off" || t == "no") return false;
  throw InputError("`" + key + "` must be true or false, not '" + t + "'", "write `" + key + ": true`",
                   yaml_location(file, v));
}

namespace {


// One stage entry of the matrix: a plugin name (keeping the base's parameters when
// the base uses the same plugin) or {plugin: {params}}.
StageSpec matrix_stage(const YAML::Node& node, Kind kind, const std::optional<StageSpec>& base,
                       const std::string& file, const Registry& registry) {
  std::string plugin;
  YAML::Node params;
  if (node.IsScalar()) {
    plugin = node.Scalar();
  } else if (node.IsMap() && node.size() == 1) {
    plugin = node.begin()->first.Scalar();
    params = node.begin()->second;
  } else {
    throw InputError(std::string("a matrix ") + to_string(kind) + " entry must name one plugin",
                     "write a name (`iss3d`) or `{iss3d: {salient_radius: 6res}}`", yaml_location(file, node));
  }
  const Location where = node.IsMap() ? yaml_location(file, node.begin()->first) : yaml_location(file, node);
  const PluginEntry& entry = registry.require(kind, plugin, where);
  StageSpec s{plugin, entry.info->params.defaults(), where};
  if (base && base->plugin == plugin) s.params = base->params;
  if (params && !params.IsNull()) {
    if (!params.IsMap())
      throw InputError("the parameters of '" + plugin + "' must be a map", "write `" + plugin + ": {key: value}`",
                       yaml_location(file, params));
    read_params(entry.info->params, params, file, plugin, s.params);
  }
  return s;
}

std::optional<StageSpec>& stage_of(PipelineSpec& p, const std::string& stage) {
  if (stage == "detector") return p.detector;
  if (stage == "descriptor") return p.descriptor;
  if (stage == "aligner") return p.aligner;
  return p.refiner;
}

std::string stage_name(const std::optional<StageSpec>& s) { return s ? s->plugin : ""; }

std::vector<PipelineSpec> parse_matrix(const YAML::Node& m, const std::string& file, Registry& registry) {
  const Location where = yaml_location(file, m);
  std::vector<PipelineSpec> out;
  auto load_list = [&](const YAML::Node& list) {
    if (!list.IsSequence() || list.size() == 0)
      throw InputError("the matrix is empty", "list pipeline files, e.g. `matrix: [../paper-best.yaml]`",
                       yaml_location(file, list));
    for (const auto& item : list) {
      const std::string path = resolve_relative(file, scalar(item, file, "matrix"));
      try {
        out.push_back(load_pipeline(path, registry));
      } catch (const InputError& e) {
        if (e.where().file == path && e.message() == "no such file")
          throw InputError("pipeline file '" + path + "' does not exist", "paths are relative to the study file",
                           yaml_location(file, item));
        throw;
      }
    }
  };
  if (m.IsSequence()) {
    load_list(m);
    return out;
  }
  if (!m.IsMap())
    throw InputError("`matrix` must be a map or a list of pipeline files",
                     "write `matrix: {base: ../paper-best.yaml, detector: [iss3d, sift3d]}`", where);
  check_keys(m, {"base", "pipelines", "detector", "descriptor", "aligner", "refiner"}, file, "matrix");
  if (m["pipelines"]) {
    if (m.size() > 1)
      throw InputError("`matrix: {pipelines: [...]}` cannot be combined with other matrix keys",
                       "give either a list of pipelines, or a base with lists per stage", where);
    load_list(m["pipelines"]);
    return out;
  }
  if (!m["base"])
    throw InputError("the matrix has no `base` pipeline", "write `base: ../paper-best.yaml` (relative to the study)",
                     where);
  const std::string base_path = resolve_relative(file, scalar(m["base"], file, "base"));
  PipelineSpec base;
  try {
    base = load_pipeline(base_path, registry);
  } catch (const InputError& e) {
    if (e.where().file == base_path && e.message() == "no such file")
      throw InputError("base pipeline '" + base_path + "' does not exist", "paths are relative to the study file",
                       yaml_location(file, m["base"]));
    throw;
  }
  out.push_back(base);
  const Kind kinds[] = {Kind::Detector, Kind::Descriptor, Kind::Aligner, Kind::Refiner};
  for (size_t k = 0; k < kStages.size(); ++k) {
    const YAML::Node list = m[kStages[k]];
    if (!list) continue;
    if (!list.IsSequence() || list.size() == 0)
      throw InputError("the matrix list `" + kStages[k] + "` is empty",
                       "give at least one plugin, e.g. `" + kStages[k] + ": [" +
                           (k == 0 ? "iss3d" : k == 1 ? "shot" : k == 2 ? "ransac" : "icp_point_to_plane") + "]`",
                       yaml_location(file, list));
    std::vector<PipelineSpec> next;
    for (const PipelineSpec& p : out)
      for (const auto& item : list) {
        PipelineSpec q = p;
        stage_of(q, kStages[k]) = matrix_stage(item, kinds[k], stage_of(q, kStages[k]), file, registry);
        next.push_back(q);
      }
    out = std::move(next);
  }
  for (PipelineSpec& p : out) {
    std::string name;
    for (const auto& s : kStages)
      if (const auto& st = stage_of(p, s)) name += (name.empty() ? "" : "-") + st->plugin;
    p.name = name;
  }
  return out;
}

// Sweep values as text the parameter table accepts, and their SI abscissae.
SweepSpec parse_sweep(const YAML::Node& n, const std::string& file, const std::vector<PipelineSpec>& pipelines,
                      const Registry& registry) {
  SweepSpec s;
  s.where = yaml_location(file, n);
  if (!n.IsMap())
    throw InputError("`sweep` must be a map", "write `sweep: {param: descriptor.radius, from: 1cm, to: 5cm, steps: 9}`",
                     s.where);
  // `sweep: {descriptor.radius: {from: .., to: ..}}` reads naturally but is not
  // the format: name the right one instead of guessing a near key
  for (auto it = n.begin(); it != n.end(); ++it) {
    const std::string key = it->first.Scalar();
    if (key.find('.') != std::string::npos && (it->second.IsMap() || it->second.IsSequence()))
      throw InputError("the sweep names its parameter with `param:`, not as a key ('" + key + "')",
                       "write `sweep: {param: " + key + ", from: 1cm, to: 5cm, steps: 9}` (or `values: [...]`)",
                       yaml_location(file, it->first));
  }
  check_keys(n, {"param", "from", "to", "steps", "values"}, file, "sweep");
  if (!n["param"])
    throw InputError("the sweep names no parameter", "write `param: descriptor.radius` (stage.parameter)", s.where);
  const std::string path = scalar(n["param"], file, "param");
  const Location pwhere = yaml_location(file, n["param"]);
  const auto dot = path.find('.');
  if (dot == std::string::npos)
    throw InputError("sweep parameter '" + path + "' must be stage.parameter", "write e.g. `descriptor.radius`", pwhere);
  s.stage = path.substr(0, dot);
  s.param = path.substr(dot + 1);
  if (std::find(kStages.begin(), kStages.end(), s.stage) == kStages.end()) {
    const std::string guess = did_you_mean(s.stage, kStages);
    throw InputError("unknown stage '" + s.stage + "' in sweep parameter '" + path + "'",
                     guess.empty() ? "use detector, descriptor, aligner or refiner" : "did you mean '" + guess + "'?",
                     pwhere);
  }
  // every pipeline of the matrix must have the parameter, with one type
  std::optional<ParamType> type;
  const ParamSpec* spec = nullptr;
  for (const PipelineSpec& p : pipelines) {
    PipelineSpec copy = p;
    const auto& st = stage_of(copy, s.stage);
    if (!st)
      throw InputError("the sweep is over " + path + " but pipeline '" + p.name + "' has no " + s.stage,
                       "add a " + s.stage + " to the pipeline or sweep another stage", pwhere);
    const ParamTable& table = registry.require(kind_of_stage(s.stage), st->plugin).info->params;
    const ParamSpec* ps = table.find(s.param);
    if (!ps) {
      const std::string guess = did_you_mean(s.param, table.names());
      std::string known;
      for (const auto& k : table.names()) known += (known.empty() ? "" : ", ") + k;
      throw InputError("plugin '" + st->plugin + "' has no parameter '" + s.param + "' to sweep",
                       guess.empty() ? "its parameters: " + known : "did you mean '" + s.stage + "." + guess + "'?",
                       pwhere);
    }
    if (type && *type != ps->type)
      throw InputError("'" + path + "' has different types across the matrix", "sweep a parameter all entries share",
                       pwhere);
    type = ps->type;
    spec = ps;
  }
  const ParamType t = *type;
  if (t != ParamType::Length && t != ParamType::Double && t != ParamType::Int && t != ParamType::Angle)
    throw InputError("'" + path + "' is a " + to_string(t) + " parameter; only numbers can be swept",
                     "sweep a length, angle, int or double parameter", pwhere);
  std::vector<std::string> raw;
  if (n["values"]) {
    if (n["from"] || n["to"] || n["steps"])
      throw InputError("give either `values` or `from/to/steps`", "remove one of them", s.where);
    raw = string_list(n["values"], file, "values");
    if (raw.empty()) throw InputError("the sweep has no values", "list at least one", yaml_location(file, n["values"]));
  } else {
    for (const char* k : {"from", "to", "steps"})
      if (!n[k])
        throw InputError(std::string("the sweep has no `") + k + "`",
                         "write `from: 1cm, to: 5cm, steps: 9` (steps = number of values, ends included)", s.where);
  }
  // parse one text into (SI value, in_resolution)
  auto parse_one = [&](const std::string& text, const Location& where) -> std::pair<double, bool> {
    if (t == ParamType::Length) {
      const Length l = parse_length(text, where);
      return {l.value, l.in_resolution};
    }
    if (t == ParamType::Angle) return {parse_angle(text, where), false};
    char* end = nullptr;
    const double v = std::strtod(text.c_str(), &end);
    if (text.empty() || *end != '\0')
      throw InputError("'" + text + "' is not a plain number, as " + path + " (" + to_string(t) + ") needs",
                       "write a number without a unit", where);
    return {v, false};
  };
  std::vector<std::pair<double, bool>> values;
  if (!raw.empty()) {
    for (const auto& r : raw) values.push_back(parse_one(r, yaml_location(file, n["values"])));
  } else {
    const auto a = parse_one(scalar(n["from"], file, "from"), yaml_location(file, n["from"]));
    const auto b = parse_one(scalar(n["to"], file, "to"), yaml_location(file, n["to"]));
    if (a.second != b.second)
      throw InputError("`from` and `to` have incompatible units (one in res, one metric)",
                       "give both as lengths (1cm, 5cm) or both in res (4res, 12res)", yaml_location(file, n["to"]));
    const long long steps = yaml_integer(n["steps"], file, "steps", 1);
    if (steps > 10000)
      throw InputError("a sweep of " + std::to_string(steps) + " steps", "use at most 10000", yaml_location(file, n["steps"]));
    for (long long i = 0; i < steps; ++i) {
      const double v = steps == 1 ? a.first : a.first + (b.first - a.first) * static_cast<double>(i) / (steps - 1);
      values.emplace_back(t == ParamType::Int ? std::round(v) : v, a.second);
    }
  }
  for (const auto& [v, res] : values) {
    std::string text;
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.10g", t == ParamType::Angle ? v * 180.0 / M_PI : v);
    text = buf;
    if (res) text += "res";
    if (t == ParamType::Angle) text += "deg";
    if (t == ParamType::Int) text = std::to_string(static_cast<long long>(v));
    // range check through the table, at the sweep's position
    ParamTable probe({*spec});
    probe.parse_value(*spec, text, s.where);
    s.values.push_back(text);
    s.xs.push_back(v);
  }
  return s;
}

std::vector<TransformSpec> parse_transforms(const YAML::Node& n, const std::string& file) {
  std::vector<TransformSpec> out;
  if (!n.IsSequence())
    throw InputError("`transforms` must be a list",
                     "write `transforms:\\n  - {rotate: {axis: [x, y, z], degrees: [5, 40]}}`", yaml_location(file, n));
  for (const auto& item : n) {
    const Location where = yaml_location(file, item);
    if (!item.IsMap() || item.size() != 1)
      throw InputError("a transform must be one of rotate, translate, scale, none",
                       "write e.g. `{rotate: {axis: [x], degrees: [5]}}`", where);
    const std::string type = item.begin()->first.Scalar();
    const YAML::Node body = item.begin()->second;
    const Location twhere = yaml_location(file, item.begin()->first);
    if (type == "none") {
      TransformSpec t;
      t.label = "none";
      t.where = twhere;
      out.push_back(t);
      continue;
    }
    if (type != "rotate" && type != "translate" && type != "scale") {
      const std::string guess = did_you_mean(type, {"rotate", "translate", "scale", "none"});
      throw InputError("unknown transform '" + type + "'",
                       guess.empty() ? "use rotate, translate, scale or none" : "did you mean '" + guess + "'?", twhere);
    }
    if (!body.IsMap())
      throw InputError("the `" + type + "` transform needs a map", "write e.g. `{rotate: {axis: [x], degrees: [5]}}`",
                       twhere);
    if (type == "rotate") {
      check_keys(body, {"axis", "degrees"}, file, "rotate");
      if (!body["axis"] || !body["degrees"])
        throw InputError("`rotate` needs `axis` and `degrees`", "write `{rotate: {axis: [x, y, z], degrees: [5, 40]}}`",
                         twhere);
      for (const auto& ax : string_list(body["axis"], file, "axis")) {
        Eigen::Vector3d a;
        if (ax == "x") a = Eigen::Vector3d::UnitX();
        else if (ax == "y") a = Eigen::Vector3d::UnitY();
        else if (ax == "z") a = Eigen::Vector3d::UnitZ();
        else
          throw InputError("unknown rotation axis '" + ax + "'", "use x, y or z", yaml_location(file, body["axis"]));
        for (const auto& d : string_list(body["degrees"], file, "degrees")) {
          const double rad = parse_angle(d, yaml_location(file, body["degrees"]));
          TransformSpec t;
          t.type = TransformSpec::Type::Rotate;
          t.axis = a;
          t.degrees = rad * 180.0 / M_PI;
          char buf[64];
          std::snprintf(buf, sizeof buf, "rotate %s %gdeg", ax.c_str(), t.degrees);
          t.label = buf;
          t.where = twhere;
          out.push_back(t);
        }
      }
    } else if (type == "translate") {
      check_keys(body, {"random"}, file, "translate");
      if (!body["random"])
        throw InputError("`translate` needs `random: [lengths]`", "write `{translate: {random: [0.5m, 1.5m]}}`", twhere);
      for (const auto& d : string_list(body["random"], file, "random")) {
        const Length l = parse_length(d, yaml_location(file, body["random"]));
        if (l.in_resolution || l.value <= 0)
          throw InputError("a translation distance must be a positive metric length, not '" + d + "'",
                           "write e.g. 0.5m or 50cm", yaml_location(file, body["random"]));
        TransformSpec t;
        t.type = TransformSpec::Type::Translate;
        t.distance_m = l.value;
        char buf[64];
        std::snprintf(buf, sizeof buf, "translate %gm", l.value);
        t.label = buf;
        t.where = twhere;
        out.push_back(t);
      }
    } else {
      check_keys(body, {"factor"}, file, "scale");
      if (!body["factor"])
        throw InputError("`scale` needs `factor: [numbers]`", "write `{scale: {factor: [0.8, 1.25]}}`", twhere);
      for (const auto& d : string_list(body["factor"], file, "factor")) {
        char* end = nullptr;
        const double f = std::strtod(d.c_str(), &end);
        if (d.empty() || *end != '\0' || !(f > 0) || !std::isfinite(f))
          throw InputError("a scale factor must be a positive number, not '" + d + "'", "write e.g. 1.25",
                           yaml_location(file, body["factor"]));
        TransformSpec t;
        t.type = TransformSpec::Type::Scale;
        t.factor = f;
        char buf[64];
        std::snprintf(buf, sizeof buf, "scale %g", f);
        t.label = buf;
        t.where = twhere;
        out.push_back(t);
      }
    }
  }
  if (out.empty())
    throw InputError("the transform list is empty", "list at least one transform, or `- {none: {}}`",
                     yaml_location(file, n));
  return out;
}

DataEntry parse_data_entry(const YAML::Node& item, size_t index, const std::string& file, const Registry& registry) {
  DataEntry d;
  d.where = yaml_location(file, item);
  if (!item.IsMap())
    throw InputError("a data entry must be a map", "write `- {kinect2: {mode: simulate, views: 24}, pairs: neighbours}`",
                     d.where);
  std::string plugin;
  YAML::Node params;
  Location pwhere;
  const std::vector<std::string> entry_keys = {"pairs", "max_pairs", "label"};
  for (auto it = item.begin(); it != item.end(); ++it) {
    const std::string key = it->first.Scalar();
    if (std::find(entry_keys.begin(), entry_keys.end(), key) != entry_keys.end()) continue;
    // a misspelt entry key beside a source is not a second source
    if (!registry.find(Kind::Source, key)) {
      std::vector<std::string> candidates = entry_keys;
      for (const auto& n : registry.names(Kind::Source)) candidates.push_back(n);
      const std::string guess = did_you_mean(key, candidates);
      throw InputError("unknown data key or source plugin '" + key + "'",
                       guess.empty() ? "the keys of a data entry are one source plugin (`reglab plugins --kind "
                                       "source`), pairs, max_pairs and label"
                                     : "did you mean '" + guess + "'?",
                       yaml_location(file, it->first));
    }
    if (!plugin.empty())
      throw InputError("a data entry names two sources ('" + plugin + "' and '" + key + "')",
                       "one source plugin per entry; the other keys are pairs, max_pairs, label",
                       yaml_location(file, it->first));
    plugin = key;
    params = it->second;
    pwhere = yaml_location(file, it->first);
  }
  if (plugin.empty())
    throw InputError("the data entry names no source plugin", "write e.g. `{files: {paths: [a.pcd]}, pairs: moved_copy}`",
                     d.where);
  const PluginEntry* entry = registry.find(Kind::Source, plugin);
  d.source = StageSpec{plugin, entry->info->params.defaults(), pwhere};
  if (params && !params.IsNull()) {
    if (!params.IsMap())
      throw InputError("the parameters of '" + plugin + "' must be a map", "write `" + plugin + ": {key: value}`",
                       yaml_location(file, params));
    read_params(entry->info->params, params, file, plugin, d.source.params);
  }
  for (const auto& ps : entry->info->params.specs()) {
    if (!d.source.params.given(ps.name)) continue;
    if (ps.type == ParamType::String) {
      d.source.params.set_value(ps.name, resolve_relative(file, d.source.params.str(ps.name)), true);
    } else if (ps.type == ParamType::List) {
      auto items = d.source.params.list(ps.name);
      for (auto& i : items) i = resolve_relative(file, i);
      d.source.params.set_value(ps.name, items, true);
    }
  }
  if (!item["pairs"])
    throw InputError("the data entry has no `pairs`",
                     "write `pairs: neighbours` (consecutive frames, ground truth from their poses) or "
                     "`pairs: moved_copy` (each frame against a transformed copy of itself)",
                     d.where);
  const std::string pairs = scalar(item["pairs"], file, "pairs");
  if (pairs == "neighbours") d.pairs = DataEntry::Pairs::Neighbours;
  else if (pairs == "moved_copy") d.pairs = DataEntry::Pairs::MovedCopy;
  else if (pairs == "exact_copy") d.pairs = DataEntry::Pairs::ExactCopy;
  else if (pairs == "sequence") d.pairs = DataEntry::Pairs::Sequence;
  else {
    const std::string guess = did_you_mean(pairs, {"neighbours", "moved_copy", "exact_copy", "sequence"});
    throw InputError("unknown pairs '" + pairs + "'",
                     guess.empty() ? "use neighbours, moved_copy, exact_copy or sequence" : "did you mean '" + guess + "'?",
                     yaml_location(file, item["pairs"]));
  }
  if (item["max_pairs"]) d.max_pairs = static_cast<size_t>(yaml_integer(item["max_pairs"], file, "max_pairs", 1));
  d.id = plugin + "#" + std::to_string(index);
  d.label = item["label"] ? scalar(item["label"], file, "label") : plugin + " " + pairs;

  // how many frames: the source says, or max_pairs bounds it
  auto source = registry.create<Source>(plugin, d.source.params);
  const std::optional<size_t> n = source->size();
  // N pairs of N + 1 frames; a copy pairs each frame with itself
  const bool chained = d.pairs == DataEntry::Pairs::Neighbours || d.pairs == DataEntry::Pairs::Sequence;
  const size_t need = d.max_pairs == 0 ? 0 : (chained ? d.max_pairs + 1 : d.max_pairs);
  if (!n && need == 0)
    throw InputError("source '" + plugin + "' does not know its length", "give `max_pairs: N`", d.where);
  if (n && need > *n)
    throw InputError("max_pairs " + std::to_string(d.max_pairs) + " needs " + std::to_string(need) +
                         " frames but the source has " + std::to_string(*n),
                     "lower max_pairs or give the source more frames", yaml_location(file, item["max_pairs"]));
  d.frames = need ? need : *n;
  if (chained && d.frames < 2)
    throw InputError("`pairs: " + pairs + "` needs at least two frames", "give the source more frames (e.g. views: 24)",
                     d.where);
  return d;
}

// The kinds whose option `key` is, as text: "the sequence kind", "the a or b kind".
std::string owners_of(const std::string& key) {
  std::string owners;
  for (const auto& name : kind_names())
    for (const auto& k : find_kind(name)->option_keys())
      if (k == key) owners += (owners.empty() ? "" : " or ") + name;
  return "the " + owners + " kind";
}

// The kind's options: its own keys from the experiment (or the top-level
// defaults); another kind's option in the experiment's own map is an error (a
// typo elsewhere must not pass silently).
void parse_kind_options(ExperimentSpec& e, const StudyKind& k, const YAML::Node& n, const YAML::Node& root,
                        const std::string& file) {
  const auto own = k.option_keys();
  for (const auto& key : kind_option_keys())
    if (n[key] && std::find(own.begin(), own.end(), key) == own.end())
      throw InputError("`" + key + "` is an option of " + owners_of(key) + ", not of '" + e.kind + "'",
                       "remove it, or use the kind it belongs to", yaml_location(file, n[key]));
  e.options = k.parse_options(
      [&](const std::string& key) -> YAML::Node { return n[key] ? n[key] : root[key]; }, file);
}

std::string shape_name(DataEntry::Pairs p) {
  switch (p) {
    case DataEntry::Pairs::Neighbours:
      return "neighbours";
    case DataEntry::Pairs::Sequence:
      return "sequence";
    case DataEntry::Pairs::ExactCopy:
      return "exact_copy";
    case DataEntry::Pairs::MovedCopy:
      break;
  }
  return "moved_copy";
}
const DataEntry::Pairs kShapes[] = {DataEntry::Pairs::Neighbours, DataEntry::Pairs::MovedCopy,
                                    DataEntry::Pairs::ExactCopy, DataEntry::Pairs::Sequence};

// "`pairs: neighbours` or `pairs: moved_copy`": the shapes a kind runs
std::string shapes_of(const StudyKind& k) {
  std::string t;
  for (const auto p : kShapes)
    if (k.runs(p)) t += (t.empty() ? "" : " or ") + ("`pairs: " + shape_name(p) + "`");
  return t;
}

// The experiment's data: the listed entries, or every entry of a shape the kind runs.
void select_data(ExperimentSpec& e, const StudyKind& k, const YAML::Node& n, const YAML::Node& root,
                 const StudySpec& study, const std::string& file) {
  const bool listed = n["data"] && &n != &root;
  if (listed) {
    for (const auto& item : n["data"]) {
      const long long i = yaml_integer(item, file, "data", 0);
      if (static_cast<size_t>(i) >= study.data.size())
        throw InputError("data index " + std::to_string(i) + " does not exist (the study has " +
                             std::to_string(study.data.size()) + " data entries)",
                         "give indices into the top-level `data` list, from 0", yaml_location(file, item));
      e.data.push_back(static_cast<size_t>(i));
    }
  } else {
    // without a list: every entry the kind runs, so one data list serves all experiments
    for (size_t i = 0; i < study.data.size(); ++i)
      if (k.runs(study.data[i].pairs)) e.data.push_back(i);
    if (e.data.empty())
      throw InputError("kind '" + e.kind + "' runs " + shapes_of(k) + " data, and the study has no " + shapes_of(k) +
                           " data",
                       "add a data entry with " + shapes_of(k) + " (e.g. `- {kinect2: {mode: simulate, views: 36}, " +
                           shapes_of(k).substr(1, shapes_of(k).find('`', 1) - 1) + "}`)",
                       e.where);
  }
  for (size_t di : e.data) {
    const DataEntry& d = study.data[di];
    if (k.runs(d.pairs)) continue;
    std::vector<std::string> runners;
    for (const auto& name : kind_names())
      if (find_kind(name)->runs(d.pairs)) runners.push_back(name);
    const std::string which = runners.size() == 1 ? "only the " + runners[0] + " kind runs"
                                                  : "kind '" + e.kind + "' does not run";
    throw InputError("data '" + d.label + "' is a `pairs: " + shape_name(d.pairs) + "` entry, which " + which,
                     listed ? "list the data entries of experiment '" + e.name + "' with `data: [indices]` of " +
                                  shapes_of(k) + " entries"
                            : "give it " + shapes_of(k) + ", or list the experiment's data with `data: [indices]`",
                     listed ? yaml_location(file, n["data"]) : d.where);
  }
}

ExperimentSpec parse_experiment(const YAML::Node& n, const YAML::Node& root, const StudySpec& study,
                                const std::string& file, Registry& registry) {
  ExperimentSpec e;
  e.where = yaml_location(file, n);
  auto get = [&](const char* key) -> YAML::Node {
    // an experiment's own key, else the top-level default (an invalid node when neither)
    if (n[key]) return n[key];
    return root[key];
  };
  e.name = n["name"] ? scalar(n["name"], file, "name") : study.name;
  const YAML::Node kind = get("kind");
  if (!kind)
    throw InputError("no `kind`", "write `kind: repeatability`, `matching`, `alignment` or `sequence`", e.where);
  e.kind = scalar(kind, file, "kind");
  const StudyKind* k = find_kind(e.kind);
  if (!k) {
    const std::string guess = did_you_mean(e.kind, kind_names());
    std::string known;
    for (const auto& s : kind_names()) known += (known.empty() ? "" : ", ") + s;
    throw InputError("unknown study kind '" + e.kind + "'",
                     guess.empty() ? "known kinds: " + known : "did you mean '" + guess + "'?",
                     yaml_location(file, kind));
  }
  if (const YAML::Node r = get("repeats")) e.repeats = static_cast<int>(yaml_integer(r, file, "repeats", 1));
  if (const YAML::Node t = get("transforms")) e.transforms = parse_transforms(t, file);
  else {
    TransformSpec none;
    none.label = "none";
    e.transforms.push_back(none);
  }
  const YAML::Node m = get("matrix");
  if (!m) throw InputError("no `matrix`", "write `matrix: {base: ../paper-best.yaml}` (relative to the study)", e.where);
  e.pipelines = parse_matrix(m, file, registry);
  if (const YAML::Node s = get("sweep")) e.sweep = parse_sweep(s, file, e.pipelines, registry);
  parse_kind_options(e, *k, n, root, file);
  select_data(e, *k, n, root, study, file);
  k->validate(e, study, file, registry);
  return e;
}

// A top-level option default that no experiment's kind takes is a mistake.
void check_top_level_options(const YAML::Node& root, const StudySpec& s, const std::string& file) {
  for (const auto& key : kind_option_keys()) {
    if (!root[key]) continue;
    bool taken = false;
    for (const auto& e : s.experiments) {
      const auto own = find_kind(e.kind)->option_keys();
      taken = taken || std::find(own.begin(), own.end(), key) != own.end();
    }
    if (!taken)
      throw InputError("`" + key + "` is an option of " + owners_of(key) + ", and no experiment here is one",
                       "remove it, or move it into the experiment it belongs to", yaml_location(file, root[key]));
  }
}

}  // namespace

Kind kind_of_stage(const std::string& stage) {
  if (stage == "detector") return Kind::Detector;
  if (stage == "descriptor") return Kind::Descriptor;
  if (stage == "aligner") return Kind::Aligner;
  return Kind::Refiner;
}

bool is_study_text(const std::string& text) {
  try {
    const YAML::Node root = YAML::Load(text);
    return root.IsMap() && root["study"];
  } catch (const YAML::Exception&) {
    return false;
  }
}

StudySpec parse_study(const std::string& text, const std::string& file, Registry& registry) {
  const YAML::Node root = parse_yaml(text, file);
  if (!root.IsMap())
    throw InputError("a study file must be a YAML map", "start with `reglab: 1` and `study: NAME`", {file, 1, 1});
  check_keys(root, top_keys(), file, "study");
  if (const auto v = root["reglab"]; v && (!v.IsScalar() || v.Scalar() != "1"))
    throw InputError("unsupported study format version", "write `reglab: 1`", yaml_location(file, v));
  StudySpec s;
  s.file = file;
  s.text = text;
  if (!root["study"]) throw InputError("the file has no `study:` name", "write `study: my-study`", {file, 1, 1});
  s.name = scalar(root["study"], file, "study");
  if (const auto v = root["seed"]) s.seed = static_cast<unsigned long long>(yaml_integer(v, file, "seed", 0));
  if (const auto d = root["description"]; d && !d.IsNull()) scalar(d, file, "description");  // free text, one value
  const YAML::Node data = root["data"];
  if (data && !data.IsSequence() && !data.IsNull())
    throw InputError("`data` must be a list of data entries, not a " + std::string(data.IsMap() ? "map" : "single value"),
                     "write each entry as a list item: `data:\\n  - {files: {paths: [a.pcd]}, pairs: moved_copy}`",
                     yaml_location(file, data));
  if (!data || !data.IsSequence() || data.size() == 0)
    throw InputError("the study has no data", "write `data:\\n  - {kinect2: {mode: simulate}, pairs: neighbours}`",
                     data ? yaml_location(file, data) : Location{file, 1, 1});
  for (size_t i = 0; i < data.size(); ++i) s.data.push_back(parse_data_entry(data[i], i, file, registry));
  if (const YAML::Node ex = root["experiments"]) {
    for (const char* k : {"kind", "matrix", "sweep"})
      if (root[k])
        throw InputError(std::string("`") + k + "` at the top level and `experiments` together",
                         "move it into each experiment (top-level transforms, repeats and kind options are defaults)",
                         yaml_location(file, root[k]));
    if (!ex.IsSequence() || ex.size() == 0)
      throw InputError("`experiments` must be a non-empty list", "write `experiments:\\n  - {name: ..., kind: ...}`",
                       yaml_location(file, ex));
    std::set<std::string> names;
    for (const auto& item : ex) {
      if (!item.IsMap())
        throw InputError("an experiment must be a map", "write `- {name: rep, kind: repeatability, matrix: ...}`",
                         yaml_location(file, item));
      check_keys(item, experiment_keys(), file, "experiment");
      if (const auto d = item["description"]; d && !d.IsNull()) scalar(d, file, "description");
      if (!item["name"]) throw InputError("an experiment has no `name`", "write `name: ...`", yaml_location(file, item));
      ExperimentSpec e = parse_experiment(item, root, s, file, registry);
      if (!names.insert(e.name).second)
        throw InputError("two experiments are named '" + e.name + "'", "give each a unique name",
                         yaml_location(file, item["name"]));
      s.experiments.push_back(std::move(e));
    }
    check_top_level_options(root, s, file);
  } else {
    s.experiments.push_back(parse_experiment(root, root, s, file, registry));
  }
  return s;
}

StudySpec load_study(const std::string& file, Registry& registry) {
  return parse_study(read_text_file(file), file, registry);
}

// ---- expansion ---------------------------------------------------------------

std::string hash_hex(const std::string& text) {
  unsigned long long h = 1469598103934665603ULL;  // FNV-1a 64
  for (unsigned char c : text) {
    h ^= c;
    h *= 1099511628211ULL;
  }
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", h);
  return buf;
}

unsigned long long mix_seed(unsigned long long a, const std::string& b) {
  unsigned long long z = a ^ std::stoull(hash_hex(b), nullptr, 16);
  // splitmix64 finaliser
  z += 0x9e3779b97f4a7c15ULL;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  z ^= z >> 31;
  return z & ((1ULL << 52) - 1);  // fits every plugin's integer `seed` range
}

json transform_json(const TransformSpec& t) {
  return {{"type", static_cast<int>(t.type)},
          {"axis", {t.axis.x(), t.axis.y(), t.axis.z()}},
          {"degrees", t.degrees},
          {"distance_m", t.distance_m},
          {"factor", t.factor}};
}

unsigned long long motion_seed(unsigned long long study_seed, const DataEntry& d, size_t target_frame,
                               const TransformSpec& t, int repeat) {
  const json motion = {{"source", stage_json(d.source)}, {"frame", target_frame}, {"transform", transform_json(t)},
                       {"repeat", repeat}};
  return mix_seed(study_seed, motion.dump());
}

json stage_json(const StageSpec& s) {
  json p = json::object();
  for (const auto& [k, v] : s.params.values()) p[k] = value_to_string(v);
  return {{"plugin", s.plugin}, {"params", p}};
}

std::vector<Cell> expand_cells(const StudySpec& spec) {
  std::vector<Cell> cells;
  for (size_t ei = 0; ei < spec.experiments.size(); ++ei) {
    const ExperimentSpec& e = spec.experiments[ei];
    const size_t sweeps = e.sweep ? e.sweep->values.size() : 1;
    const auto variants = find_kind(e.kind)->variants(e);
    for (size_t di : e.data) {
      const DataEntry& d = spec.data[di];
      std::vector<std::pair<size_t, size_t>> pairs;  // (source, target) frame indices
      if (d.pairs == DataEntry::Pairs::Neighbours)
        for (size_t i = 0; i + 1 < d.frames; ++i) pairs.emplace_back(i + 1, i);
      else if (d.pairs == DataEntry::Pairs::Sequence)
        pairs.emplace_back(d.frames - 1, 0);  // one cell: the last view registered back to the first
      else
        for (size_t i = 0; i < d.frames; ++i) pairs.emplace_back(i, i);
      for (const auto& [src, tgt] : pairs)
        for (size_t ti = 0; ti < e.transforms.size(); ++ti)
          for (size_t pi = 0; pi < e.pipelines.size(); ++pi)
            for (size_t si = 0; si < sweeps; ++si)
              for (size_t vi = 0; vi < variants.size(); ++vi)
              for (int r = 0; r < e.repeats; ++r) {
                const PipelineSpec& p = e.pipelines[pi];
                const TransformSpec& t = e.transforms[ti];
                Cell c;
                c.experiment = ei;
                c.data = di;
                c.transform = ti;
                c.pipeline = pi;
                c.sweep = si;
                c.repeat = r;
                c.variant = vi;
                c.variant_label = variants[vi].label;
                c.source_frame = src;
                c.target_frame = tgt;
                json cfg;
                cfg["study_seed"] = spec.seed;
                cfg["kind"] = e.kind;
                cfg["kind_params"] = find_kind(e.kind)->config(e);
                cfg["data"] = {{"source", stage_json(d.source)},
                               {"pairs", shape_name(d.pairs)},
                               {"source_frame", src},
                               {"target_frame", tgt}};
                cfg["transform"] = transform_json(t);
                json pj;
                json pre = json::array();
                for (const auto& f : p.preprocess) pre.push_back(stage_json(f));
                pj["preprocess"] = pre;
                for (const auto& sname : kStages) {
                  PipelineSpec copy = p;
                  auto& st = stage_of(copy, sname);
                  if (!st) continue;
                  StageSpec s = *st;
                  if (e.sweep && e.sweep->stage == sname) s.params.set_value(e.sweep->param, e.sweep->values[si], true);
                  if (find_kind(e.kind)->uses_stage(sname)) pj[sname] = stage_json(s);
                }
                cfg["pipeline"] = pj;
                if (e.sweep) cfg["sweep"] = {{"param", e.sweep->path()}, {"value", e.sweep->values[si]}};
                cfg["repeat"] = r;
                if (!variants[vi].config.is_null()) cfg["variant"] = variants[vi].config;
                c.config = cfg.dump();
                c.id = hash_hex(c.config);
                c.seed = mix_seed(spec.seed, c.id);
                c.index = cells.size();
                c.experiment_name = e.name;
                c.kind = e.kind;
                c.dataset = d.label;
                c.frame = d.pairs == DataEntry::Pairs::Neighbours ? std::to_string(src) + "->" + std::to_string(tgt)
                          : d.pairs == DataEntry::Pairs::Sequence ? std::to_string(tgt) + ".." + std::to_string(src)
                                                                  : std::to_string(src);
                c.transform_label = t.label;
                const auto* kind = find_kind(e.kind);
                if (kind->uses_stage("detector")) c.detector = stage_name(p.detector);
                if (kind->uses_stage("descriptor")) c.descriptor = stage_name(p.descriptor);
                if (kind->uses_stage("aligner")) c.aligner = stage_name(p.aligner);
                if (kind->uses_stage("refiner")) c.refiner = stage_name(p.refiner);
                if (e.sweep) {
                  c.parameter = e.sweep->path();
                  c.x = e.sweep->xs[si];
                }
                cells.push_back(std::move(c));
              }
    }
  }
  // two cells with one config would be one cell twice (e.g. a matrix list naming a plugin twice)
  std::set<std::string> ids;
  for (const Cell& c : cells)
    if (!ids.insert(c.id).second)
      throw InputError("two cells of the study have the same configuration (" + c.experiment_name + ", " +
                           c.dataset + ", " + c.transform_label + ")",
                       "remove duplicate entries from the matrix, transforms or data", {spec.file});
  return cells;
}

std::string study_hash(const std::vector<Cell>& cells) {
  std::string all;
  for (const Cell& c : cells) all += c.id;
  return hash_hex(all);
}

PipelineSpec cell_pipeline(const StudySpec& spec, const Cell& cell, const Registry& registry) {
  const ExperimentSpec& e = spec.experiments[cell.experiment];
  PipelineSpec p = e.pipelines[cell.pipeline];
  if (e.sweep) {
    auto& st = stage_of(p, e.sweep->stage);
    const ParamTable& table = registry.require(kind_of_stage(e.sweep->stage), st->plugin).info->params;
    table.set(st->params, e.sweep->param, e.sweep->values[cell.sweep], e.sweep->where, st->plugin);
  }
  // every seeded stage gets the cell's seed: the same study gives the same numbers
  for (const auto& sname : kStages) {
    auto& st = stage_of(p, sname);
    if (!st) continue;
    const ParamTable& table = registry.require(kind_of_stage(sname), st->plugin).info->params;
    if (const ParamSpec* ps = table.find("seed"); ps && ps->type == ParamType::Int)
      st->params.set_value("seed", static_cast<long long>(cell.seed), true);
  }
  return p;
}

std::vector<Cell> shard_cells(const std::vector<Cell>& cells, int shard, int shards) {
  // A worker caches what cells of one data entry, pair and transform share (the
  // prepared frames, key points and descriptors of both sides; the untransformed
  // source side serves every transform of its entry), whatever their experiment.
  // A slice of every N-th cell would make each shard recompute nearly all of it
  // (paper-full.yaml: each shard would detect and describe every side at every
  // radius), so a shard is a run of consecutive cells in that grouping.
  std::vector<const Cell*> order;
  order.reserve(cells.size());
  for (const Cell& c : cells) order.push_back(&c);
  std::stable_sort(order.begin(), order.end(), [](const Cell* a, const Cell* b) {
    return std::tie(a->data, a->source_frame, a->target_frame, a->transform_label, a->index) <
           std::tie(b->data, b->source_frame, b->target_frame, b->transform_label, b->index);
  });
  const size_t n = order.size(), k = static_cast<size_t>(shard), m = static_cast<size_t>(shards);
  std::vector<Cell> out;
  for (size_t i = n * k / m; i < n * (k + 1) / m; ++i) out.push_back(*order[i]);
  return out;
}

double estimate_seconds(const StudySpec& spec, const std::vector<Cell>& cells) {
  double s = 0;
  for (const Cell& c : cells) s += find_kind(spec.experiments[c.experiment].kind)->estimate_seconds(spec, c);
  return s;
}

}  // namespace reglab
