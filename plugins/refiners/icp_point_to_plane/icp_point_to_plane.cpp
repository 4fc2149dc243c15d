// Point-to-plane ICP (Chen & Medioni 1992; as PCL IterativeClosestPointWithNormals
// with the linear least-squares estimation of Low 2004): each iteration pairs every
// source point with its nearest target point within max_correspondence_distance and
// minimises the sum of squared distances to the target tangent planes.
//
// Written here rather than wrapping PCL's class to record the RMSE of every
// iteration and to search correspondences in parallel.
#include <Eigen/Cholesky>
#include <cmath>
#include <omp.h>

#include "reglab/metrics.hpp"
#include "reglab/nearest.hpp"
#include "reglab/plugin.hpp"
#include "reglab/support/support.hpp"

namespace {

class IcpPointToPlane : public reglab::Refiner {
 public:
  explicit IcpPointToPlane(const reglab::Params& p) : p_(p) {}

  reglab::RefineResult refine(const reglab::Frame& source, const reglab::Frame& target,
                              const Eigen::Isometry3d& T_init) const override {
    reglab::support::require_points(source, 1, "icp_point_to_plane");
    reglab::support::require_points(target, 1, "icp_point_to_plane");
    reglab::RefineResult r;
    r.T_target_source = T_init;
    const double max_d = reglab::support::length_m(p_, "max_correspondence_distance", source, "icp_point_to_plane");
    const float max_d2 = static_cast<float>(max_d * max_d);
    const int nthreads = reglab::support::threads(p_.integer("threads"));

    const auto tgt = reglab::support::surface_with_normals(target, "icp_point_to_plane");
    const auto src = reglab::remove_non_finite(*source.cloud);
    if (tgt->size() < 3 || src->size() < 3) {
      r.reason = "fewer than 3 usable points (target points need finite normals)";
      return r;
    }
    const reglab::NearestNeighbours tree(*tgt);

    const long max_iter = p_.integer("max_iterations");
    const double t_eps = p_.real("transformation_epsilon");
    const double rel_eps = p_.real("relative_rmse");
    Eigen::Isometry3d T = T_init;
    double prev_rmse = -1;
    bool criteria = false;
    const long n = static_cast<long>(src->size());
    std::vector<Eigen::Vector3f> moved(src->size());
    std::vector<int> nn;
    std::vector<float> nn_d2;
    for (long it = 0; it < max_iter; ++it) {
      const Eigen::Matrix3d R = T.linear();
      const Eigen::Vector3d t = T.translation();
      Eigen::Matrix<double, 6, 6> JtJ = Eigen::Matrix<double, 6, 6>::Zero();
      Eigen::Matrix<double, 6, 1> Jtr = Eigen::Matrix<double, 6, 1>::Zero();
      double sum_d2 = 0;
      long pairs = 0;
      // all correspondences in one parallel batch, then the normal equations
#pragma omp parallel for num_threads(nthreads) schedule(static)
      for (long i = 0; i < n; ++i)
        moved[static_cast<size_t>(i)] = (R * (*src)[static_cast<size_t>(i)].getVector3fMap().cast<double>() + t).cast<float>();
      tree.nearest(moved, nn, nn_d2, nthreads, static_cast<float>(max_d));
      struct Partial {
        Eigen::Matrix<double, 6, 6> A = Eigen::Matrix<double, 6, 6>::Zero();
        Eigen::Matrix<double, 6, 1> b = Eigen::Matrix<double, 6, 1>::Zero();
        double s = 0;
        long m = 0;
      };
      std::vector<Partial> partial(static_cast<size_t>(nthreads));
#pragma omp parallel num_threads(nthreads)
      {
        Eigen::Matrix<double, 6, 6> A = Eigen::Matrix<double, 6, 6>::Zero();
        Eigen::Matrix<double, 6, 1> b = Eigen::Matrix<double, 6, 1>::Zero();
        double s = 0;
        long m = 0;
#pragma omp for schedule(static) nowait
        for (long i = 0; i < n; ++i) {
          const auto k = static_cast<size_t>(i);
          if (nn[k] < 0 || nn_d2[k] > max_d2) continue;
          const auto& q = (*tgt)[static_cast<size_t>(nn[k])];
          const Eigen::Vector3d p = moved[k].cast<double>();
          const Eigen::Vector3d qn = q.getNormalVector3fMap().cast<double>();
          const double res = (p - q.getVector3fMap().cast<double>()).dot(qn);
          Eigen::Matrix<double, 6, 1> J;
          J << p.cross(qn), qn;
          A.noalias() += J * J.transpose();
          b.noalias() += J * res;
          s += nn_d2[k];
          ++m;
        }
        // summed in thread order below, not in arrival order: reproducible results
        Partial& mine = partial[static_cast<size_t>(omp_get_thread_num())];
        mine.A = A, mine.b = b, mine.s = s, mine.m = m;
      }
      for (const auto& p : partial) JtJ += p.A, Jtr += p.b, sum_d2 += p.s, pairs += p.m;
      if (pairs < 6) {
        r.reason = "only " + std::to_string(pairs) + " correspondences within max_correspondence_distance " +
                   std::to_string(max_d) + " m at iteration " + std::to_string(it);
        r.T_target_source = T;
        r.iterations = static_cast<int>(it);
        return r;
      }
      const double rmse = std::sqrt(sum_d2 / static_cast<double>(pairs));
      r.rmse_per_iteration.push_back(rmse);
      Eigen::LDLT<Eigen::Matrix<double, 6, 6>> ldlt(JtJ);
      const Eigen::Matrix<double, 6, 1> x = ldlt.solve(-Jtr);
      if (ldlt.info() != Eigen::Success || !x.allFinite()) {
        r.reason = "degenerate geometry: the point-to-plane system is singular";
        r.T_target_source = T;
        r.iterations = static_cast<int>(it);
        return r;
      }
      const Eigen::Vector3d w = x.head<3>();
      Eigen::Isometry3d dT = Eigen::Isometry3d::Identity();
      if (w.norm() > 0) dT.linear() = Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix();
      dT.translation() = x.tail<3>();
      T = dT * T;
      r.iterations = static_cast<int>(it + 1);
      const double rot_change = w.norm();
      const bool small_step = x.tail<3>().squaredNorm() < t_eps && rot_change * rot_change < t_eps;
      const bool flat = prev_rmse >= 0 && std::abs(prev_rmse - rmse) <= rel_eps * prev_rmse;
      prev_rmse = rmse;
      if (small_step || flat) {
        criteria = true;
        break;
      }
    }
    r.T_target_source = T;
    const reglab::Fit fit = reglab::evaluate_fit(*src, *tgt, T, max_d);
    r.fitness = fit.fitness;
    r.inlier_rmse = fit.inlier_rmse;
    // As PCL: reaching max_iterations counts as converged unless fail_after_max_iterations.
    r.converged = criteria || !p_.boolean("fail_after_max_iterations");
    if (!r.converged) r.reason = "reached max_iterations without meeting the convergence criteria";
    return r;
  }

 private:
  reglab::Params p_;
};

}  // namespace

REGLAB_PLUGIN(IcpPointToPlane, "icp_point_to_plane", "1.0.0",
              "Point-to-plane ICP, linearised least squares (Chen & Medioni 1992, Low 2004)",
              {reglab::p_length("max_correspondence_distance", "3res", 1e-5, 100.0,
                                "pairs farther apart are ignored (PCL's default is unbounded)"),
               reglab::p_int("max_iterations", 50, 1, 100000, "iteration limit"),
               reglab::p_double("transformation_epsilon", 1e-10, 0.0, 1.0,
                                "stop when the squared translation step (m^2) and squared rotation step (rad^2) are below this"),
               reglab::p_double("relative_rmse", 1e-6, 0.0, 1.0, "stop when the RMSE changes by less than this fraction"),
               reglab::p_bool("fail_after_max_iterations", false, "report not converged when max_iterations is reached"),
               reglab::p_int("threads", 0, 0, 1024, "OpenMP threads (0 = this run's share of the thread budget)")})
