#pragma once
// The motion prior: the constant-velocity guess of a view's motion, and the rules
// that check a registration against it (the odometry's fallback rules).
#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "reglab/engine/pipeline.hpp"
#include "reglab/engine/sequence/options.hpp"
#include "reglab/engine/sequence/result.hpp"

namespace reglab {

// The guesses for view `view` (>= 1) from the odometry of the views before it.
struct MotionPrior {
  size_t view = 1;
  Eigen::Isometry3d last = Eigen::Isometry3d::Identity();      // T_world_previous: view - 1's odometry
  // T_previous_view if the last motion repeats: view - 2 -> view - 1, the identity
  // before view 2 (no velocity is known yet)
  Eigen::Isometry3d velocity = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d seed = Eigen::Isometry3d::Identity();  // the refiner's seed without coarse stages (MotionGuess)
  bool velocity_known() const { return view >= 2; }
};
// The prior of the view after `views` (views.size() >= 1).
MotionPrior motion_prior(const std::vector<ViewRecord>& views, MotionGuess guess);

// A registration counts: it converged with at least min_fitness.
bool registers(const PairResult& r, const SequenceOptions& o);

// A motion `rel` (T_previous_view) departs from the constant-velocity guess by more
// than recheck_motion_m or recheck_motion_deg (each 0 = off); never before a
// velocity is known. `m` and `deg` receive the departure.
bool departs_from_guess(const Eigen::Isometry3d& rel, const MotionPrior& prior, const SequenceOptions& o,
                        double* m = nullptr, double* deg = nullptr);

// Coarse odometry's result is checked against the refiner alone from the guess
// when it failed, fits below recheck_fitness_ratio of the last registered view's
// fitness, or departs from the guess.
bool needs_recheck(const PairResult& coarse, double last_fitness, bool departs, const SequenceOptions& o);

// The refiner's result from the guess replaces the coarse one when it registers
// and the coarse one failed or fits worse, or the coarse one departed from the
// guess and this one fits about as well (within recheck_fitness_tie) and lies
// nearer the guess (the coarse one `coarse_vs_guess_m` away).
bool guess_wins(const PairResult& coarse, const PairResult& from_guess, bool departs, double coarse_vs_guess_m,
                const MotionPrior& prior, const SequenceOptions& o);
// Why it won, for the view's record.
std::string why_guess_won(const PairResult& coarse, const PairResult& from_guess, double coarse_vs_guess_m,
                          double coarse_vs_guess_deg, const SequenceOptions& o);

// The degenerate prior: a registration whose refinement is weak (the degeneracy
// check left one motion free, every other check passed: RefineResult::verdict),
// coarse alignment converged if any, fitness at least min_fitness, not failed by
// the free-space check (PairResult::free_space_failed), and whose
// motion `rel` lies within degenerate_prior_m and
// degenerate_prior_deg of the prior: the pairs fix five motions, the prior the
// sixth. The prior is the constant-velocity guess, and for view 1 (no velocity
// yet) the coarse alignment's estimate (key points and descriptors, independent of
// ICP); view 1 without coarse alignment has none. Off when either limit is 0.
bool prior_fixes(const PairResult& r, const Eigen::Isometry3d& rel, const MotionPrior& prior, const SequenceOptions& o);
// The record's note on a view the prior completed.
std::string prior_note(const PairResult& r, const MotionPrior& prior, const SequenceOptions& o);

}  // namespace reglab
