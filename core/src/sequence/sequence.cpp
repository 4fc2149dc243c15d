// The sequence module's driver: odometry over a stream, keyframes, loop closure,
// the pose graph and the merged model (DESIGN 6b). Registration is the
// pipeline's (Pipeline::features / register_prepared); nothing here re-implements it.
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <ctime>
#include <cmath>
#include <condition_variable>
#include <functional>
#include <future>
#include <memory>
#include <mutex>
#include <thread>
#include <unordered_map>

#include "reglab/threads.hpp"

#include "reglab/cloud.hpp"
#include "reglab/errors.hpp"
#include "reglab/metrics.hpp"
#include "reglab/sequence.hpp"

namespace reglab {

namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }
// process CPU time, all threads: wall time on a shared machine says little
double cpu_now() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

// Mean position, colour and normal per voxel: points accumulate, so the running
// model's size is bounded by the scene's extent / leaf, not by the frames added.
class VoxelModel {
 public:
  explicit VoxelModel(double leaf) : leaf_(leaf) {}

  void add(const Cloud& cloud, const Eigen::Isometry3d& T) {
    const Eigen::Matrix3f R = T.linear().cast<float>();
    const Eigen::Vector3f t = T.translation().cast<float>();
    for (const auto& p : cloud.points) {
      if (!is_finite(p)) continue;
      const Eigen::Vector3f x = R * p.getVector3fMap() + t;
      Acc& a = voxels_[key(x)];
      a.xyz += x.cast<double>();
      Eigen::Vector3f n = R * p.getNormalVector3fMap();
      if (n.allFinite()) {
        a.normal += n.cast<double>();
        ++a.normals;
      }
      a.rgb += Eigen::Vector3d(p.r, p.g, p.b);
      ++a.count;
    }
  }

  size_t size() const { return voxels_.size(); }

  // The model's points inside [lo, hi] (everything when lo > hi).
  Cloud::Ptr cloud(const Eigen::Vector3f& lo = Eigen::Vector3f::Constant(1),
                   const Eigen::Vector3f& hi = Eigen::Vector3f::Constant(0)) const {
    auto out = std::make_shared<Cloud>();
    out->reserve(voxels_.size());
    const bool crop = (lo.array() <= hi.array()).all();
    for (const auto& [_, a] : voxels_) {
      const Eigen::Vector3f x = (a.xyz / a.count).cast<float>();
      if (crop && ((x.array() < lo.array()).any() || (x.array() > hi.array()).any())) continue;
      Point p;
      p.getVector3fMap() = x;
      const Eigen::Vector3d n = a.normal.normalized();
      if (a.normals > 0 && n.allFinite()) {
        p.getNormalVector3fMap() = n.cast<float>();
      } else {
        p.normal_x = p.normal_y = p.normal_z = std::numeric_limits<float>::quiet_NaN();
      }
      p.curvature = 0;
      const Eigen::Vector3d c = a.rgb / a.count;
      p.r = static_cast<uint8_t>(std::lround(c.x()));
      p.g = static_cast<uint8_t>(std::lround(c.y()));
      p.b = static_cast<uint8_t>(std::lround(c.z()));
      out->push_back(p);
    }
    // deterministic order whatever the hash map's iteration: sort by position
    std::sort(out->points.begin(), out->points.end(), [](const Point& a, const Point& b) {
      return std::tie(a.x, a.y, a.z) < std::tie(b.x, b.y, b.z);
    });
    out->width = static_cast<uint32_t>(out->size());
    out->height = 1;
    out->is_dense = false;
    return out;
  }

 private:
  struct Acc {
    Eigen::Vector3d xyz = Eigen::Vector3d::Zero(), normal = Eigen::Vector3d::Zero(), rgb = Eigen::Vector3d::Zero();
    size_t count = 0, normals = 0;
  };
  uint64_t key(const Eigen::Vector3f& x) const {
    auto c = [&](float v) { return static_cast<uint64_t>(static_cast<int64_t>(std::floor(v / leaf_)) + (1 << 20)) & 0x1fffff; };
    return c(x.x()) | (c(x.y()) << 21) | (c(x.z()) << 42);
  }
  double leaf_;
  std::unordered_map<uint64_t, Acc> voxels_;
};

double angle_deg(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) { return rotation_error_deg(a, b); }

bool is_zero(const Matrix6d& m) { return !(m.cwiseAbs().maxCoeff() > 0); }

// The view's frustum, from its own points in its camera frame (no intrinsics
// needed): the tangent ranges x/z, y/z and the farthest depth.
struct Frustum {
  float tx0 = 0, tx1 = 0, ty0 = 0, ty1 = 0, zmax = 0;
  bool contains(const Eigen::Vector3f& p) const {
    if (!(p.z() > 0.05f) || p.z() > zmax) return false;
    const float tx = p.x() / p.z(), ty = p.y() / p.z();
    return tx >= tx0 && tx <= tx1 && ty >= ty0 && ty <= ty1;
  }
};

Frustum frustum_of(const Cloud& cloud) {
  Frustum f;
  f.tx0 = f.ty0 = 1e9f;
  f.tx1 = f.ty1 = -1e9f;
  for (const auto& p : cloud.points) {
    if (!is_finite(p) || p.z <= 0.05f) continue;
    f.tx0 = std::min(f.tx0, p.x / p.z);
    f.tx1 = std::max(f.tx1, p.x / p.z);
    f.ty0 = std::min(f.ty0, p.y / p.z);
    f.ty1 = std::max(f.ty1, p.y / p.z);
    f.zmax = std::max(f.zmax, p.z);
  }
  return f;
}

struct Keyframe {
  size_t view = 0;
  PreparedFrame prepared;
  Frustum frustum;
  bool described = false;
};

// Fraction of (up to 400 evenly spaced) points of `from` that fall in the frustum
// of `to`, both at their estimated poses.
double overlap(const Keyframe& from, const Eigen::Isometry3d& pose_from, const Frustum& to_frustum,
               const Eigen::Isometry3d& pose_to) {
  const Cloud& c = *from.prepared.frame.cloud;
  if (c.empty()) return 0;
  const Eigen::Isometry3d T = pose_to.inverse() * pose_from;
  const Eigen::Matrix3f R = T.linear().cast<float>();
  const Eigen::Vector3f t = T.translation().cast<float>();
  const size_t step = std::max<size_t>(1, c.size() / 400);
  size_t in = 0, n = 0;
  for (size_t i = 0; i < c.size(); i += step) {
    if (!is_finite(c.points[i])) continue;
    ++n;
    if (to_frustum.contains(R * c.points[i].getVector3fMap() + t)) ++in;
  }
  return n ? static_cast<double>(in) / static_cast<double>(n) : 0;
}

size_t finite_points(const Frame& f) { return f.cloud ? count_finite(*f.cloud) : 0; }

// adds a registration's align and refine seconds to the view's
void add_timings(ViewRecord& v, const PairResult& r) {
  for (const auto& [stage, s] : r.timings_s) {
    if (stage == "align") v.align_s += s;
    else if (stage == "refine") v.refine_s += s;
  }
}

// A thread that runs one job at a time with its own thread budget, for the life
// of a sequence.
class AheadThread {
 public:
  explicit AheadThread(int threads) : thread_([this, threads] { loop(threads); }) {}
  ~AheadThread() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    cv_.notify_one();
    thread_.join();
  }
  AheadThread(const AheadThread&) = delete;
  AheadThread& operator=(const AheadThread&) = delete;

  template <class F>
  auto run(F f) -> std::future<decltype(f())> {
    auto task = std::make_shared<std::packaged_task<decltype(f())()>>(std::move(f));
    auto future = task->get_future();
    {
      std::lock_guard<std::mutex> lock(mutex_);
      job_ = [task] { (*task)(); };
    }
    cv_.notify_one();
    return future;
  }

 private:
  void loop(int threads) {
    ThreadBudget scope(threads);
    for (;;) {
      std::function<void()> job;
      {
        std::unique_lock<std::mutex> lock(mutex_);
        cv_.wait(lock, [this] { return stop_ || job_; });
        if (!job_) return;  // stopped with nothing queued
        job = std::move(job_);
        job_ = nullptr;
      }
      job();
    }
  }
  std::mutex mutex_;
  std::condition_variable cv_;
  std::function<void()> job_;
  bool stop_ = false;
  std::thread thread_;  // last: started once the members above exist
};

}  // namespace

Cloud::Ptr voxel_merge(const Cloud& cloud, double leaf) {
  if (!(leaf > 0)) throw InputError("the voxel leaf must be positive", "give a leaf > 0");
  VoxelModel m(leaf);
  m.add(cloud, Eigen::Isometry3d::Identity());
  return m.cloud();
}

SequenceResult run_sequence(const SequenceOptions& o, Source& source, const Pipeline& given_pipeline,
                            const Registry& registry) {
  const auto t_start = Clock::now();
  // the refiner's degeneracy probe on, unless the pipeline says otherwise
  std::optional<Pipeline> probing;
  if (const auto& refiner = given_pipeline.spec().refiner; refiner && !o.degeneracy_probe.empty()) {
    const ParamTable& table = registry.require(Kind::Refiner, refiner->plugin).info->params;
    if (table.find("degeneracy_probe") && !refiner->params.given("degeneracy_probe")) {
      PipelineSpec s = given_pipeline.spec();
      table.set(s.refiner->params, "degeneracy_probe", o.degeneracy_probe, s.refiner->where,
                "the sequence's degeneracy_probe");
      probing.emplace(s, registry);
    }
  }
  const Pipeline& pipeline = probing ? *probing : given_pipeline;
  const PipelineSpec& spec = pipeline.spec();
  const bool has_coarse = spec.aligner.has_value();
  if (!spec.refiner && !has_coarse)
    throw InputError("the pipeline '" + spec.name + "' has neither coarse stages nor a refiner",
                     "add a refiner (e.g. `refiner: {icp_point_to_plane: {}}`)", {spec.file});
  if (!o.coarse && !spec.refiner)
    throw InputError("--no-coarse needs a refiner, and the pipeline '" + spec.name + "' has none",
                     "add a refiner to the pipeline or drop --no-coarse", {spec.file});
  if (o.odometry == OdometryMode::FrameToModel && !spec.refiner)
    throw InputError("frame-to-model odometry refines against the model and needs a refiner",
                     "add a refiner to the pipeline or use --odometry frame-to-frame", {spec.file});
  if (!(o.model_voxel_m > 0)) throw InputError("the model voxel must be positive", "give e.g. --voxel 1cm");
  if (const auto n = source.size(); n && *n < 2)
    throw InputError("the sequence has " + std::to_string(*n) + " frame" + (*n == 1 ? "" : "s") +
                         ": reconstruction needs at least 2",
                     "give a source with two or more frames");

  // The refiner alone (no preprocessing, no coarse stages): frames are preprocessed
  // once by `pipeline`, and a refine-only pipeline registers them from a guess.
  std::optional<Pipeline> refine_only;
  if (spec.refiner) {
    PipelineSpec r = spec;
    r.preprocess.clear();
    r.detector.reset();
    r.descriptor.reset();
    r.aligner.reset();
    r.name = spec.name + " (refiner only)";
    refine_only.emplace(r, registry);
  }
  const bool coarse_odometry = o.coarse && has_coarse;
  const Pipeline& odometry_pipeline = coarse_odometry ? pipeline : *refine_only;
  // loop candidates use the coarse stages when there are any (--no-coarse is about odometry)
  const bool describe_keyframes = o.loop_closure && has_coarse;

  SequenceResult result;
  std::vector<Keyframe> keyframes;
  std::optional<VoxelModel> model;
  if (o.odometry == OdometryMode::FrameToModel) model.emplace(o.model_voxel_m);
  PreparedFrame previous;
  double last_fitness = 0;  // of the last registered view: the yardstick of the coarse recheck
  double max_corr = 0;
  double sigma = o.graph.sigma_m;

  auto information_for = [&](const PairResult& r, const Cloud& src, const Cloud& tgt, const Eigen::Isometry3d& T) {
    if (r.refine && !is_zero(r.refine->information)) return r.refine->information;
    return information_from_clouds(src, tgt, T, max_corr);
  };

  // Registers keyframe view `kf` (target) and the current view (source) and checks
  // the result against the odometry's prediction.
  auto verify_loop = [&](const Keyframe& kf, const PreparedFrame& current, size_t view) {
    LoopCandidate c;
    c.target = kf.view;
    c.source = view;
    const Eigen::Isometry3d predicted = result.views[kf.view].odometry.inverse() * result.views[view].odometry;
    std::optional<PairResult> r;
    if (has_coarse) r = pipeline.register_prepared(current, kf.prepared, predicted);
    auto passes = [&](const PairResult& x, std::string& why) {
      const double rot = angle_deg(x.T_target_source, predicted);
      const double tr = translation_error_m(x.T_target_source, predicted);
      if (!x.converged) why = "registration failed: " + x.reason;
      else if (x.fitness < o.loop_min_fitness) why = "fitness " + std::to_string(x.fitness) + " < " + std::to_string(o.loop_min_fitness);
      else if (x.inlier_rmse > o.loop_max_rmse_res * result.resolution)
        why = "inlier RMSE " + std::to_string(x.inlier_rmse) + " m > " + std::to_string(o.loop_max_rmse_res * result.resolution) + " m";
      else if (rot > o.loop_max_rotation_deg) why = "disagrees with odometry by " + std::to_string(rot) + " deg";
      else if (tr > o.loop_max_translation_m) why = "disagrees with odometry by " + std::to_string(tr) + " m";
      else return true;
      return false;
    };
    std::string why;
    bool ok = r && passes(*r, why);
    if (!ok && refine_only) {  // the pose estimate is often close enough for the refiner alone
      std::string why2;
      PairResult r2 = refine_only->register_prepared(current, kf.prepared, predicted);
      if (passes(r2, why2)) {
        r = std::move(r2);
        ok = true;
      } else {
        if (!why.empty()) why += "; ";
        why += "refined from the estimate: " + why2;
      }
    }
    if (r) {
      c.fitness = r->fitness;
      c.inlier_rmse = r->inlier_rmse;
      c.rotation_vs_odometry_deg = angle_deg(r->T_target_source, predicted);
      c.translation_vs_odometry_m = translation_error_m(r->T_target_source, predicted);
    }
    c.accepted = ok;
    c.reason = ok ? "accepted" : why;
    if (ok) {
      PoseGraphEdge e;
      e.target = kf.view;
      e.source = view;
      e.T_target_source = r->T_target_source;
      e.information = information_for(*r, *current.frame.cloud, *kf.prepared.frame.cloud, r->T_target_source);
      e.kind = EdgeKind::Loop;
      e.robust = true;
      e.note = "fitness " + std::to_string(r->fitness) + ", rmse " + std::to_string(r->inlier_rmse);
      result.edges.push_back(e);
    }
    spdlog::info("loop {} -> {} (overlap {:.2f}): {}", view, kf.view, c.overlap, c.reason);
    return c;
  };

  // A registration that failed only the refiner's degeneracy check and whose motion
  // `rel` lies near the constant-velocity guess: the pairs fix five motions, the
  // guess the free one (SequenceOptions::degenerate_prior_m).
  auto prior_fixes = [&](const PairResult& x, const Eigen::Isometry3d& rel, const Eigen::Isometry3d& velocity,
                         size_t view) {
    if (!(o.degenerate_prior_m > 0 && o.degenerate_prior_deg > 0 && x.refine && x.refine->degenerate &&
          (!x.align || x.align->converged) && x.fitness >= o.min_fitness))
      return false;
    auto near = [&](const Eigen::Isometry3d& prior) {
      return translation_error_m(rel, prior) <= o.degenerate_prior_m && angle_deg(rel, prior) <= o.degenerate_prior_deg;
    };
    // no velocity before the third view: the coarse alignment's estimate (key
    // points and descriptors, independent of ICP) is the prior of the second
    if (view == 1) return x.align.has_value() && near(x.align->T_target_source);
    return near(velocity);
  };

  auto describe = [&](Keyframe& kf) {
    if (describe_keyframes && !kf.described && !coarse_odometry) {
      kf.prepared = pipeline.features(kf.prepared.frame, result.resolution, result.coarse_resolution);
    }
    kf.described = true;
  };

  // One view read and prepared (preprocess, coarse copy, key points, descriptors):
  // the part that needs nothing from the views before it but the sequence's one
  // resolution, fixed by view 0.
  struct Incoming {
    ViewRecord v;
    PreparedFrame current;
  };
  auto fetch = [&](size_t k) -> std::optional<Incoming> {
    if (o.max_frames && k >= o.max_frames) return std::nullopt;
    const auto ts = Clock::now();
    std::optional<Frame> frame = source.next();
    if (!frame) return std::nullopt;
    Incoming in;
    ViewRecord& v = in.v;
    v.source_s = seconds_since(ts);
    const auto t0 = Clock::now();
    v.index = k;
    v.id = frame->id.empty() ? std::to_string(k) : frame->id;
    v.timestamp = frame->timestamp;
    v.truth = frame->T_world_frame;
    if (finite_points(*frame) == 0)
      throw InputError("frame " + std::to_string(k) + " ('" + v.id + "') has no points",
                       "remove the empty frame from the sequence or fix its file", {v.id});
    const Frame pre = pipeline.preprocess(*frame);
    frame.reset();
    v.preprocess_s = seconds_since(t0);
    if (k == 0) {
      // one resolution for the whole sequence: every pair resolves Nres alike
      result.resolution = o.resolution_m > 0 ? o.resolution_m : pre.resolution;
      if (!(sigma > 0)) sigma = result.resolution;
      max_corr = 3 * result.resolution;
      if (spec.refiner && spec.refiner->params.has("max_correspondence_distance"))
        max_corr = spec.refiner->params.length("max_correspondence_distance").metres(result.resolution);
    }
    in.current = odometry_pipeline.features(pre, result.resolution, result.coarse_resolution);
    if (k == 0 && has_coarse && !spec.coarse_preprocess.empty())  // loop candidates use it without coarse odometry
      result.coarse_resolution = coarse_odometry ? in.current.coarse.resolution : pipeline.coarsen(pre).resolution;
    v.preprocess_s += in.current.preprocess_s;  // coarse_preprocess
    v.detect_s = in.current.detect_s;
    v.describe_s = in.current.describe_s;
    v.points = pre.cloud->size();
    return in;
  };

  // With a budget of two or more threads, view k+1 is read and prepared while view
  // k registers, each on half of the budget: preparation and registration are each
  // about half of a view's work, and neither keeps two cores busy on its own (k-d
  // tree builds, PCL's serial parts). Results do not depend on it: every stage gives
  // the same answer for any thread count (tests/determinism). A view's seconds are
  // then the time between two views' completions (the throughput), its CPU seconds
  // the process CPU time over that span; view 0 is read and prepared first, alone
  // (it fixes the resolution the others are prepared with).
  const int budget = thread_budget();
  const bool ahead = o.prepare_ahead && budget >= 2;
  // one thread for the whole sequence, not one per view: a new thread per view
  // spread the preparations' allocations over malloc's per-thread arenas, and the
  // peak grew with the sequence length (433 MB at 36 views, 606 MB at 144; with one
  // thread 434 and 519 MB, measured on the room pan)
  std::optional<AheadThread> worker;
  if (ahead) worker.emplace(budget_share(budget, 2, 1));
  auto mark = Clock::now();
  double cpu_mark = cpu_now();
  std::optional<Incoming> incoming = fetch(0);
  size_t k = 0;
  for (; incoming; ++k) {
    ViewRecord v = std::move(incoming->v);
    PreparedFrame current = std::move(incoming->current);
    incoming.reset();
    std::future<std::optional<Incoming>> next;
    if (ahead) next = worker->run([&fetch, i = k + 1] { return fetch(i); });
    std::optional<ThreadBudget> scope;
    if (ahead) scope.emplace(budget_share(budget, 2, 0));

    if (k == 0) {
      v.odometry = v.truth ? *v.truth : Eigen::Isometry3d::Identity();
      if (!v.truth) result.up = -Eigen::Vector3d::UnitY();  // camera y points down
      if (model) model->add(*current.frame.cloud, v.odometry);
    } else {
      const Eigen::Isometry3d& last = result.views[k - 1].odometry;
      const Eigen::Isometry3d velocity =
          k >= 2 ? result.views[k - 2].odometry.inverse() * last : Eigen::Isometry3d::Identity();
      const Eigen::Isometry3d seed = o.guess == MotionGuess::ConstantVelocity ? velocity : Eigen::Isometry3d::Identity();
      Eigen::Isometry3d rel = velocity;
      std::optional<PairResult> r;
      std::string reason;
      // the free motion of a view the motion model completed, in the edge's target
      // frame (the previous view's)
      std::optional<Eigen::Matrix<double, 6, 1>> free_motion;
      auto use_prior = [&](const PairResult& x) {
        v.degenerate = true;
        ++result.degenerate_views;
        v.reason = (v.reason.empty() ? "" : v.reason + "; ") + "the pairs leave one motion free (" + x.reason +
                   "): " + (k == 1 ? "the coarse alignment's estimate" : "the constant-velocity guess") +
                   ", which this motion lies within " +
                   std::to_string(o.degenerate_prior_m) + " m and " + std::to_string(o.degenerate_prior_deg) +
                   " deg of, fixes it";
      };
      if (o.odometry == OdometryMode::FrameToFrame) {
        r = odometry_pipeline.register_prepared(current, previous, coarse_odometry ? velocity : seed);
        add_timings(v, *r);
        const bool ok = r->converged && r->fitness >= o.min_fitness;
        if (coarse_odometry) {
          v.coarse_vs_guess_m = translation_error_m(r->T_target_source, velocity);
          v.coarse_vs_guess_deg = angle_deg(r->T_target_source, velocity);
        }
        // a velocity is known from the third view on (k >= 2)
        const bool departs = k >= 2 && ((o.recheck_motion_m > 0 && v.coarse_vs_guess_m > o.recheck_motion_m) ||
                                        (o.recheck_motion_deg > 0 && v.coarse_vs_guess_deg > o.recheck_motion_deg));
        if (coarse_odometry && refine_only && (!ok || r->fitness < o.recheck_fitness_ratio * last_fitness || departs)) {
          // The coarse stages fail on views with few distinctive key points (a wall,
          // a corner: 2-4 RANSAC inliers with ISS3D + SHOT on the room pan), or land
          // a wrong match ICP cannot leave (fitness 0.55 and 0.35 where neighbours
          // reach 0.8: 15 and 34 cm jumps, measured), or one it slides along a wall
          // from with an unchanged fitness (the paper's ISS3D + SHOT on the room pan:
          // a 7 cm error on edge 25->26 at fitness 0.80). Views 10 degrees apart are
          // close enough for the refiner alone from the motion guess: it replaces the
          // coarse result when that failed or fits worse, or departed from the guess
          // and fits no better; the view fails only when both fail.
          PairResult g = refine_only->register_prepared(current, previous, velocity);
          add_timings(v, g);
          const bool g_ok = g.converged && g.fitness >= o.min_fitness;
          const bool wins = g_ok && (!ok || g.fitness > r->fitness ||
                                     (departs && g.fitness >= r->fitness - o.recheck_fitness_tie &&
                                      translation_error_m(g.T_target_source, velocity) < v.coarse_vs_guess_m));
          if (wins) {
            v.coarse_fallback = true;
            v.reason = (!ok ? "coarse stages failed (" + r->reason + ")"
                        : g.fitness > r->fitness ? "coarse result fits worse (fitness " + std::to_string(r->fitness) + ")"
                                                 : "coarse result departs from the constant-velocity guess by " +
                                                       std::to_string(v.coarse_vs_guess_m) + " m, " +
                                                       std::to_string(v.coarse_vs_guess_deg) + " deg and fits no better (" +
                                                       std::to_string(r->fitness) + " vs " + std::to_string(g.fitness) + ")") +
                       ": refined from the constant-velocity guess";
            ++result.coarse_fallbacks;
            r = std::move(g);
          } else if (!ok && !g_ok && prior_fixes(g, g.T_target_source, velocity, k)) {
            // neither converged, and the refinement from the guess only failed its
            // degeneracy check: of the two it is the one whose free motion is the
            // guess's (the coarse result's is RANSAC's)
            v.coarse_fallback = true;
            v.reason = "the coarse result did not converge: refined from the constant-velocity guess";
            ++result.coarse_fallbacks;
            r = std::move(g);
          }
        }
        if (r->converged && r->fitness >= o.min_fitness) {
          rel = r->T_target_source;
        } else if (prior_fixes(*r, r->T_target_source, velocity, k)) {
          rel = r->T_target_source;
          free_motion = r->refine->weakest_motion;
          use_prior(*r);
        }
      } else {
        Eigen::Isometry3d guess_rel = seed;
        if (coarse_odometry) {
          const PairResult c = pipeline.register_prepared(current, previous, velocity);
          add_timings(v, c);
          guess_rel = c.converged && c.fitness >= o.min_fitness ? c.T_target_source : velocity;
        }
        const Eigen::Isometry3d predicted = last * guess_rel;
        // the part of the model the view can see: its points' box at the guess, widened
        Eigen::Vector3f lo = Eigen::Vector3f::Constant(1e9f), hi = Eigen::Vector3f::Constant(-1e9f);
        const Cloud moved = *transformed(*current.frame.cloud, predicted);
        for (const auto& p : moved.points)
          if (is_finite(p)) {
            lo = lo.cwiseMin(p.getVector3fMap());
            hi = hi.cwiseMax(p.getVector3fMap());
          }
        const float margin = 0.3f;
        PreparedFrame target;
        target.frame.id = "model";
        target.frame.cloud = model->cloud(lo.array() - margin, hi.array() + margin);
        target.frame.resolution = result.resolution;
        if (target.frame.cloud->empty()) {
          r.reset();
          reason = "the model has no points where the view is predicted";
        } else {
          r = refine_only->register_prepared(current, target, predicted);
          add_timings(v, *r);
          if (r->converged && r->fitness >= o.min_fitness) {
            rel = last.inverse() * r->T_target_source;
          } else if (prior_fixes(*r, last.inverse() * r->T_target_source, velocity, k)) {
            rel = last.inverse() * r->T_target_source;
            // found against the model (world frame); the edge lives in the previous view's
            free_motion = twist_in_frame(last.inverse(), r->refine->weakest_motion);
            use_prior(*r);
          }
        }
      }
      if (r) {
        if ((r->converged || v.degenerate) && r->fitness >= o.min_fitness) last_fitness = r->fitness;
        v.fitness = r->fitness;
        v.inlier_rmse = r->inlier_rmse;
        if (v.degenerate) reason.clear();  // registered, with one motion from the guess
        else if (!r->converged) reason = r->reason;
        else if (r->fitness < o.min_fitness)
          reason = "fitness " + std::to_string(r->fitness) + " below " + std::to_string(o.min_fitness);
      }
      v.registered = reason.empty();
      v.odometry = last * rel;
      PoseGraphEdge e;
      e.target = k - 1;
      e.source = k;
      e.T_target_source = rel;
      e.kind = EdgeKind::Odometry;
      if (v.registered) {
        e.information = o.odometry == OdometryMode::FrameToFrame
                            ? information_for(*r, *current.frame.cloud, *previous.frame.cloud, rel)
                            : information_from_clouds(*current.frame.cloud, *previous.frame.cloud, rel, max_corr);
        e.note = "registered";
        if (free_motion) {
          // what the pairs say along the free motion is next to nothing: loop closures may move it
          e.information = without_motion(e.information, *free_motion, std::max(0.0, r->refine->degeneracy_ratio));
          e.note = "registered; one motion from the motion prior";
        }
      } else {
        v.reason = reason;
        ++result.failures;
        spdlog::warn("view {} ('{}') failed to register: {}; continuing from the constant-velocity guess", k, v.id,
                     reason);
        e.information = Matrix6d::Identity();
        e.strength = 1e-3;  // a guess, not a measurement: the loop edges may move it freely
        e.note = "constant-velocity guess: " + reason;
      }
      result.edges.push_back(e);
      if (model) model->add(*current.frame.cloud, v.odometry);
    }
    v.pose = v.odometry;
    result.views.push_back(v);

    // keyframes: a view no keyframe is near
    bool near = false;
    for (const auto& kf : keyframes)
      if (angle_deg(result.views[kf.view].odometry, v.odometry) < o.keyframe_angle_deg &&
          translation_error_m(result.views[kf.view].odometry, v.odometry) < o.keyframe_distance_m) {
        near = true;
        break;
      }
    if (!near) {
      const auto tl = Clock::now();
      const double cl = cpu_now();
      Keyframe kf;
      kf.view = k;
      kf.prepared = current;
      if (!describe_keyframes && !coarse_odometry) kf.prepared.descriptors = {};
      kf.frustum = frustum_of(*current.frame.cloud);
      describe(kf);
      result.views[k].keyframe = true;
      if (o.loop_closure) {
        std::vector<std::pair<size_t, double>> cand;  // keyframe position, overlap
        for (size_t i = 0; i < keyframes.size(); ++i) {
          if (k - keyframes[i].view < o.loop_min_separation) continue;
          const double ov = overlap(keyframes[i], result.views[keyframes[i].view].odometry, kf.frustum, v.odometry);
          if (ov >= o.loop_min_overlap) cand.emplace_back(i, ov);
        }
        // the oldest first: they carry the most drift
        if (cand.size() > o.loop_max_candidates) cand.resize(o.loop_max_candidates);
        for (const auto& [i, ov] : cand) {
          LoopCandidate c = verify_loop(keyframes[i], kf.prepared, k);
          c.overlap = ov;
          result.loop_candidates.push_back(c);
        }
      }
      keyframes.push_back(std::move(kf));
      result.views[k].loop_seconds = seconds_since(tl);
      result.views[k].loop_cpu_seconds = cpu_now() - cl;
    }
    previous = std::move(current);
    scope.reset();
    incoming = ahead ? next.get() : fetch(k + 1);
    result.views[k].seconds = seconds_since(mark);
    mark = Clock::now();
    const double c = cpu_now();
    result.views[k].cpu_seconds = c - cpu_mark;
    cpu_mark = c;
    if (o.progress) {
      const auto& w = result.views[k];
      o.progress(k, w.registered ? "fitness " + std::to_string(w.fitness) : "FAILED: " + w.reason);
    }
  }
  if (result.views.size() < 2)
    throw InputError("the sequence has " + std::to_string(result.views.size()) +
                         " frame" + (result.views.size() == 1 ? "" : "s") + ": reconstruction needs at least 2",
                     "give a source with two or more frames");

  const size_t last = result.views.size() - 1;
  // a 360-degree pan ends where it began: the first view is a candidate for the last
  // one whatever the (drifted) pose estimates say, and verification decides
  if (o.loop_closure && !keyframes.empty() && last >= o.loop_min_separation) {
    bool have = false;
    for (const auto& e : result.edges)
      if (e.kind == EdgeKind::Loop && e.target == 0 && e.source == last) have = true;
    for (const auto& c : result.loop_candidates)
      if (c.target == 0 && c.source == last) have = true;
    if (!have) {
      const auto tl = Clock::now();
      const double cl = cpu_now();
      PreparedFrame current = previous;
      if (describe_keyframes && !coarse_odometry && !result.views[last].keyframe)
        current = pipeline.features(previous.frame, result.resolution, result.coarse_resolution);
      else if (result.views[last].keyframe)
        current = keyframes.back().prepared;
      LoopCandidate c = verify_loop(keyframes.front(), current, last);
      c.overlap = overlap(keyframes.front(), result.views[0].odometry, frustum_of(*current.frame.cloud),
                          result.views[last].odometry);
      result.loop_candidates.push_back(c);
      result.views[last].loop_seconds += seconds_since(tl);
      result.views[last].seconds += seconds_since(tl);
      result.views[last].cpu_seconds += cpu_now() - cl;
      result.views[last].loop_cpu_seconds += cpu_now() - cl;
    }
  }
  previous = {};

  size_t loops = 0;
  for (const auto& e : result.edges) loops += e.kind == EdgeKind::Loop;
  if (o.loop_closure && loops > 0) {
    std::vector<Eigen::Isometry3d> poses;
    for (const auto& v : result.views) poses.push_back(v.odometry);
    PoseGraphOptions go = o.graph;
    go.sigma_m = sigma;
    result.graph = optimise_pose_graph(poses, result.edges, go);
    for (size_t i = 0; i < poses.size(); ++i) result.views[i].pose = poses[i];
  }

  // each keyframe is released once merged: the peak holds the keyframes or the
  // model, not both
  VoxelModel merged(o.model_voxel_m);
  result.keyframes = keyframes.size();
  for (auto& kf : keyframes) {
    merged.add(*kf.prepared.frame.cloud, result.views[kf.view].pose);
    kf.prepared = {};
  }
  keyframes.clear();
  result.model = merged.cloud();

  size_t with_truth = 0;
  for (const auto& v : result.views) with_truth += v.truth.has_value();
  if (with_truth == result.views.size()) {
    std::vector<Eigen::Isometry3d> odo, est, gt;
    for (const auto& v : result.views) {
      odo.push_back(v.odometry);
      est.push_back(v.pose);
      gt.push_back(*v.truth);
    }
    result.odometry_metrics = trajectory_metrics(odo, gt);
    result.metrics = trajectory_metrics(est, gt);
  } else if (with_truth > 0) {
    spdlog::warn("{} of {} frames have a ground-truth pose: trajectory metrics need all of them", with_truth,
                 result.views.size());
  }
  result.seconds = seconds_since(t_start);
  return result;
}

}  // namespace reglab
