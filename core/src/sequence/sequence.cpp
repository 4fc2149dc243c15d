// The sequence engine's driver (DESIGN 6b): the frame feed, the odometry,
// keyframes, loop closure, the pose graph, the merged model and the metrics, each
// a part of its own under reglab/engine/sequence/; this file only runs them in order.
#include <spdlog/spdlog.h>

#include <memory>
#include <optional>

#include "../clock.hpp"
#include "reglab/errors.hpp"
#include "reglab/engine/sequence.hpp"
#include "reglab/engine/sequence/up_axis.hpp"
#include "reglab/engine/sequence/feed.hpp"
#include "reglab/engine/sequence/keyframes.hpp"
#include "reglab/engine/sequence/loop_closure.hpp"
#include "reglab/engine/sequence/motion_prior.hpp"
#include "reglab/engine/sequence/odometry.hpp"
#include "reglab/engine/sequence/pipelines.hpp"
#include "reglab/threads.hpp"

namespace reglab {

namespace {

using namespace timing;

void check_inputs(const SequenceOptions& o, const Source& source) {
  if (!(o.model_voxel_m > 0)) throw InputError("the model voxel must be positive", "give e.g. --voxel 1cm");
  if (const auto n = source.size(); n && *n < 2)
    throw InputError("the sequence has " + std::to_string(*n) + " frame" + (*n == 1 ? "" : "s") +
                         ": reconstruction needs at least 2",
                     "give a source with two or more frames");
}

// One run: the parts as members, a method per stage.
class SequenceRun {
 public:
  SequenceRun(const SequenceOptions& o, Source& source, const Pipeline& pipeline, const Registry& registry)
      : o_(o), pipelines_(pipeline, registry, o), feed_((check_inputs(o, source), source), pipelines_, o),
        keyframes_(o.keyframe_angle_deg, o.keyframe_distance_m) {}

  SequenceResult run() {
    std::optional<IncomingView> incoming = feed_.read();
    if (incoming) begin();
    auto mark = Clock::now();
    double cpu_mark = cpu_now();
    for (size_t k = 0; incoming; ++k) {
      ViewRecord v = std::move(incoming->view);
      PreparedFrame view = std::move(incoming->prepared);
      incoming.reset();
      feed_.prefetch();  // view k+1, while this one registers
      std::optional<ThreadBudget> scope;
      if (feed_.ahead()) scope.emplace(feed_.registration_budget());
      odometry(k, v, std::move(view));
      keyframe(k);
      scope.reset();
      incoming = feed_.read();
      ViewRecord& w = result_.views[k];
      w.seconds = seconds_since(mark);
      mark = Clock::now();
      const double c = cpu_now();
      w.cpu_seconds = c - cpu_mark;
      cpu_mark = c;
      if (o_.progress) o_.progress(k, w.registered ? "fitness " + std::to_string(w.fitness) : "FAILED: " + w.reason);
    }
    if (result_.views.size() < 2)
      throw InputError("the sequence has " + std::to_string(result_.views.size()) + " frame" +
                           (result_.views.size() == 1 ? "" : "s") + ": reconstruction needs at least 2",
                       "give a source with two or more frames");
    close_the_loop();
    optimise();
    finish();
    return std::move(result_);
  }

 private:
  // after view 0 was read: the sequence's one resolution is known
  void begin() {
    result_.resolution = feed_.resolution();
    result_.coarse_resolution = feed_.coarse_resolution();
    sigma_ = o_.graph.sigma_m > 0 ? o_.graph.sigma_m : result_.resolution;
    const double max_corr = pipelines_.max_correspondence(result_.resolution);
    odometry_ = make_odometry(pipelines_, o_, result_.resolution, max_corr);
    verifier_.emplace(pipelines_, o_, result_.resolution, max_corr);
  }

  // view k's pose from odometry (view 0's is its ground truth, else the identity)
  void odometry(size_t k, ViewRecord v, PreparedFrame view) {
    if (k == 0) {
      v.odometry = v.truth ? *v.truth : Eigen::Isometry3d::Identity();
      odometry_->start(std::move(view), v.odometry);
    } else {
      const MotionPrior prior = motion_prior(result_.views, o_.guess);
      const OdometryStep s = odometry_->step(std::move(view), prior);
      record(v, s);
      v.odometry = prior.last * s.T_previous_view;
      result_.edges.push_back(s.edge);
    }
    v.pose = v.odometry;
    result_.views.push_back(std::move(v));
  }

  void record(ViewRecord& v, const OdometryStep& s) {
    v.align_s += s.align_s;
    v.refine_s += s.refine_s;
    v.coarse_vs_guess_m = s.coarse_vs_guess_m;
    v.coarse_vs_guess_deg = s.coarse_vs_guess_deg;
    v.coarse_fallback = s.coarse_fallback;
    v.degenerate = s.degenerate;
    v.fitness = s.fitness;
    v.free_space_violation = s.free_space_violation;
    v.inlier_rmse = s.inlier_rmse;
    v.reason = s.reason;
    v.registered = s.registered;
    result_.coarse_fallbacks += s.coarse_fallback;
    result_.degenerate_views += s.degenerate;
    if (!s.registered) {
      ++result_.failures;
      spdlog::warn("view {} ('{}') failed to register: {}; continuing from the constant-velocity guess", v.index,
                   v.id, s.reason);
    }
  }

  // view k becomes a keyframe when no keyframe is near it, and is then checked for
  // loops against the keyframes before it
  void keyframe(size_t k) {
    ViewRecord& v = result_.views[k];
    if (keyframes_.near(v.odometry)) return;
    const auto tl = Clock::now();
    const double cl = cpu_now();
    Keyframe kf;
    kf.view = k;
    kf.odometry = v.odometry;
    kf.prepared = pipelines_.for_loop_closure(odometry_->latest(), result_.resolution, result_.coarse_resolution);
    kf.frustum = frustum_of(*odometry_->latest().frame.cloud);
    v.keyframe = true;
    if (o_.loop_closure)
      for (const auto& [i, ov] : loop_candidates(keyframes_, k, kf.frustum, v.odometry, o_))
        add(verifier_->verify(keyframes_.all()[i], kf.prepared, k, v.odometry, ov));
    keyframes_.add(std::move(kf));
    v.loop_seconds = seconds_since(tl);
    v.loop_cpu_seconds = cpu_now() - cl;
  }

  void add(LoopVerdict verdict) {
    if (verdict.edge) result_.edges.push_back(*verdict.edge);
    result_.loop_candidates.push_back(std::move(verdict.candidate));
  }

  // a 360-degree pan ends where it began: the first view is a candidate for the last
  // one whatever the (drifted) pose estimates say, and verification decides
  void close_the_loop() {
    const size_t last = result_.views.size() - 1;
    if (o_.loop_closure && !keyframes_.empty() && last >= o_.loop_min_separation &&
        needs_closing_candidate(result_, last)) {
      const auto tl = Clock::now();
      const double cl = cpu_now();
      ViewRecord& v = result_.views[last];
      const PreparedFrame view =
          v.keyframe ? keyframes_.all().back().prepared
                     : pipelines_.for_loop_closure(odometry_->latest(), result_.resolution, result_.coarse_resolution);
      const Keyframe& first = keyframes_.all().front();
      const double ov = overlap(*first.prepared.frame.cloud, first.odometry, frustum_of(*view.frame.cloud), v.odometry);
      add(verifier_->verify(first, view, last, v.odometry, ov));
      v.loop_seconds += seconds_since(tl);
      v.seconds += seconds_since(tl);
      v.cpu_seconds += cpu_now() - cl;
      v.loop_cpu_seconds += cpu_now() - cl;
    }
    odometry_->release();
  }

  // the pose graph, when loop closure added loop edges
  void optimise() {
    size_t loops = 0;
    for (const auto& e : result_.edges) loops += e.kind == EdgeKind::Loop;
    if (!o_.loop_closure || loops == 0) return;
    std::vector<Eigen::Isometry3d> poses;
    for (const auto& v : result_.views) poses.push_back(v.odometry);
    PoseGraphOptions go = o_.graph;
    go.sigma_m = sigma_;
    result_.graph = optimise_pose_graph(poses, result_.edges, go);
    for (size_t i = 0; i < poses.size(); ++i) result_.views[i].pose = poses[i];
  }

  // the merged model at the final poses, and the metrics
  void finish() {
    std::vector<Eigen::Isometry3d> poses;
    for (const auto& v : result_.views) poses.push_back(v.pose);
    result_.keyframes = keyframes_.size();
    result_.model = keyframes_.merge(poses, o_.model_voxel_m);
    const UpAxis up = estimate_up(poses, result_.model.get());
    result_.up = up.up;
    result_.up_source = up.source;
    SequenceMetrics m = sequence_metrics(result_.views);
    result_.odometry_metrics = std::move(m.odometry);
    result_.metrics = std::move(m.poses);
  }

  const SequenceOptions& o_;
  const SequencePipelines pipelines_;
  FrameFeed feed_;
  SequenceResult result_;
  std::unique_ptr<Odometry> odometry_;
  std::optional<LoopVerifier> verifier_;
  KeyframeSet keyframes_;
  double sigma_ = 0;
};

}  // namespace

SequenceResult run_sequence(const SequenceOptions& options, Source& source, const Pipeline& pipeline,
                            const Registry& registry) {
  const auto t_start = Clock::now();
  SequenceRun run(options, source, pipeline, registry);
  SequenceResult result = run.run();
  result.seconds = seconds_since(t_start);
  return result;
}

}  // namespace reglab
