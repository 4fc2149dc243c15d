// Odometry (reglab/engine/sequence/odometry.hpp). Registration is the pipeline's
// (Pipeline::register_prepared); nothing here re-implements it.
#include "reglab/engine/sequence/odometry.hpp"

#include <algorithm>

#include "reglab/cloud.hpp"

namespace reglab {

namespace {

// adds a registration's align and refine seconds to the step's
void add_timings(OdometryStep& s, const PairResult& r) {
  for (const auto& [stage, seconds] : r.timings_s) {
    if (stage == "align") s.align_s += seconds;
    else if (stage == "refine") s.refine_s += seconds;
  }
}

// the view is registered with one motion from the prior
void use_prior(OdometryStep& s, const PairResult& r, const MotionPrior& prior, const SequenceOptions& o) {
  s.degenerate = true;
  s.reason = (s.reason.empty() ? "" : s.reason + "; ") + prior_note(r, prior, o);
}

}  // namespace

OdometryStep Odometry::conclude(OdometryStep s, const std::optional<PairResult>& r, std::string reason,
                                const std::optional<Eigen::Matrix<double, 6, 1>>& free_motion,
                                const PreparedFrame& view, const MotionPrior& prior, bool information_from_refiner) {
  if (r) {
    if ((r->converged || s.degenerate) && r->fitness >= o_.min_fitness) last_fitness_ = r->fitness;
    s.fitness = r->fitness;
    s.free_space_violation = r->free_space_violation;
    s.inlier_rmse = r->inlier_rmse;
    if (s.degenerate) reason.clear();  // registered, with one motion from the guess
    else if (!r->converged) reason = r->reason;
    else if (r->fitness < o_.min_fitness)
      reason = "fitness " + std::to_string(r->fitness) + " below " + std::to_string(o_.min_fitness);
  }
  s.registered = reason.empty();
  PoseGraphEdge& e = s.edge;
  e.target = prior.view - 1;
  e.source = prior.view;
  e.T_target_source = s.T_previous_view;
  e.kind = EdgeKind::Odometry;
  if (s.registered) {
    const Cloud& source = *view.frame.cloud;
    const Cloud& target = *previous_.frame.cloud;
    e.information = information_from_refiner ? edge_information(*r, source, target, e.T_target_source, max_corr_)
                                             : information_from_clouds(source, target, e.T_target_source, max_corr_);
    e.note = "registered";
    if (free_motion) {
      // what the pairs say along the free motion is next to nothing: loop closures may move it
      e.information = without_motion(e.information, *free_motion, std::max(0.0, r->refine->degeneracy_ratio));
      e.note = "registered; one motion from the motion prior";
    }
  } else {
    s.reason = reason;
    e.information = Matrix6d::Identity();
    e.strength = 1e-3;  // a guess, not a measurement: the loop edges may move it freely
    e.note = "constant-velocity guess: " + reason;
  }
  return s;
}

void FrameToFrameOdometry::start(PreparedFrame first, const Eigen::Isometry3d&) { previous_ = std::move(first); }

OdometryStep FrameToFrameOdometry::step(PreparedFrame view, const MotionPrior& prior) {
  const bool coarse = pipelines_.coarse_odometry();
  OdometryStep s;
  s.T_previous_view = prior.velocity;
  std::optional<PairResult> r =
      pipelines_.odometry().register_prepared(view, previous_, coarse ? prior.velocity : prior.seed);
  add_timings(s, *r);
  bool departs = false;
  if (coarse) departs = departs_from_guess(r->T_target_source, prior, o_, &s.coarse_vs_guess_m, &s.coarse_vs_guess_deg);
  if (coarse && pipelines_.refine_only() && needs_recheck(*r, last_fitness_, departs, o_)) {
    // The coarse stages fail on views with few distinctive key points (a wall,
    // a corner: 2-4 RANSAC inliers with ISS3D + SHOT on the room pan), or land
    // a wrong match ICP cannot leave (fitness 0.55 and 0.35 where neighbours
    // reach 0.8: 15 and 34 cm jumps, measured), or one it slides along a wall
    // from with an unchanged fitness (the paper's ISS3D + SHOT on the room pan:
    // a 7 cm error on edge 25->26 at fitness 0.80). Views 10 degrees apart are
    // close enough for the refiner alone from the motion guess: it replaces the
    // coarse result when that failed or fits worse, or departed from the guess
    // and fits no better; the view fails only when both fail.
    PairResult g = pipelines_.refine_only()->register_prepared(view, previous_, prior.velocity);
    add_timings(s, g);
    if (guess_wins(*r, g, departs, s.coarse_vs_guess_m, prior, o_)) {
      s.coarse_fallback = true;
      s.reason = why_guess_won(*r, g, s.coarse_vs_guess_m, s.coarse_vs_guess_deg, o_);
      r = std::move(g);
    } else if (!registers(*r, o_) && !registers(g, o_) && prior_fixes(g, g.T_target_source, prior, o_)) {
      // neither converged, and the refinement from the guess only failed its
      // degeneracy check: of the two it is the one whose free motion is the
      // guess's (the coarse result's is RANSAC's)
      s.coarse_fallback = true;
      s.reason = "the coarse result did not converge: refined from the constant-velocity guess";
      r = std::move(g);
    }
  }
  std::optional<Eigen::Matrix<double, 6, 1>> free_motion;
  if (registers(*r, o_)) {
    s.T_previous_view = r->T_target_source;
  } else if (prior_fixes(*r, r->T_target_source, prior, o_)) {
    s.T_previous_view = r->T_target_source;
    free_motion = r->refine->weakest_motion;
    use_prior(s, *r, prior, o_);
  }
  s = conclude(std::move(s), r, "", free_motion, view, prior, true);
  previous_ = std::move(view);
  return s;
}

void FrameToModelOdometry::start(PreparedFrame first, const Eigen::Isometry3d& T_world_first) {
  model_.add(*first.frame.cloud, T_world_first);
  previous_ = std::move(first);
}

OdometryStep FrameToModelOdometry::step(PreparedFrame view, const MotionPrior& prior) {
  OdometryStep s;
  s.T_previous_view = prior.velocity;
  Eigen::Isometry3d guess = prior.seed;
  if (pipelines_.coarse_odometry()) {
    const PairResult c = pipelines_.full().register_prepared(view, previous_, prior.velocity);
    add_timings(s, c);
    guess = registers(c, o_) ? c.T_target_source : prior.velocity;
  }
  const Eigen::Isometry3d predicted = prior.last * guess;
  // the part of the model the view can see: its points' box at the guess, widened
  Eigen::Vector3f lo = Eigen::Vector3f::Constant(1e9f), hi = Eigen::Vector3f::Constant(-1e9f);
  const Cloud moved = *transformed(*view.frame.cloud, predicted);
  for (const auto& p : moved.points)
    if (is_finite(p)) {
      lo = lo.cwiseMin(p.getVector3fMap());
      hi = hi.cwiseMax(p.getVector3fMap());
    }
  const float margin = 0.3f;
  PreparedFrame target;
  target.frame.id = "model";
  target.frame.cloud = model_.cloud(lo.array() - margin, hi.array() + margin);
  target.frame.resolution = resolution_;
  std::optional<PairResult> r;
  std::string reason;
  std::optional<Eigen::Matrix<double, 6, 1>> free_motion;
  if (target.frame.cloud->empty()) {
    reason = "the model has no points where the view is predicted";
  } else {
    r = pipelines_.refine_only()->register_prepared(view, target, predicted);
    add_timings(s, *r);
    const Eigen::Isometry3d rel = prior.last.inverse() * r->T_target_source;
    if (registers(*r, o_)) {
      s.T_previous_view = rel;
    } else if (prior_fixes(*r, rel, prior, o_)) {
      s.T_previous_view = rel;
      // found against the model (world frame); the edge lives in the previous view's
      free_motion = twist_in_frame(prior.last.inverse(), r->refine->weakest_motion);
      use_prior(s, *r, prior, o_);
    }
  }
  s = conclude(std::move(s), r, reason, free_motion, view, prior, false);
  model_.add(*view.frame.cloud, prior.last * s.T_previous_view);
  previous_ = std::move(view);
  return s;
}

std::unique_ptr<Odometry> make_odometry(const SequencePipelines& pipelines, const SequenceOptions& o,
                                        double resolution, double max_corr) {
  if (o.odometry == OdometryMode::FrameToModel)
    return std::make_unique<FrameToModelOdometry>(pipelines, o, resolution, max_corr);
  return std::make_unique<FrameToFrameOdometry>(pipelines, o, resolution, max_corr);
}

}  // namespace reglab
