#pragma once
// Loop closure: keyframes the current view revisits (by the poses' frustum
// overlap) as candidates, each verified geometrically against the odometry's
// prediction; an accepted one is a robust pose-graph edge.
#include <Eigen/Geometry>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "reglab/engine/pipeline.hpp"
#include "reglab/engine/sequence/keyframes.hpp"
#include "reglab/engine/sequence/options.hpp"
#include "reglab/engine/sequence/pipelines.hpp"
#include "reglab/engine/sequence/pose_graph.hpp"
#include "reglab/engine/sequence/result.hpp"

namespace reglab {

// Keyframes (their positions in `keyframes.all()`, with the overlap) at least
// loop_min_separation views before `view` whose points fall in its frustum at
// T_world_view by loop_min_overlap or more: the oldest first (they carry the most
// drift), at most loop_max_candidates.
std::vector<std::pair<size_t, double>> loop_candidates(const KeyframeSet& keyframes, size_t view, const Frustum& frustum,
                                                       const Eigen::Isometry3d& T_world_view, const SequenceOptions& o);

// A loop registration passes: converged, fitness at least loop_min_fitness, inlier
// RMSE at most loop_max_rmse_res x resolution, and within loop_max_rotation_deg and
// loop_max_translation_m of the odometry's prediction. Else `why` says which failed.
bool loop_passes(const PairResult& r, const Eigen::Isometry3d& predicted, const SequenceOptions& o, double resolution,
                 std::string& why);

struct LoopVerdict {
  LoopCandidate candidate;
  std::optional<PoseGraphEdge> edge;  // when accepted: robust, keyframe -> view
};

class LoopVerifier {
 public:
  // `pipelines` and `options` must outlive it.
  LoopVerifier(const SequencePipelines& pipelines, const SequenceOptions& options, double resolution, double max_corr)
      : pipelines_(pipelines), o_(options), resolution_(resolution), max_corr_(max_corr) {}
  // Registers `view` (source, prepared for loop closure, at T_world_view by
  // odometry) onto the keyframe (target) with the coarse stages, and when that
  // fails the checks, with the refiner alone from the odometry's prediction.
  LoopVerdict verify(const Keyframe& keyframe, const PreparedFrame& view, size_t index,
                     const Eigen::Isometry3d& T_world_view, double overlap) const;

 private:
  const SequencePipelines& pipelines_;
  const SequenceOptions& o_;
  double resolution_, max_corr_;
};

// A 360-degree pan ends where it began: view `last` still needs its candidate
// keyframe 0 (tried whatever the drifted poses say) when neither an edge nor a
// candidate joins the two yet.
bool needs_closing_candidate(const SequenceResult& result, size_t last);

}  // namespace reglab
