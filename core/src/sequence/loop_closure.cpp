// Loop closure (reglab/engine/sequence/loop_closure.hpp).
#include "reglab/engine/sequence/loop_closure.hpp"

#include <spdlog/spdlog.h>

#include "reglab/metrics.hpp"
#include "reglab/engine/sequence/pipelines.hpp"

namespace reglab {

std::vector<std::pair<size_t, double>> loop_candidates(const KeyframeSet& keyframes, size_t view, const Frustum& frustum,
                                                       const Eigen::Isometry3d& T_world_view, const SequenceOptions& o) {
  std::vector<std::pair<size_t, double>> out;  // keyframe position, overlap
  const auto& all = keyframes.all();
  for (size_t i = 0; i < all.size(); ++i) {
    if (view - all[i].view < o.loop_min_separation) continue;
    const double ov = overlap(*all[i].prepared.frame.cloud, all[i].odometry, frustum, T_world_view);
    if (ov >= o.loop_min_overlap) out.emplace_back(i, ov);
  }
  // the oldest first: they carry the most drift
  if (out.size() > o.loop_max_candidates) out.resize(o.loop_max_candidates);
  return out;
}

bool loop_passes(const PairResult& x, const Eigen::Isometry3d& predicted, const SequenceOptions& o, double resolution,
                 std::string& why) {
  const double rot = rotation_error_deg(x.T_target_source, predicted);
  const double tr = translation_error_m(x.T_target_source, predicted);
  if (!x.converged) why = "registration failed: " + x.reason;
  else if (x.fitness < o.loop_min_fitness) why = "fitness " + std::to_string(x.fitness) + " < " + std::to_string(o.loop_min_fitness);
  else if (x.inlier_rmse > o.loop_max_rmse_res * resolution)
    why = "inlier RMSE " + std::to_string(x.inlier_rmse) + " m > " + std::to_string(o.loop_max_rmse_res * resolution) + " m";
  else if (rot > o.loop_max_rotation_deg) why = "disagrees with odometry by " + std::to_string(rot) + " deg";
  else if (tr > o.loop_max_translation_m) why = "disagrees with odometry by " + std::to_string(tr) + " m";
  else return true;
  return false;
}

LoopVerdict LoopVerifier::verify(const Keyframe& kf, const PreparedFrame& current, size_t view,
                                 const Eigen::Isometry3d& T_world_view, double overlap) const {
  LoopVerdict out;
  LoopCandidate& c = out.candidate;
  c.target = kf.view;
  c.source = view;
  c.overlap = overlap;
  const Eigen::Isometry3d predicted = kf.odometry.inverse() * T_world_view;
  std::optional<PairResult> r;
  if (pipelines_.has_coarse()) r = pipelines_.full().register_prepared(current, kf.prepared, predicted);
  std::string why;
  bool ok = r && loop_passes(*r, predicted, o_, resolution_, why);
  if (!ok && pipelines_.refine_only()) {  // the pose estimate is often close enough for the refiner alone
    std::string why2;
    PairResult r2 = pipelines_.refine_only()->register_prepared(current, kf.prepared, predicted);
    if (loop_passes(r2, predicted, o_, resolution_, why2)) {
      r = std::move(r2);
      ok = true;
    } else {
      if (!why.empty()) why += "; ";
      why += "refined from the estimate: " + why2;
    }
  }
  if (r) {
    c.fitness = r->fitness;
    c.free_space_violation = r->free_space_violation;
    c.inlier_rmse = r->inlier_rmse;
    c.rotation_vs_odometry_deg = rotation_error_deg(r->T_target_source, predicted);
    c.translation_vs_odometry_m = translation_error_m(r->T_target_source, predicted);
  }
  c.accepted = ok;
  c.reason = ok ? "accepted" : why;
  if (ok) {
    PoseGraphEdge e;
    e.target = kf.view;
    e.source = view;
    e.T_target_source = r->T_target_source;
    e.information = edge_information(*r, *current.frame.cloud, *kf.prepared.frame.cloud, r->T_target_source, max_corr_);
    e.kind = EdgeKind::Loop;
    e.robust = true;
    e.note = "fitness " + std::to_string(r->fitness) + ", rmse " + std::to_string(r->inlier_rmse);
    out.edge = e;
  }
  spdlog::info("loop {} -> {} (overlap {:.2f}): {}", view, kf.view, c.overlap, c.reason);
  return out;
}

bool needs_closing_candidate(const SequenceResult& result, size_t last) {
  for (const auto& e : result.edges)
    if (e.kind == EdgeKind::Loop && e.target == 0 && e.source == last) return false;
  for (const auto& c : result.loop_candidates)
    if (c.target == 0 && c.source == last) return false;
  return true;
}

}  // namespace reglab
