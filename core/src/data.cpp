#include "reglab/engine/data.hpp"
#include "reglab/input_output.hpp"

#include <yaml-cpp/yaml.h>

#include <spdlog/spdlog.h>

#include <cerrno>
#include <filesystem>

#include "reglab/yaml_util.hpp"

namespace fs = std::filesystem;

namespace reglab {

namespace {

size_t index_of(const YAML::Node& n, const std::string& file, const std::string& key) {
  const std::string s = scalar(n, file, key);
  char* end = nullptr;
  errno = 0;
  const long long v = std::strtoll(s.c_str(), &end, 10);
  if (s.empty() || *end != '\0' || v < 0 || errno == ERANGE)
    throw InputError("'" + key + "' must be a frame index (0, 1, 2, ...), not '" + s + "'",
                     "write e.g. `frames: {source: 1, target: 0}`", yaml_location(file, n));
  // a source is read in order: frame N costs reading (or simulating) N frames
  if (static_cast<unsigned long long>(v) > input_limits().max_frame_index)
    throw InputError("frame index " + s + " is over the limit of " + std::to_string(input_limits().max_frame_index) +
                         " (the source would read every frame before it)",
                     "give a smaller index, or raise REGLAB_MAX_FRAME_INDEX", yaml_location(file, n));
  return static_cast<size_t>(v);
}

}  // namespace

DataSpec parse_data_block(const YAML::Node& block, const std::string& file, const Registry& registry) {
  const Location where = yaml_location(file, block);
  if (!block.IsMap())
    throw InputError("the data block must be a map", "write `data: {source: {PLUGIN: {...}}, frames: {source: 1, target: 0}}`",
                     where);
  check_keys(block, {"source", "frames"}, file, "data");
  DataSpec spec;
  spec.file = file;
  spec.where = where;
  const YAML::Node src = block["source"];
  if (!src)
    throw InputError("the data block has no `source`", "name a source plugin, e.g. `source: {kinect2: {mode: simulate}}`",
                     where);
  std::string plugin;
  YAML::Node params;
  if (src.IsScalar()) {
    plugin = src.Scalar();
  } else if (src.IsMap() && src.size() == 1) {
    plugin = src.begin()->first.Scalar();
    params = src.begin()->second;
  } else {
    throw InputError("`source` must name one source plugin", "write e.g. `source: {kinect2: {mode: simulate}}`",
                     yaml_location(file, src));
  }
  const Location plugin_where = src.IsMap() ? yaml_location(file, src.begin()->first) : yaml_location(file, src);
  const PluginEntry& entry = registry.require(Kind::Source, plugin, plugin_where);
  spec.source = StageSpec{plugin, entry.info->params.defaults(), plugin_where};
  if (params && !params.IsNull()) {
    if (!params.IsMap())
      throw InputError("the parameters of '" + plugin + "' must be a map",
                       "write `" + plugin + ": {key: value}`, or `reglab plugins " + plugin + "` for its keys",
                       yaml_location(file, params));
    read_params(entry.info->params, params, file, plugin, spec.source.params);
  }
  // paths in a data file are relative to the file, like a pipeline's plugin_paths
  const fs::path base = fs::path(file).parent_path();
  for (const auto& ps : entry.info->params.specs()) {
    if (!spec.source.params.given(ps.name) || base.empty()) continue;
    auto relocate = [&](const std::string& v) {
      if (v.empty() || fs::path(v).is_absolute()) return v;
      std::error_code ec;
      return fs::exists(base / v, ec) ? (base / v).string() : v;
    };
    if (ps.type == ParamType::String) {
      spec.source.params.set_value(ps.name, relocate(spec.source.params.str(ps.name)), true);
    } else if (ps.type == ParamType::List) {
      std::vector<std::string> items = spec.source.params.list(ps.name);
      for (auto& i : items) i = relocate(i);
      spec.source.params.set_value(ps.name, items, true);
    }
  }
  if (const YAML::Node frames = block["frames"]) {
    if (!frames.IsMap())
      throw InputError("`frames` must be a map", "write `frames: {source: 1, target: 0}`", yaml_location(file, frames));
    check_keys(frames, {"source", "target"}, file, "frames");
    if (frames["source"]) spec.source_frame = index_of(frames["source"], file, "source");
    if (frames["target"]) spec.target_frame = index_of(frames["target"], file, "target");
  }
  if (spec.source_frame == spec.target_frame)
    throw InputError("the source and target frames are the same (" + std::to_string(spec.source_frame) + ")",
                     "give two different frame indices", block["frames"] ? yaml_location(file, block["frames"]) : where);
  return spec;
}

DataSpec parse_data(const std::string& text, const std::string& file, const Registry& registry) {
  const YAML::Node root = parse_yaml(text, file);
  if (!root.IsMap())
    throw InputError("a data file must be a YAML map", "write `data: {source: {PLUGIN: {...}}, frames: {...}}`",
                     {file, 1, 1});
  check_keys(root, {"reglab", "name", "data"}, file, "data file");
  if (const auto v = root["reglab"]) {
    if (!v.IsScalar() || v.Scalar() != "1")
      throw InputError("unsupported format version '" + (v.IsScalar() ? v.Scalar() : "?") + "'", "write `reglab: 1`",
                       yaml_location(file, v));
  }
  if (!root["data"])
    throw InputError("the file has no `data:` block", "write `data: {source: {PLUGIN: {...}}, frames: {...}}`",
                     {file, 1, 1});
  return parse_data_block(root["data"], file, registry);
}

DataSpec load_data(const std::string& file, const Registry& registry) {
  return parse_data(read_text_file(file), file, registry);
}

FramePair load_pair(const DataSpec& spec, const Registry& registry) {
  auto source = registry.create<Source>(spec.source.plugin, spec.source.params);
  const size_t last = std::max(spec.source_frame, spec.target_frame);
  if (const auto n = source->size(); n && last >= *n)
    throw InputError("frame " + std::to_string(last) + " does not exist: the source has " + std::to_string(*n) +
                         " frames",
                     "give frame indices below " + std::to_string(*n), spec.where);
  FramePair pair;
  // sources only read forward: say so when reaching the frames costs many reads
  constexpr size_t kManyFrames = 50;
  if (last >= kManyFrames)
    spdlog::warn("reading {} frames from '{}' to reach frame {} (sources are read in order)", last + 1,
                 spec.source.plugin, last);
  const size_t progress_every = std::max<size_t>(kManyFrames, (last + 1) / 20);
  for (size_t i = 0; i <= last; ++i) {
    if (i > 0 && i % progress_every == 0) spdlog::warn("  frame {}/{}", i, last + 1);
    std::optional<Frame> f = source->next();
    if (!f)
      throw InputError("the source ended after " + std::to_string(i) + " frames, before frame " + std::to_string(last),
                       "give smaller frame indices", spec.where);
    if (i == spec.source_frame) pair.source = std::move(*f);
    if (i == spec.target_frame) pair.target = std::move(*f);
  }
  if (pair.source.T_world_frame && pair.target.T_world_frame)
    pair.T_target_source = pair.target.T_world_frame->inverse() * *pair.source.T_world_frame;
  return pair;
}

}  // namespace reglab
