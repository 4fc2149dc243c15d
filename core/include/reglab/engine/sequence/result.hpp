#pragma once
// What a sequence run returns (reglab/engine/sequence.hpp's run_sequence): a record per
// view, the pose graph's edges, the loop candidates, the merged model, the metrics.
#include <Eigen/Geometry>
#include <optional>
#include <string>
#include <vector>

#include "reglab/engine/sequence/pose_graph.hpp"
#include "reglab/engine/sequence/trajectory_metrics.hpp"
#include "reglab/types.hpp"

namespace reglab {

struct ViewRecord {
  size_t index = 0;
  std::string id;
  double timestamp = 0;
  Eigen::Isometry3d odometry = Eigen::Isometry3d::Identity();  // T_world_frame from odometry alone
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();      // after the pose graph (= odometry without it)
  std::optional<Eigen::Isometry3d> truth;
  bool registered = true;  // false: the view failed, its pose is the constant-velocity guess
  std::string reason;      // why it failed, or why the coarse stages were bypassed
  // registered by the refiner from the guess after the coarse stages failed, fitted
  // worse, or departed from the motion guess and fitted no better
  bool coarse_fallback = false;
  // registered, but the pairs left one motion free and the constant-velocity guess
  // fixed it (SequenceOptions::degenerate_prior_m); `reason` names the motion
  bool degenerate = false;
  // the coarse result departed from the constant-velocity guess by (with coarse odometry)
  double coarse_vs_guess_m = 0, coarse_vs_guess_deg = 0;
  double fitness = 0, inlier_rmse = 0;
  // the registration's free-space violation (PairResult::free_space_violation: the
  // fraction of one view's points the other camera saw empty space at); -1 when
  // neither side had a depth image or nothing was registered
  double free_space_violation = -1;
  size_t points = 0;        // after preprocessing
  bool keyframe = false;
  // wall and process CPU time (all threads; the machine may be shared) from the
  // previous view's completion to this one's: reading, preparing, registering it,
  // loop closure at it; with prepare_ahead the next view's reading and preparation
  // overlap it, so these are the throughput and the stage times below may sum to more
  double seconds = 0;
  double cpu_seconds = 0;
  double loop_seconds = 0, loop_cpu_seconds = 0;  // the loop-closure part of it
  // where the odometry's time went (seconds): preprocess, detect, describe,
  // coarse alignment, refinement; seconds - these - loop_seconds is bookkeeping
  // (information matrix, keyframe test, model update)
  double preprocess_s = 0, detect_s = 0, describe_s = 0, align_s = 0, refine_s = 0;
  double source_s = 0;  // reading (or simulating) the frame
};

struct LoopCandidate {
  size_t target = 0, source = 0;
  double overlap = 0;
  bool accepted = false;
  std::string reason;  // why rejected, or the checks' values
  double fitness = 0, inlier_rmse = 0, rotation_vs_odometry_deg = 0, translation_vs_odometry_m = 0;
  double free_space_violation = -1;  // as ViewRecord's
};

struct SequenceResult {
  std::vector<ViewRecord> views;
  std::vector<PoseGraphEdge> edges;  // odometry and accepted loop edges
  std::vector<LoopCandidate> loop_candidates;
  std::optional<PoseGraphSummary> graph;
  Cloud::Ptr model;         // merged keyframes at the optimised poses, voxelised
  double resolution = 0;    // the one value all frames were described with
  // the same for the coarse stages' copy (coarse_preprocess), 0 without one: frame
  // 0's, so every frame's Nres descriptor radii agree (a per-frame value made them
  // differ between views)
  double coarse_resolution = 0;
  size_t failures = 0;      // views that failed to register
  // views whose coarse alignment failed and that the refiner registered from the
  // constant-velocity guess instead (with coarse odometry only; not failures)
  size_t coarse_fallbacks = 0;
  size_t degenerate_views = 0;  // registered with one motion from the motion model (not failures)
  size_t keyframes = 0;
  std::optional<TrajectoryMetrics> odometry_metrics, metrics;  // with ground truth only
  double seconds = 0;
  // the up axis of the world the poses live in, from the data (sequence/up_axis.hpp),
  // and how it was found
  Eigen::Vector3d up = Eigen::Vector3d::UnitZ();
  std::string up_source;
};

}  // namespace reglab
