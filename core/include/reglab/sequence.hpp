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
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "reglab/interfaces.hpp"
#include "reglab/pipeline.hpp"
#include "reglab/registry.hpp"

namespace reglab {

using Matrix6d = Eigen::Matrix<double, 6, 6>;

// ---- Trajectory metrics --------------------------------------------------------
// est[k] and gt[k] are T_world_frame of view k. Before comparing, the estimate is
// aligned on the first pose (est'_k = gt_0 est_0^-1 est_k), the standard alignment
// for odometry that starts at a known pose.
struct TrajectoryMetrics {
  std::vector<double> cumulative_error_m;    // ||t(est'_k) - t(gt_k)||, view k relative to view 0 (DESIGN 6)
  std::vector<double> rotation_error_deg;    // angle of R(gt_k)^T R(est'_k) per view
  double ate_rmse_m = 0, ate_mean_m = 0, ate_max_m = 0;  // TUM ATE over the translations
  int rpe_delta = 1;                                     // frames between the compared pairs
  double rpe_translation_rmse_m = 0, rpe_translation_mean_m = 0;
  double rpe_rotation_rmse_deg = 0, rpe_rotation_mean_deg = 0;
  double final_drift_m = 0, final_rotation_drift_deg = 0;  // the last view's errors
};
// Throws InputError when the two lists differ in length or are empty.
TrajectoryMetrics trajectory_metrics(const std::vector<Eigen::Isometry3d>& est,
                                     const std::vector<Eigen::Isometry3d>& gt, int rpe_delta = 1);

// ---- Pose graph ---------------------------------------------------------------
// Open3D's get_information_matrix_from_point_clouds: for each source point p,
// T_target_source p's nearest target point q within max_distance adds J^T J,
// J = [-[q]x | I], parameters (rx, ry, rz, tx, ty, tz) of a left perturbation in
// the target frame. `pairs` receives the number of correspondences.
Matrix6d information_from_clouds(const Cloud& source, const Cloud& target, const Eigen::Isometry3d& T_target_source,
                                 double max_distance, size_t* pairs = nullptr);

enum class EdgeKind { Odometry, Loop };

struct PoseGraphEdge {
  size_t target = 0, source = 0;  // node indices; the measurement maps source into target
  Eigen::Isometry3d T_target_source = Eigen::Isometry3d::Identity();
  Matrix6d information = Matrix6d::Identity();  // (rx, ry, rz, tx, ty, tz), as information_from_clouds
  EdgeKind kind = EdgeKind::Odometry;
  bool robust = false;  // Cauchy loss on this edge (loop closures)
  double strength = 1;  // multiplies the normalised information (a failed view's guess edge is weak)
  bool active = true;   // false after pruning
  // filled by optimise_pose_graph: whitened residual norm after optimisation and
  // the robust loss's weight on it (1 for a non-robust edge)
  double residual = 0, weight = 1;
  std::string note;  // why pruned, or how it was verified
};

struct PoseGraphOptions {
  // Residuals are whitened by information / (pairs * sigma^2): an edge whose
  // displacement is sigma counts 1. sigma is the registration accuracy.
  double sigma_m = 0.01;
  // robust loss scale and pruning threshold, in multiples of the typical residual
  // (the median of the non-robust edges', at least 1 = sigma)
  double cauchy_scale = 1.0;
  double prune_residual = 3.0;     // robust edges left above this are dropped and the graph re-solved
  int max_iterations = 100;
};

struct PoseGraphSummary {
  int iterations = 0;
  double initial_cost = 0, final_cost = 0;
  size_t pruned = 0;
  double typical_residual = 1;  // median odometry residual (>= 1), the yardstick of the loss and pruning
  bool converged = false;
  std::string report;  // Ceres' brief report
};

// Optimises `poses` (T_world_node, node 0 fixed) over the active edges with Ceres.
// Each edge's information is divided by its translation block's mean diagonal (the
// number of pairs, for a matrix from correspondences), so the residual is the
// point displacement the pose error causes, and whitened by sigma: only the
// matrix's shape (which directions the geometry constrains) weights an edge. Robust
// edges get a Cauchy loss; afterwards robust edges whose residual exceeds
// prune_residual are deactivated and the graph is solved again.
PoseGraphSummary optimise_pose_graph(std::vector<Eigen::Isometry3d>& poses, std::vector<PoseGraphEdge>& edges,
                                     const PoseGraphOptions& options = {});

// `information` with all but a `keep` share of its information along the twist
// `motion` removed: a rank-one downdate, I - (1 - keep) (I m)(I m)^T / (m^T I m).
// m^T I' m = keep m^T I m; motions I-orthogonal to m keep theirs; I' stays
// positive semi-definite for keep in [0, 1]. Unchanged when m^T I m is not positive.
Matrix6d without_motion(const Matrix6d& information, const Eigen::Matrix<double, 6, 1>& motion, double keep);

// A twist (rx, ry, rz, tx, ty, tz), a left perturbation in frame A, expressed in
// frame B, given T_BA (maps A's points into B): w_B = R w_A, t_B = R t_A + t x w_B.
Eigen::Matrix<double, 6, 1> twist_in_frame(const Eigen::Isometry3d& T_BA, const Eigen::Matrix<double, 6, 1>& twist_A);

// ---- Sequence -----------------------------------------------------------------
enum class OdometryMode { FrameToFrame, FrameToModel };
enum class MotionGuess { Previous, ConstantVelocity };

struct SequenceOptions {
  OdometryMode odometry = OdometryMode::FrameToFrame;
  // false: the refiner alone, seeded with `guess` (the paper's "without initial alignment")
  bool coarse = true;
  MotionGuess guess = MotionGuess::Previous;  // seed of the refiner without coarse alignment
  bool loop_closure = true;
  size_t max_frames = 0;  // 0 = the whole source
  // read and prepare the next view while this one registers (with a thread budget of
  // 2 or more; each then gets half): the same results, sooner
  bool prepare_ahead = true;

  // the one resolution every frame's "Nres" lengths resolve against: 0 = measured on
  // the first frame after preprocessing (a part of a sequence registers as it does
  // in the whole sequence when given the whole one's value)
  double resolution_m = 0;
  double model_voxel_m = 0.01;  // running model (frame-to-model) and the merged model.ply
  // a view fails when registration did not converge or its fitness is below this;
  // the sequence then continues from the constant-velocity guess
  double min_fitness = 0.3;
  // with coarse odometry, a result whose fitness is below this fraction of the
  // last registered view's is checked against the refiner alone from the
  // constant-velocity guess, and the better fit is kept (the same when the coarse
  // stages fail); 0 = only on failure
  double recheck_fitness_ratio = 0.9;
  // ... and so is a coarse result whose motion departs from the constant-velocity
  // guess by more than these (from the third view on, when a velocity is known):
  // there the refiner's answer from the guess wins when it fits better, or about as
  // well (within `recheck_fitness_tie`): two poses the frames cannot tell apart (a
  // slide along a wall) are settled by the motion, not by the key points. 0 = off.
  double recheck_motion_m = 0.03, recheck_motion_deg = 3;
  double recheck_fitness_tie = 0.01;
  // A registration whose refinement failed only ICP's degeneracy check (the pairs
  // leave one motion, a slide along a wall or a turn about a pillar, nearly free:
  // RefineResult::degenerate) is used when its motion lies within both of these of
  // the constant-velocity guess (from the third view on; for the second, which has
  // no velocity yet, of the coarse alignment's estimate): the pairs fix five motions
  // and the prior the sixth, better than the guess alone, which is all a failed
  // view gets. A wrong velocity is then carried along that motion: on the frag_115
  // orbit point-to-point + coarse drifts 2.3 cm per view from view 1 on (measured). The view counts in `degenerate_views`, not as a failure, and
  // its pose-graph edge keeps only a `degeneracy_ratio` share of its information
  // along the free motion, so loop closures may move it there. 0 = such views fail.
  double degenerate_prior_m = 0.03, degenerate_prior_deg = 3;
  // ICP's `degeneracy_probe` for the sequence's refiner when the pipeline does not
  // set it ("" = the plugin's default, off): a result the degeneracy check flags
  // stands when ICP, restarted either side of it along the free motion, comes back.
  // Off for single pairs, because it cannot tell a wrong alignment with a minimum
  // of its own from a right one (bench/partial_overlap.py: paper-best's frag 12+3,
  // 129 degrees off, came back within 2 mm); on in a sequence, where the motion
  // model checks every result too (on the frag_115 orbit it turned 24-27 flagged
  // views of 36 into 3, measured).
  std::string degeneracy_probe = "1.5res";

  // keyframes: kept for loop closure and the merged model; a view becomes one when
  // no keyframe lies within both of these of its estimated pose
  double keyframe_angle_deg = 15;
  double keyframe_distance_m = 0.3;

  // loop closure
  size_t loop_min_separation = 4;      // views apart (odometry neighbours are not loops)
  double loop_min_overlap = 0.3;       // fraction of the keyframe's points inside the view's frustum
  size_t loop_max_candidates = 2;      // per keyframe, the oldest overlapping first
  double loop_min_fitness = 0.4;
  double loop_max_rmse_res = 1.5;      // inlier RMSE limit in multiples of the sequence resolution
  double loop_max_rotation_deg = 20;   // disagreement with odometry allowed (accumulated drift)
  double loop_max_translation_m = 0.5;
  PoseGraphOptions graph;              // sigma defaults to the sequence resolution when 0

  std::function<void(size_t index, const std::string& message)> progress;  // per view, optional
};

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
  // differ by up to 6 % on the room pan)
  double coarse_resolution = 0;
  size_t failures = 0;      // views that failed to register
  // views whose coarse alignment failed and that the refiner registered from the
  // constant-velocity guess instead (with coarse odometry only; not failures)
  size_t coarse_fallbacks = 0;
  size_t degenerate_views = 0;  // registered with one motion from the motion model (not failures)
  size_t keyframes = 0;
  std::optional<TrajectoryMetrics> odometry_metrics, metrics;  // with ground truth only
  double seconds = 0;
  // the up axis of the world the poses live in: +z when the first view had a
  // ground-truth pose (poses are then in that world), else camera 0's -y
  Eigen::Vector3d up = Eigen::Vector3d::UnitZ();
};

// Runs the sequence. Throws InputError for fewer than 2 frames or a frame
// without points (naming it); a view that fails to register is recorded, never thrown.
SequenceResult run_sequence(const SequenceOptions& options, Source& source, const Pipeline& pipeline,
                            const Registry& registry);

// trajectory.tum, trajectory.log, poses.json, pose_graph.json, model.ply,
// metrics.json, trajectory.png (gnuplot, when installed) and model_top.png.
// `config` is stored in metrics.json as given.
struct SequenceOutputInfo {
  std::string pipeline, data, config_json;  // config_json: a JSON object text, or empty
};
void write_sequence_outputs(const SequenceResult& result, const std::string& dir, const SequenceOutputInfo& info = {});

// A top-down splat of the cloud (looking down `up`, points above `max_height`
// along up dropped so a ceiling does not hide the room) into an RGB PNG.
void render_top_down_png(const Cloud& cloud, const Eigen::Vector3d& up, double max_height, const std::string& path,
                         int max_pixels = 1000);

// Voxel grid that keeps the mean point (position, colour, normal) per voxel.
Cloud::Ptr voxel_merge(const Cloud& cloud, double leaf);

}  // namespace reglab
