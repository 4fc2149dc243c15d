// Trajectory metrics of DESIGN 6: cumulative error per view, ATE and RPE as the
// TUM RGB-D benchmark defines them (Sturm et al. 2012), after aligning the
// estimate on the first ground-truth pose.
#include <spdlog/spdlog.h>

#include <cmath>

#include "reglab/errors.hpp"
#include "reglab/metrics.hpp"
#include "reglab/engine/sequence/result.hpp"
#include "reglab/engine/sequence/trajectory_metrics.hpp"

namespace reglab {

namespace {
double rms(const std::vector<double>& v) {
  if (v.empty()) return 0;
  double s = 0;
  for (double x : v) s += x * x;
  return std::sqrt(s / static_cast<double>(v.size()));
}
double mean(const std::vector<double>& v) {
  if (v.empty()) return 0;
  double s = 0;
  for (double x : v) s += x;
  return s / static_cast<double>(v.size());
}
}  // namespace

TrajectoryMetrics trajectory_metrics(const std::vector<Eigen::Isometry3d>& est, const std::vector<Eigen::Isometry3d>& gt,
                                     int rpe_delta) {
  if (est.empty() || est.size() != gt.size())
    throw InputError("trajectory metrics need one ground-truth pose per estimated pose (" + std::to_string(est.size()) +
                         " estimated, " + std::to_string(gt.size()) + " ground truth)",
                     "give a ground-truth pose for every frame");
  if (rpe_delta < 1) throw InputError("the RPE frame distance must be at least 1", "pass rpe_delta >= 1");
  TrajectoryMetrics m;
  m.rpe_delta = rpe_delta;
  const Eigen::Isometry3d align = gt.front() * est.front().inverse();
  for (size_t k = 0; k < est.size(); ++k) {
    const Eigen::Isometry3d e = align * est[k];
    m.cumulative_error_m.push_back(translation_error_m(e, gt[k]));
    m.rotation_error_deg.push_back(rotation_error_deg(e, gt[k]));
  }
  m.ate_rmse_m = rms(m.cumulative_error_m);
  m.ate_mean_m = mean(m.cumulative_error_m);
  for (double e : m.cumulative_error_m) m.ate_max_m = std::max(m.ate_max_m, e);
  m.final_drift_m = m.cumulative_error_m.back();
  m.final_rotation_drift_deg = m.rotation_error_deg.back();
  // RPE: E_i = (Q_i^-1 Q_{i+d})^-1 (P_i^-1 P_{i+d}); independent of the alignment
  std::vector<double> rt, rr;
  for (size_t i = 0; i + static_cast<size_t>(rpe_delta) < est.size(); ++i) {
    const size_t j = i + static_cast<size_t>(rpe_delta);
    const Eigen::Isometry3d rel_gt = gt[i].inverse() * gt[j];
    const Eigen::Isometry3d rel_est = est[i].inverse() * est[j];
    rt.push_back(translation_error_m(rel_est, rel_gt));
    rr.push_back(rotation_error_deg(rel_est, rel_gt));
  }
  m.rpe_translation_rmse_m = rms(rt);
  m.rpe_translation_mean_m = mean(rt);
  m.rpe_rotation_rmse_deg = rms(rr);
  m.rpe_rotation_mean_deg = mean(rr);
  return m;
}

SequenceMetrics sequence_metrics(const std::vector<ViewRecord>& views) {
  SequenceMetrics m;
  size_t with_truth = 0;
  for (const auto& v : views) with_truth += v.truth.has_value();
  if (with_truth == views.size()) {
    std::vector<Eigen::Isometry3d> odo, est, gt;
    for (const auto& v : views) {
      odo.push_back(v.odometry);
      est.push_back(v.pose);
      gt.push_back(*v.truth);
    }
    m.odometry = trajectory_metrics(odo, gt);
    m.poses = trajectory_metrics(est, gt);
  } else if (with_truth > 0) {
    spdlog::warn("{} of {} frames have a ground-truth pose: trajectory metrics need all of them", with_truth,
                 views.size());
  }
  return m;
}

}  // namespace reglab
