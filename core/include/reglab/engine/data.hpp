#pragma once
// Data blocks (DESIGN section 7/8): which source plugin produces the frames and
// which frames form a registration pair. Used by `reglab run --data` and studies.
//
//   reglab: 1
//   data:
//     source: {kinect2: {mode: simulate, views: 24, seed: 1}}
//     frames: {source: 1, target: 0}      # indices in the source's order
#include <yaml-cpp/yaml.h>

#include <optional>
#include <string>

#include "reglab/engine/pipeline.hpp"
#include "reglab/registry.hpp"

namespace reglab {

struct DataSpec {
  std::string file;
  StageSpec source;           // the source plugin and its validated parameters
  size_t source_frame = 1;    // registered onto ...
  size_t target_frame = 0;
  Location where;             // of the data block
};

// Parses a file holding a `data:` block. Every problem is an InputError with
// file:line:column. Relative paths among the source's string parameters are
// taken relative to the data file when such a file exists there.
DataSpec load_data(const std::string& file, const Registry& registry);
DataSpec parse_data(const std::string& yaml_text, const std::string& file_name, const Registry& registry);
// The `data:` block itself (for files that embed it, e.g. studies).
DataSpec parse_data_block(const YAML::Node& block, const std::string& file, const Registry& registry);

struct FramePair {
  Frame source, target;
  // T_world_target^-1 * T_world_source, when the source knows both poses
  std::optional<Eigen::Isometry3d> T_target_source;
};

// Creates the source and reads frames up to the larger index. An index past the
// end is an InputError at the data block.
FramePair load_pair(const DataSpec& spec, const Registry& registry);

}  // namespace reglab
