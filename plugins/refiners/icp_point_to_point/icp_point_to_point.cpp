// Point-to-point ICP (Besl & McKay 1992) as PCL's IterativeClosestPoint with
// TransformationEstimationSVD (Umeyama/Arun closed form): each iteration pairs
// every source point with its nearest target point within
// max_correspondence_distance and moves the source by the rigid transform that
// minimises the sum of squared pair distances.
//
// The RMSE of every iteration comes from PCL's visualisation callback, which
// hands over each iteration's correspondence indices: the RMSE is that of those
// pairs as they were found (before the iteration's update), the same quantity
// PCL's convergence criteria compare and icp_point_to_plane records.
#include <pcl/registration/icp.h>
#include <pcl/registration/transformation_estimation_svd.h>

#include <cmath>
#include <functional>

#include "reglab/metrics.hpp"
#include "reglab/plugin.hpp"
#include "reglab/support/support.hpp"

namespace {

using P = pcl::PointXYZ;
using XyzCloud = pcl::PointCloud<P>;
using Criteria = pcl::registration::DefaultConvergenceCriteria<double>;

XyzCloud::Ptr xyz_of(const reglab::Cloud& c) {
  auto out = std::make_shared<XyzCloud>();
  out->reserve(c.size());
  for (const auto& p : c) out->push_back(P(p.x, p.y, p.z));
  out->width = static_cast<uint32_t>(out->size());
  out->height = 1;
  out->is_dense = true;
  return out;
}

std::string state_text(Criteria::ConvergenceState s) {
  switch (s) {
    case Criteria::CONVERGENCE_CRITERIA_NOT_CONVERGED: return "not converged";
    case Criteria::CONVERGENCE_CRITERIA_ITERATIONS: return "reached max_iterations";
    case Criteria::CONVERGENCE_CRITERIA_TRANSFORM: return "transformation step below transformation_epsilon";
    case Criteria::CONVERGENCE_CRITERIA_ABS_MSE: return "absolute MSE change below 1e-12";
    case Criteria::CONVERGENCE_CRITERIA_REL_MSE: return "relative MSE change below euclidean_fitness_epsilon";
    case Criteria::CONVERGENCE_CRITERIA_NO_CORRESPONDENCES: return "no correspondences";
    case Criteria::CONVERGENCE_CRITERIA_FAILURE_AFTER_MAX_ITERATIONS: return "failure after max iterations";
  }
  return "unknown";
}

class IcpPointToPoint : public reglab::Refiner {
 public:
  explicit IcpPointToPoint(const reglab::Params& p) : p_(p) {}

  reglab::RefineResult refine(const reglab::Frame& source, const reglab::Frame& target,
                              const Eigen::Isometry3d& T_init) const override {
    reglab::support::require_points(source, 1, "icp_point_to_point");
    reglab::support::require_points(target, 1, "icp_point_to_point");
    reglab::RefineResult r;
    r.T_target_source = T_init;
    const double max_d = reglab::support::length_m(p_, "max_correspondence_distance", source, "icp_point_to_point");
    const auto src_full = reglab::remove_non_finite(*source.cloud);
    const auto tgt_full = reglab::remove_non_finite(*target.cloud);
    if (src_full->size() < 3 || tgt_full->size() < 3) {
      r.reason = "fewer than 3 finite points (source " + std::to_string(src_full->size()) + ", target " +
                 std::to_string(tgt_full->size()) + ")";
      return r;
    }
    const auto src = xyz_of(*src_full);
    const auto tgt = xyz_of(*tgt_full);

    pcl::IterativeClosestPoint<P, P, double> icp;
    icp.setTransformationEstimation(
        std::make_shared<pcl::registration::TransformationEstimationSVD<P, P, double>>());
    icp.setInputSource(src);
    icp.setInputTarget(tgt);
    icp.setMaxCorrespondenceDistance(max_d);
    icp.setMaximumIterations(static_cast<int>(p_.integer("max_iterations")));
    icp.setTransformationEpsilon(p_.real("transformation_epsilon"));
    icp.setEuclideanFitnessEpsilon(p_.real("euclidean_fitness_epsilon"));
    icp.setUseReciprocalCorrespondences(p_.boolean("use_reciprocal_correspondences"));

    // The callback receives the source after each iteration's update; the pairs
    // were found on the source as it was before, which is the previous call's cloud
    // (or the initial guess applied, for the first iteration).
    XyzCloud before;
    pcl::transformPointCloud(*src, before, T_init.matrix());
    std::vector<double>& rmse = r.rmse_per_iteration;
    std::function<void(const XyzCloud&, const pcl::Indices&, const XyzCloud&, const pcl::Indices&)> callback =
        [&](const XyzCloud& moved, const pcl::Indices& si, const XyzCloud& t, const pcl::Indices& ti) {
          if (si.empty()) return;  // the call made at registration, or an iteration without pairs
          double sum = 0;
          for (size_t k = 0; k < si.size() && k < ti.size(); ++k)
            sum += (before[static_cast<size_t>(si[k])].getVector3fMap() - t[static_cast<size_t>(ti[k])].getVector3fMap())
                       .cast<double>()
                       .squaredNorm();
          rmse.push_back(std::sqrt(sum / static_cast<double>(si.size())));
          before = moved;
        };
    icp.registerVisualizationCallback(callback);

    XyzCloud aligned;
    icp.align(aligned, T_init.matrix());
    const Eigen::Matrix4d M = icp.getFinalTransformation();
    r.iterations = static_cast<int>(rmse.size());
    const auto state = icp.getConvergeCriteria()->getConvergenceState();
    if (!M.allFinite()) {
      r.T_target_source = T_init;
      r.reason = "the SVD estimate is not finite (degenerate correspondences)";
      return r;
    }
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    // Re-orthonormalise: the product of many SVD steps drifts slightly in floating point.
    const Eigen::JacobiSVD<Eigen::Matrix3d> svd(M.topLeftCorner<3, 3>(), Eigen::ComputeFullU | Eigen::ComputeFullV);
    Eigen::Matrix3d R = svd.matrixU() * svd.matrixV().transpose();
    if (R.determinant() < 0) {
      r.reason = "the estimate is a reflection (degenerate correspondences)";
      return r;
    }
    T.linear() = R;
    T.translation() = M.topRightCorner<3, 1>();
    r.T_target_source = T;
    r.converged = icp.hasConverged();
    if (!r.converged) {
      if (state == Criteria::CONVERGENCE_CRITERIA_NO_CORRESPONDENCES)
        r.reason = "fewer than 3 correspondences within max_correspondence_distance " + std::to_string(max_d) +
                   " m at iteration " + std::to_string(r.iterations);
      else
        r.reason = "PCL's convergence criteria were not met: " + state_text(state);
    }
    const reglab::Fit fit = reglab::evaluate_fit(*src_full, *tgt_full, T, max_d);
    r.fitness = fit.fitness;
    r.inlier_rmse = fit.inlier_rmse;
    return r;
  }

 private:
  reglab::Params p_;
};

}  // namespace

REGLAB_PLUGIN(IcpPointToPoint, "icp_point_to_point", "1.0.0",
              "Point-to-point ICP, SVD estimate (Besl & McKay 1992; PCL IterativeClosestPoint)",
              {reglab::p_length("max_correspondence_distance", "3res", 1e-5, 100.0,
                                "pairs farther apart are ignored (PCL's default is unbounded)"),
               reglab::p_int("max_iterations", 50, 1, 100000, "iteration limit"),
               reglab::p_double("transformation_epsilon", 1e-10, 0.0, 1.0,
                                "stop when the squared translation step (m^2) is below this and the rotation step's "
                                "cosine above 1 - this (PCL's default 0 disables it)"),
               reglab::p_double("euclidean_fitness_epsilon", 1e-6, 0.0, 1.0,
                                "stop when the correspondences' MSE changes by less than this fraction (PCL: disabled)"),
               reglab::p_bool("use_reciprocal_correspondences", false,
                              "keep a pair only when each point is the other's nearest neighbour")})
