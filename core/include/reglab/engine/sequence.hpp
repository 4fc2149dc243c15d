#pragma once
// Multi-view reconstruction (DESIGN 6b): odometry over a stream of frames
// (frame-to-frame, the paper's protocol, or frame-to-model), loop closure from
// pose-predicted revisits verified geometrically, a pose graph optimised with
// Ceres under a robust loss, a merged model, and trajectory metrics against
// ground truth (cumulative error, ATE, RPE: TUM benchmark definitions).
//
// Library entry point: run_sequence(options, source, pipeline, registry) reads
// the source one frame at a time; memory is bounded by the voxelised model and
// the keyframes (a view becomes a keyframe only when no keyframe is near its
// pose), not by the sequence length. write_sequence_outputs() writes the files
// `reglab reconstruct` produces.
//
// The parts, each a header of its own under reglab/engine/sequence/: options and result,
// the frame feed (feed.hpp), odometry, the motion prior and its fallback rules,
// the voxel model, the keyframe set, loop closure, the pose graph, trajectory
// metrics and outputs. This header includes what a user of run_sequence needs.
#include "reglab/interfaces.hpp"
#include "reglab/engine/pipeline.hpp"
#include "reglab/registry.hpp"
#include "reglab/engine/sequence/options.hpp"
#include "reglab/engine/sequence/outputs.hpp"
#include "reglab/engine/sequence/pose_graph.hpp"
#include "reglab/engine/sequence/result.hpp"
#include "reglab/engine/sequence/trajectory_metrics.hpp"
#include "reglab/engine/sequence/voxel_model.hpp"

namespace reglab {

// Runs the sequence. Throws InputError for fewer than 2 frames or a frame
// without points (naming it); a view that fails to register is recorded, never thrown.
SequenceResult run_sequence(const SequenceOptions& options, Source& source, const Pipeline& pipeline,
                            const Registry& registry);

}  // namespace reglab
