// The motion prior and the fallback rules (reglab/engine/sequence/motion_prior.hpp).
#include "reglab/engine/sequence/motion_prior.hpp"

#include "reglab/metrics.hpp"

namespace reglab {

MotionPrior motion_prior(const std::vector<ViewRecord>& views, MotionGuess guess) {
  MotionPrior p;
  p.view = views.size();
  p.last = views.back().odometry;
  if (p.velocity_known()) p.velocity = views[p.view - 2].odometry.inverse() * p.last;
  p.seed = guess == MotionGuess::ConstantVelocity ? p.velocity : Eigen::Isometry3d::Identity();
  return p;
}

bool registers(const PairResult& r, const SequenceOptions& o) { return r.converged && r.fitness >= o.min_fitness; }

bool departs_from_guess(const Eigen::Isometry3d& rel, const MotionPrior& prior, const SequenceOptions& o, double* m,
                        double* deg) {
  const double dm = translation_error_m(rel, prior.velocity), ddeg = rotation_error_deg(rel, prior.velocity);
  if (m) *m = dm;
  if (deg) *deg = ddeg;
  return prior.velocity_known() &&
         ((o.recheck_motion_m > 0 && dm > o.recheck_motion_m) || (o.recheck_motion_deg > 0 && ddeg > o.recheck_motion_deg));
}

bool needs_recheck(const PairResult& coarse, double last_fitness, bool departs, const SequenceOptions& o) {
  return !registers(coarse, o) || coarse.fitness < o.recheck_fitness_ratio * last_fitness || departs;
}

bool guess_wins(const PairResult& coarse, const PairResult& g, bool departs, double coarse_vs_guess_m,
                const MotionPrior& prior, const SequenceOptions& o) {
  return registers(g, o) &&
         (!registers(coarse, o) || g.fitness > coarse.fitness ||
          (departs && g.fitness >= coarse.fitness - o.recheck_fitness_tie &&
           translation_error_m(g.T_target_source, prior.velocity) < coarse_vs_guess_m));
}

std::string why_guess_won(const PairResult& coarse, const PairResult& g, double coarse_vs_guess_m,
                          double coarse_vs_guess_deg, const SequenceOptions& o) {
  return (!registers(coarse, o) ? "coarse stages failed (" + coarse.reason + ")"
          : g.fitness > coarse.fitness
              ? "coarse result fits worse (fitness " + std::to_string(coarse.fitness) + ")"
              : "coarse result departs from the constant-velocity guess by " + std::to_string(coarse_vs_guess_m) +
                    " m, " + std::to_string(coarse_vs_guess_deg) + " deg and fits no better (" +
                    std::to_string(coarse.fitness) + " vs " + std::to_string(g.fitness) + ")") +
         ": refined from the constant-velocity guess";
}

bool prior_fixes(const PairResult& r, const Eigen::Isometry3d& rel, const MotionPrior& prior, const SequenceOptions& o) {
  // never a pose a camera contradicts (the free-space check): no prior makes it right
  if (!(o.degenerate_prior_m > 0 && o.degenerate_prior_deg > 0 && r.refine && verdict_of(*r.refine) == Verdict::weak &&
        (!r.align || r.align->converged) && r.fitness >= o.min_fitness && !r.free_space_failed))
    return false;
  auto near = [&](const Eigen::Isometry3d& guess) {
    return translation_error_m(rel, guess) <= o.degenerate_prior_m && rotation_error_deg(rel, guess) <= o.degenerate_prior_deg;
  };
  // no velocity before the third view: the coarse alignment's estimate (key
  // points and descriptors, independent of ICP) is the prior of the second
  if (prior.view == 1) return r.align.has_value() && near(r.align->T_target_source);
  return near(prior.velocity);
}

std::string prior_note(const PairResult& r, const MotionPrior& prior, const SequenceOptions& o) {
  return "the pairs leave one motion free (" + r.reason + "): " +
         (prior.view == 1 ? "the coarse alignment's estimate" : "the constant-velocity guess") +
         ", which this motion lies within " + std::to_string(o.degenerate_prior_m) + " m and " +
         std::to_string(o.degenerate_prior_deg) + " deg of, fixes it";
}

}  // namespace reglab
