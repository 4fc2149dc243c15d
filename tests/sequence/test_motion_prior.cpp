// The motion prior and the odometry's fallback rules, on hand-built registration
// results: the constant-velocity guess, the departure check, the coarse recheck
// and who wins it, and the degenerate prior.
#include "reglab/engine/sequence/motion_prior.hpp"
#include "reglab/synthetic.hpp"
#include "test_support.hpp"

using namespace reglab;
using Catch::Matchers::Contains;

namespace {
const Eigen::Vector3d kZ = Eigen::Vector3d::UnitZ();

std::vector<ViewRecord> views_at(const std::vector<Eigen::Isometry3d>& poses) {
  std::vector<ViewRecord> views(poses.size());
  for (size_t i = 0; i < poses.size(); ++i) {
    views[i].index = i;
    views[i].odometry = poses[i];
  }
  return views;
}

PairResult result(const Eigen::Isometry3d& T, bool converged, double fitness) {
  PairResult r;
  r.T_target_source = T;
  r.converged = converged;
  r.fitness = fitness;
  r.reason = converged ? "" : "did not converge";
  return r;
}

// a refinement that is weak (it failed only the degeneracy check, with one motion
// free), after a converged coarse alignment at `coarse`
PairResult degenerate(const Eigen::Isometry3d& T, double fitness, std::optional<Eigen::Isometry3d> coarse) {
  PairResult r = result(T, false, fitness);
  r.reason = "degenerate: a slide along x";
  r.verdict = Verdict::weak;
  r.refine.emplace();
  r.refine->degenerate = true;
  r.refine->verdict = Verdict::weak;
  r.refine->T_target_source = T;
  if (coarse) {
    r.align.emplace();
    r.align->converged = true;
    r.align->T_target_source = *coarse;
  }
  return r;
}

MotionPrior prior_with_velocity(const Eigen::Isometry3d& velocity, size_t view = 5) {
  MotionPrior p;
  p.view = view;
  p.velocity = velocity;
  return p;
}
}  // namespace

TEST_CASE("the constant-velocity guess repeats the last motion, the identity before a motion is known") {
  const Eigen::Isometry3d A = make_transform(10, kZ, {0.1, 0, 0}), B = make_transform(-5, kZ, {0, 0.2, 0});
  const MotionPrior one = motion_prior(views_at({A}), MotionGuess::ConstantVelocity);
  CHECK(one.view == 1);
  CHECK_FALSE(one.velocity_known());
  CHECK(one.velocity.matrix() == Eigen::Matrix4d::Identity());
  CHECK(one.last.matrix() == A.matrix());

  const MotionPrior three = motion_prior(views_at({A, A * B, A * B * B}), MotionGuess::ConstantVelocity);
  CHECK(three.view == 3);
  CHECK(three.velocity_known());
  CHECK((three.velocity.matrix() - B.matrix()).norm() < 1e-12);  // (A B)^-1 A B B = B
  CHECK(three.seed.matrix() == three.velocity.matrix());
  CHECK((three.last.matrix() - (A * B * B).matrix()).norm() < 1e-15);
  // --guess previous: the refiner starts from the previous pose (identity motion)
  const MotionPrior previous = motion_prior(views_at({A, A * B, A * B * B}), MotionGuess::Previous);
  CHECK(previous.velocity.matrix() == three.velocity.matrix());
  CHECK(previous.seed.matrix() == Eigen::Matrix4d::Identity());
}

TEST_CASE("a registration counts at min_fitness and converged, not below or unconverged") {
  SequenceOptions o;  // min_fitness 0.3
  CHECK(registers(result(Eigen::Isometry3d::Identity(), true, 0.3), o));
  CHECK_FALSE(registers(result(Eigen::Isometry3d::Identity(), true, 0.29), o));
  CHECK_FALSE(registers(result(Eigen::Isometry3d::Identity(), false, 0.9), o));
}

TEST_CASE("a motion departs from the guess past 3 cm or 3 degrees, once a velocity is known") {
  SequenceOptions o;  // recheck_motion_m 0.03, recheck_motion_deg 3
  const Eigen::Isometry3d v = make_transform(10, kZ, {0.05, 0, 0});
  const MotionPrior p = prior_with_velocity(v);
  double m = -1, deg = -1;
  CHECK_FALSE(departs_from_guess(v * make_transform(0, kZ, {0.02, 0, 0}), p, o, &m, &deg));
  CHECK(m == Approx(0.02).margin(1e-12));
  CHECK(deg == Approx(0).margin(1e-4));
  CHECK(departs_from_guess(v * make_transform(0, kZ, {0.04, 0, 0}), p, o, &m, &deg));
  CHECK(m == Approx(0.04).margin(1e-12));
  CHECK(departs_from_guess(v * make_transform(4, kZ, {0, 0, 0}), p, o, &m, &deg));
  CHECK(deg == Approx(4).margin(1e-9));
  CHECK_FALSE(departs_from_guess(v * make_transform(2, kZ, {0, 0, 0}), p, o));
  // each limit 0 = off
  SequenceOptions off = o;
  off.recheck_motion_m = 0;
  CHECK_FALSE(departs_from_guess(v * make_transform(0, kZ, {0.5, 0, 0}), p, off));
  off.recheck_motion_deg = 0;
  CHECK_FALSE(departs_from_guess(v * make_transform(30, kZ, {0, 0, 0}), p, off));
  // view 1 has no velocity: nothing departs from the identity guess
  CHECK_FALSE(departs_from_guess(make_transform(0, kZ, {1, 0, 0}), prior_with_velocity(Eigen::Isometry3d::Identity(), 1), o));
}

TEST_CASE("the coarse result is rechecked when it failed, fits below 0.9 of the last fitness, or departs") {
  SequenceOptions o;  // recheck_fitness_ratio 0.9
  const Eigen::Isometry3d I = Eigen::Isometry3d::Identity();
  CHECK(needs_recheck(result(I, false, 0.9), 0.8, false, o));
  CHECK(needs_recheck(result(I, true, 0.2), 0.0, false, o));     // below min_fitness
  CHECK(needs_recheck(result(I, true, 0.71), 0.8, false, o));    // 0.71 < 0.72
  CHECK_FALSE(needs_recheck(result(I, true, 0.73), 0.8, false, o));
  CHECK(needs_recheck(result(I, true, 0.73), 0.8, true, o));     // departs
  o.recheck_fitness_ratio = 0;  // only on failure
  CHECK_FALSE(needs_recheck(result(I, true, 0.31), 0.8, false, o));
}

TEST_CASE("the refiner from the guess wins when the coarse result failed, fits worse, or departed and fits as well nearer the guess") {
  SequenceOptions o;  // recheck_fitness_tie 0.01
  const Eigen::Isometry3d v = make_transform(10, kZ, {0.05, 0, 0});
  const MotionPrior p = prior_with_velocity(v);
  const Eigen::Isometry3d off_guess = v * make_transform(0, kZ, {0.07, 0, 0});  // the coarse answer, 7 cm away
  const PairResult coarse = result(off_guess, true, 0.80);
  const double coarse_m = 0.07;
  // the refiner's answer from the guess must itself register
  CHECK_FALSE(guess_wins(result(off_guess, false, 0.3), result(v, false, 0.9), false, coarse_m, p, o));
  CHECK_FALSE(guess_wins(coarse, result(v, true, 0.29), true, coarse_m, p, o));
  // the coarse stages failed
  CHECK(guess_wins(result(off_guess, false, 0.9), result(v, true, 0.5), false, coarse_m, p, o));
  // it fits better
  CHECK(guess_wins(coarse, result(v, true, 0.81), false, coarse_m, p, o));
  // as well (within the tie), but only when the coarse result departed and this one lies nearer the guess
  CHECK_FALSE(guess_wins(coarse, result(v, true, 0.795), false, coarse_m, p, o));
  CHECK(guess_wins(coarse, result(v, true, 0.795), true, coarse_m, p, o));
  CHECK_FALSE(guess_wins(coarse, result(v, true, 0.789), true, coarse_m, p, o));  // past the tie
  const Eigen::Isometry3d farther = v * make_transform(0, kZ, {0, 0.08, 0});
  CHECK_FALSE(guess_wins(coarse, result(farther, true, 0.80), true, coarse_m, p, o));

  CHECK_THAT(why_guess_won(result(off_guess, false, 0.9), result(v, true, 0.5), coarse_m, 0, o),
             Contains("coarse stages failed (did not converge)"));
  CHECK_THAT(why_guess_won(coarse, result(v, true, 0.81), coarse_m, 0, o), Contains("coarse result fits worse (fitness 0.80"));
  CHECK_THAT(why_guess_won(coarse, result(v, true, 0.795), coarse_m, 0, o),
             Contains("departs from the constant-velocity guess by 0.070000 m"));
  CHECK_THAT(why_guess_won(coarse, result(v, true, 0.81), coarse_m, 0, o), Contains(": refined from the constant-velocity guess"));
}

TEST_CASE("the degenerate prior completes a result that failed only the degeneracy check, within 3 cm and 3 degrees of the prior") {
  SequenceOptions o;  // degenerate_prior_m 0.03, degenerate_prior_deg 3, min_fitness 0.3
  const Eigen::Isometry3d v = make_transform(10, kZ, {0.05, 0, 0});
  const MotionPrior p = prior_with_velocity(v);
  const Eigen::Isometry3d near = v * make_transform(2, kZ, {0.025, 0, 0});
  CHECK(prior_fixes(degenerate(near, 0.6, v), near, p, o));
  CHECK(prior_fixes(degenerate(near, 0.6, std::nullopt), near, p, o));  // refine-only: no coarse alignment to check
  const Eigen::Isometry3d far = v * make_transform(0, kZ, {0.035, 0, 0});
  CHECK_FALSE(prior_fixes(degenerate(far, 0.6, v), far, p, o));
  const Eigen::Isometry3d turned = v * make_transform(3.5, kZ, {0, 0, 0});
  CHECK_FALSE(prior_fixes(degenerate(turned, 0.6, v), turned, p, o));
  CHECK_FALSE(prior_fixes(degenerate(near, 0.29, v), near, p, o));  // below min_fitness
  PairResult other = degenerate(near, 0.6, v);
  other.refine->verdict = Verdict::failed;  // degenerate, but failed for another reason (the fitness floor)
  CHECK_FALSE(prior_fixes(other, near, p, o));
  PairResult flagless = degenerate(near, 0.6, v);
  flagless.refine->degenerate = false;  // a refiner that says weak without the flag: the verdict decides
  CHECK(prior_fixes(flagless, near, p, o));
  PairResult coarse_failed = degenerate(near, 0.6, v);
  coarse_failed.align->converged = false;
  CHECK_FALSE(prior_fixes(coarse_failed, near, p, o));
  PairResult contradicted = degenerate(near, 0.6, v);
  contradicted.free_space_failed = true;  // a camera saw empty space where the pose puts the other view
  CHECK_FALSE(prior_fixes(contradicted, near, p, o));
  SequenceOptions off = o;
  off.degenerate_prior_m = 0;
  CHECK_FALSE(prior_fixes(degenerate(near, 0.6, v), near, p, off));

  // view 1 has no velocity: the prior is the coarse alignment's estimate, and without one there is none
  const MotionPrior first = prior_with_velocity(Eigen::Isometry3d::Identity(), 1);
  const Eigen::Isometry3d coarse = make_transform(10, kZ, {0.3, 0, 0});
  const Eigen::Isometry3d by_coarse = coarse * make_transform(1, kZ, {0.01, 0, 0});
  CHECK(prior_fixes(degenerate(by_coarse, 0.6, coarse), by_coarse, first, o));
  CHECK_FALSE(prior_fixes(degenerate(by_coarse, 0.6, std::nullopt), by_coarse, first, o));
  CHECK_FALSE(prior_fixes(degenerate(by_coarse, 0.6, Eigen::Isometry3d::Identity()), by_coarse, first, o));

  CHECK_THAT(prior_note(degenerate(near, 0.6, v), p, o),
             Contains("the pairs leave one motion free (degenerate: a slide along x): the constant-velocity guess"));
  CHECK_THAT(prior_note(degenerate(by_coarse, 0.6, coarse), first, o), Contains("the coarse alignment's estimate"));
}
