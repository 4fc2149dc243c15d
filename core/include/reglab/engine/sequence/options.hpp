#pragma once
// What a sequence run is asked to do (reglab/engine/sequence.hpp's run_sequence): the
// odometry, its fallback rules, keyframes, loop closure and the pose graph.
#include <cstddef>
#include <functional>
#include <string>

#include "reglab/engine/sequence/pose_graph.hpp"

namespace reglab {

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
  // A registration whose refinement is weak (the pairs leave one motion, a slide
  // along a wall or a turn about a pillar, nearly free and pass every other check:
  // RefineResult::verdict) is used when its motion lies within both of these of
  // the constant-velocity guess (from the third view on; for the second, which has
  // no velocity yet, of the coarse alignment's estimate): the pairs fix five motions
  // and the prior the sixth, better than the guess alone, which is all a failed
  // view gets. A wrong velocity is then carried along that motion. The view counts
  // in `degenerate_views`, not as a failure, and its pose-graph edge keeps only a
  // `degeneracy_ratio` share of its information along the free motion, so loop
  // closures may move it there. 0 = such views fail.
  double degenerate_prior_m = 0.03, degenerate_prior_deg = 3;
  // ICP's `degeneracy_probe` for the sequence's refiner when the pipeline does not
  // set it ("" = the plugin's default, off): a result the degeneracy check flags
  // stands when ICP, restarted either side of it along the free motion, comes back.
  // Off for single pairs, because it cannot tell a wrong alignment with a minimum
  // of its own from a right one (bench/partial_overlap.py); on in a sequence, where
  // the motion model checks every result too (bench/sequence.sh with DEGENERACY).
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

}  // namespace reglab
