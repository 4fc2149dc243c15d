#pragma once
// The files `reglab reconstruct` writes from a sequence's result.
#include <Eigen/Core>
#include <string>

#include "reglab/engine/sequence/result.hpp"

namespace reglab {

// trajectory.tum, trajectory.log, poses.json, pose_graph.json, model.ply,
// metrics.json, trajectory.png (gnuplot, when installed) and model_top.png.
// `config` is stored in metrics.json as given.
struct SequenceOutputInfo {
  std::string pipeline, data, config_json;  // config_json: a JSON object text, or empty
};
void write_sequence_outputs(const SequenceResult& result, const std::string& dir, const SequenceOutputInfo& info = {});

// A top-down splat of the cloud (looking down `up`, points above `max_height`
// along up dropped so a ceiling does not hide the room) into an RGB PNG, with
// `caption` in a band above it when given.
void render_top_down_png(const Cloud& cloud, const Eigen::Vector3d& up, double max_height, const std::string& path,
                         int max_pixels = 1000, const std::string& caption = "");

}  // namespace reglab
