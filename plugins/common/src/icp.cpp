#include "reglab/support/icp.hpp"

#include "reglab/input_output.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <spdlog/spdlog.h>

#include <cmath>
#include <sstream>

#include "reglab/cloud.hpp"
#include "reglab/nearest.hpp"
#include "reglab/support/parallel.hpp"
#include "reglab/support/support.hpp"

namespace reglab::support {

namespace {

using Vec3 = Eigen::Vector3d;
using Vec6 = Eigen::Matrix<double, 6, 1>;
using Mat6 = Eigen::Matrix<double, 6, 6>;

class PointToPoint : public IcpEstimator {
 public:
  const char* name() const override { return "point-to-point"; }
  bool needs_target_normals() const override { return false; }
  long min_pairs() const override { return 3; }
  double residual(const Vec3& p, const Vec3& q, const Vec3&) const override { return (p - q).norm(); }
  // v: [0] sum w, [1..3] sum w p, [4..6] sum w q, [7..15] sum w p q^T (row-major)
  void add(const Vec3& p, const Vec3& q, const Vec3&, double w, IcpStatistics& s) const override {
    auto& v = s.v;
    v[0] += w;
    for (int i = 0; i < 3; ++i) {
      v[static_cast<size_t>(1 + i)] += w * p[i];
      v[static_cast<size_t>(4 + i)] += w * q[i];
      for (int j = 0; j < 3; ++j) v[static_cast<size_t>(7 + 3 * i + j)] += w * p[i] * q[j];
    }
  }
  bool solve(const IcpStatistics& s, Eigen::Isometry3d& increment) const override {
    const auto& v = s.v;
    const double W = v[0];
    if (!(W > 0)) return false;
    const Vec3 mp(v[1] / W, v[2] / W, v[3] / W), mq(v[4] / W, v[5] / W, v[6] / W);
    Eigen::Matrix3d C;  // cross-covariance sum w (p - mp)(q - mq)^T / W
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) C(i, j) = v[static_cast<size_t>(7 + 3 * i + j)] / W - mp[i] * mq[j];
    const Eigen::JacobiSVD<Eigen::Matrix3d> svd(C, Eigen::ComputeFullU | Eigen::ComputeFullV);
    Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
    if ((svd.matrixV() * svd.matrixU().transpose()).determinant() < 0) D(2, 2) = -1;  // no reflection
    const Eigen::Matrix3d R = svd.matrixV() * D * svd.matrixU().transpose();
    if (!R.allFinite()) return false;
    increment = Eigen::Isometry3d::Identity();
    increment.linear() = R;
    increment.translation() = mq - R * mp;
    return increment.matrix().allFinite();
  }
};

class PointToPlane : public IcpEstimator {
 public:
  const char* name() const override { return "point-to-plane"; }
  bool needs_target_normals() const override { return true; }
  long min_pairs() const override { return 6; }
  double residual(const Vec3& p, const Vec3& q, const Vec3& n) const override { return (p - q).dot(n); }
  // v: [0..35] sum w J J^T (row-major), [36..41] sum w J r, J = [p x n ; n]
  void add(const Vec3& p, const Vec3& q, const Vec3& n, double w, IcpStatistics& s) const override {
    Vec6 J;
    J << p.cross(n), n;
    const double r = (p - q).dot(n);
    auto& v = s.v;
    for (int i = 0; i < 6; ++i) {
      const double wj = w * J[i];
      for (int j = 0; j < 6; ++j) v[static_cast<size_t>(6 * i + j)] += wj * J[j];
      v[static_cast<size_t>(36 + i)] += wj * r;
    }
  }
  bool solve(const IcpStatistics& s, Eigen::Isometry3d& increment) const override {
    Mat6 A;
    Vec6 b;
    for (int i = 0; i < 6; ++i) {
      for (int j = 0; j < 6; ++j) A(i, j) = s.v[static_cast<size_t>(6 * i + j)];
      b[i] = s.v[static_cast<size_t>(36 + i)];
    }
    // Solved in the eigenbasis, leaving out directions the pairs do not constrain
    // at all (numerically zero eigenvalues): a flat target then slides nowhere
    // instead of jumping by a huge, noise-driven step. The degeneracy check after
    // the loop reports such geometry.
    const Eigen::SelfAdjointEigenSolver<Mat6> eig(A);
    if (eig.info() != Eigen::Success) return false;
    const Vec6 lambda = eig.eigenvalues();
    const double top = lambda.maxCoeff();
    if (!(top > 0)) return false;
    const Vec6 c = eig.eigenvectors().transpose() * (-b);
    Vec6 y = Vec6::Zero();
    for (int i = 0; i < 6; ++i)
      if (lambda[i] > 1e-12 * top) y[i] = c[i] / lambda[i];
    const Vec6 x = eig.eigenvectors() * y;
    if (!x.allFinite()) return false;
    const Vec3 w = x.head<3>();
    increment = Eigen::Isometry3d::Identity();
    if (w.norm() > 0) increment.linear() = Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix();
    increment.translation() = x.tail<3>();
    return true;
  }
};

// Per chunk of source points in one iteration.
struct IterationSums {
  IcpStatistics stats;
  double sum_d2 = 0;
  long pairs = 0;     // accepted pairs (their RMSE is the iteration's)
  long weighted = 0;  // pairs with a positive robust weight (the estimate's)
  IterationSums& operator+=(const IterationSums& o) {
    stats += o.stats;
    sum_d2 += o.sum_d2;
    pairs += o.pairs;
    weighted += o.weighted;
    return *this;
  }
};

RobustKernel kernel_of(const std::string& name) {
  if (name == "huber") return RobustKernel::Huber;
  if (name == "tukey") return RobustKernel::Tukey;
  return RobustKernel::None;
}

std::string number(double x) {
  std::ostringstream s;
  s.precision(3);
  s << x;
  return s.str();
}

Vec3 normal_of(const Point& q) { return q.getNormalVector3fMap().cast<double>(); }

}  // namespace

std::unique_ptr<IcpEstimator> point_to_point_estimator() { return std::make_unique<PointToPoint>(); }
std::unique_ptr<IcpEstimator> point_to_plane_estimator() { return std::make_unique<PointToPlane>(); }

double robust_weight(RobustKernel kernel, double residual, double scale) {
  const double a = std::abs(residual);
  switch (kernel) {
    case RobustKernel::None: return 1.0;
    case RobustKernel::Huber: return a <= scale ? 1.0 : scale / a;
    case RobustKernel::Tukey: {
      if (a >= scale) return 0.0;
      const double u = 1.0 - (a / scale) * (a / scale);
      return u * u;
    }
  }
  return 1.0;
}

Degeneracy degeneracy(const std::vector<Vec3>& q, const std::vector<Vec3>& n) {
  Degeneracy d;
  Vec3 c = Vec3::Zero();
  for (size_t i = 0; i < q.size(); ++i)
    if (n[i].allFinite()) c += q[i], ++d.pairs;
  if (d.pairs < 6) {
    d.weakest = "only " + std::to_string(d.pairs) + " pairs with a target normal";
    return d;
  }
  c /= static_cast<double>(d.pairs);
  double ss = 0;
  for (size_t i = 0; i < q.size(); ++i)
    if (n[i].allFinite()) ss += (q[i] - c).squaredNorm();
  const double L = std::sqrt(ss / static_cast<double>(d.pairs));
  if (!(L > 0)) {
    d.weakest = "all pairs at one point";
    return d;
  }
  Mat6 H = Mat6::Zero();
  for (size_t i = 0; i < q.size(); ++i) {
    if (!n[i].allFinite()) continue;
    const Vec3 nn = n[i].normalized();
    Vec6 j;
    j << ((q[i] - c) / L).cross(nn), nn;
    H.noalias() += j * j.transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Mat6> eig(H);
  const Vec6 lambda = eig.eigenvalues();
  d.ratio = lambda[5] > 0 ? std::max(0.0, lambda[0]) / lambda[5] : 0.0;
  const Vec6 e = eig.eigenvectors().col(0);
  d.weakest_motion = e;
  d.centroid = c;
  d.scale = L;
  const bool rotation = e.head<3>().squaredNorm() > e.tail<3>().squaredNorm();
  const Vec3 axis = (rotation ? e.head<3>() : e.tail<3>()).normalized();
  std::ostringstream s;
  s.precision(2);
  s << (rotation ? "rotation about (" : "translation along (") << axis.x() << ", " << axis.y() << ", " << axis.z()
    << ")";
  d.weakest = s.str();
  return d;
}

Vec6 weakest_twist(const Degeneracy& d) {
  if (!(d.scale > 0) || !(d.weakest_motion.squaredNorm() > 0)) return Vec6::Zero();
  // x = [L w; displacement of c] with displacement of c = w x c + t
  const Vec3 w = d.weakest_motion.head<3>() / d.scale;
  Vec6 twist;
  twist << w, d.weakest_motion.tail<3>() - w.cross(d.centroid);
  return twist.normalized();
}

double displacement_along_weakest(const Degeneracy& d, const Eigen::Isometry3d& from, const Eigen::Isometry3d& to) {
  const Eigen::Isometry3d delta = to * from.inverse();
  const Eigen::AngleAxisd aa(delta.linear());
  Vec6 x;
  x << d.scale * aa.angle() * aa.axis(), delta * d.centroid - d.centroid;
  return std::abs(d.weakest_motion.dot(x));
}

ParamTable icp_param_table() {
  return ParamTable{
      p_length("max_correspondence_distance", "3res", 1e-5, 100.0,
               "pairs farther apart are ignored (PCL's default is unbounded)"),
      p_int("max_iterations", 50, 1, 100000, "iteration limit"),
      p_double("transformation_epsilon", 1e-10, 0.0, 1.0,
               "stop when the step's squared translation (m^2) and squared rotation angle (rad^2) are both below this"),
      p_double("relative_rmse", 1e-6, 0.0, 1.0,
               "stop when the correspondences' RMSE changes by at most this fraction between iterations"),
      p_bool("fail_after_max_iterations", false, "report not converged when max_iterations is reached"),
      p_bool("use_reciprocal_correspondences", false,
             "keep a pair only when each point is the other's nearest neighbour"),
      p_angle("max_normal_angle", "0deg", 0.0, 180.0,
              "reject pairs whose normals are further apart than this (0 = off; needs normals on both sides)"),
      p_enum("robust_kernel", "none", {"none", "huber", "tukey"}, "weight of a pair by its residual"),
      p_length("kernel_scale", "1res", 1e-6, 10.0, "residual where huber starts to down-weight, where tukey cuts off"),
      p_double("min_fitness", 0.2, 0.0, 1.0,
               "below this fraction of source points with a target point within max_correspondence_distance the "
               "result is not converged"),
      p_double("degeneracy_threshold", 1e-2, 0.0, 1.0,
               "the result is not converged when the smallest / largest eigenvalue of the final pairs' "
               "point-to-plane normal equations is below this (0 = off), unless the probe below finds one minimum"),
      p_length("degeneracy_probe", "0", 0.0, 10.0,
               "below degeneracy_threshold, ICP restarts from the result moved this far either way along the least "
               "constrained motion; when both come back to within a third of it the result stands (0 = no probe; "
               "`reglab reconstruct` sets 1.5res: a wrong alignment can have a minimum of its own)"),
      p_int("threads", 0, 0, 1024, "OpenMP threads (0 = this run's share of the thread budget)")};
}

IcpOptions icp_options(const Params& p, const Frame& source, const std::string& plugin) {
  IcpOptions o;
  o.max_correspondence_distance = length_m(p, "max_correspondence_distance", source, plugin);
  o.criteria.max_iterations = p.integer("max_iterations");
  o.criteria.transformation_epsilon = p.real("transformation_epsilon");
  o.criteria.relative_rmse = p.real("relative_rmse");
  o.criteria.fail_after_max_iterations = p.boolean("fail_after_max_iterations");
  o.reciprocal = p.boolean("use_reciprocal_correspondences");
  o.max_normal_angle = p.angle("max_normal_angle");
  o.kernel = kernel_of(p.str("robust_kernel"));
  o.kernel_scale = length_m(p, "kernel_scale", source, plugin);
  o.min_fitness = p.real("min_fitness");
  o.degeneracy_threshold = p.real("degeneracy_threshold");
  o.degeneracy_probe = length_m(p, "degeneracy_probe", source, plugin);
  o.threads = threads(p.integer("threads"));
  return o;
}

RefineResult run_icp(const Frame& source, const Frame& target, const Eigen::Isometry3d& T_init,
                     const IcpEstimator& estimator, const IcpOptions& o, const std::string& plugin) {
  require_points(source, 1, plugin);
  require_points(target, 1, plugin);
  RefineResult r;
  r.T_target_source = T_init;
  const double max_d = o.max_correspondence_distance;
  const float max_d2 = static_cast<float>(max_d * max_d);
  const int nthreads = std::max(1, o.threads);
  const bool normal_test = o.max_normal_angle > 0;
  const double min_cos = std::cos(o.max_normal_angle);

  // Target: with normals when the estimator or the normal test needs them (only
  // points with finite normals then), otherwise every finite point; normals for
  // the degeneracy check come along when the frame has them, else are estimated.
  Cloud::Ptr tgt;
  if (estimator.needs_target_normals() || normal_test) {
    tgt = surface_with_normals(target, plugin);
  } else {
    tgt = remove_non_finite(*target.cloud);
    if (o.degeneracy_threshold > 0 && !has_normals(*tgt) && tgt->size() >= 3) {
      spdlog::debug("{}: target '{}' has no normals: estimating them (radius 3res) for the degeneracy check", plugin,
                    target.id);
      estimate_normals(*tgt, 3 * cloud_resolution(target), 0, nthreads);
    }
  }
  const Cloud::Ptr src = normal_test ? remove_non_finite(*with_normals(source, plugin)) : remove_non_finite(*source.cloud);
  const long need = estimator.min_pairs();
  if (static_cast<long>(tgt->size()) < need && estimator.needs_target_normals() &&
      static_cast<long>(count_finite(*target.cloud)) >= need) {
    r.reason = "degenerate geometry: only " + std::to_string(tgt->size()) + " of " +
               std::to_string(count_finite(*target.cloud)) +
               " target points have a finite normal (points on a line or scattered points have no tangent plane)";
    return r;
  }
  if (static_cast<long>(tgt->size()) < need || static_cast<long>(src->size()) < need) {
    r.reason = "fewer than " + std::to_string(need) + " usable points (source " + std::to_string(src->size()) +
               ", target " + std::to_string(tgt->size()) +
               (estimator.needs_target_normals() ? "; target points need finite normals)" : ")");
    return r;
  }
  const NearestNeighbours tree(*tgt);
  // The reference point (target centroid, summed in index order): statistics of
  // points near it keep their precision whatever the clouds' distance from the origin.
  Vec3 c = Vec3::Zero();
  for (const auto& q : *tgt) c += q.getVector3fMap().cast<double>();
  c /= static_cast<double>(tgt->size());
  const long n = static_cast<long>(src->size());

  Eigen::Isometry3d T = T_init;
  std::vector<Eigen::Vector3f> moved(src->size());
  std::vector<int> nn, back;
  std::vector<float> nn_d2, back_d2;
  std::vector<Eigen::Vector3f> matched;
  // Pairs of the estimate T: moves the source, finds and rejects the pairs.
  auto pair_up = [&](const Eigen::Isometry3d& E) {
    const Eigen::Matrix3d R = E.linear();
    const Vec3 t = E.translation();
#pragma omp parallel for num_threads(nthreads) schedule(static)
    for (long i = 0; i < n; ++i)
      moved[static_cast<size_t>(i)] = (R * (*src)[static_cast<size_t>(i)].getVector3fMap().cast<double>() + t).cast<float>();
    // bounded: far-off points (partial overlap) cost as little as the rest
    tree.nearest(moved, nn, nn_d2, nthreads, static_cast<float>(max_d));
    for (long i = 0; i < n; ++i)
      if (nn[static_cast<size_t>(i)] >= 0 && nn_d2[static_cast<size_t>(i)] > max_d2) nn[static_cast<size_t>(i)] = -1;
    if (o.reciprocal) {
      const NearestNeighbours source_tree(moved);
      std::vector<long> paired;
      matched.clear();
      for (long i = 0; i < n; ++i)
        if (nn[static_cast<size_t>(i)] >= 0) {
          paired.push_back(i);
          matched.push_back((*tgt)[static_cast<size_t>(nn[static_cast<size_t>(i)])].getVector3fMap());
        }
      source_tree.nearest(matched, back, back_d2, nthreads);
      for (size_t m = 0; m < paired.size(); ++m)
        if (back[m] != paired[m]) nn[static_cast<size_t>(paired[m])] = -1;
    }
    if (normal_test) {
#pragma omp parallel for num_threads(nthreads) schedule(static)
      for (long i = 0; i < n; ++i) {
        const auto k = static_cast<size_t>(i);
        if (nn[k] < 0) continue;
        const Vec3 ns = R * normal_of((*src)[k]);
        const Vec3 nt = normal_of((*tgt)[static_cast<size_t>(nn[k])]);
        if (!(ns.dot(nt) >= min_cos * ns.norm() * nt.norm())) nn[k] = -1;
      }
    }
  };

  bool criteria = false;
  double prev_rmse = -1;
  for (long it = 0; it < o.criteria.max_iterations; ++it) {
    pair_up(T);
    const IterationSums sums = chunked_reduce<IterationSums>(n, nthreads, [&](long b, long e, IterationSums& acc) {
      for (long i = b; i < e; ++i) {
        const auto k = static_cast<size_t>(i);
        if (nn[k] < 0) continue;
        const Point& q = (*tgt)[static_cast<size_t>(nn[k])];
        const Vec3 p = moved[k].cast<double>() - c;
        const Vec3 qq = q.getVector3fMap().cast<double>() - c;
        const Vec3 qn = normal_of(q);
        acc.sum_d2 += nn_d2[k];
        ++acc.pairs;
        const double w = robust_weight(o.kernel, estimator.residual(p, qq, qn), o.kernel_scale);
        if (!(w > 0)) continue;
        estimator.add(p, qq, qn, w, acc.stats);
        ++acc.weighted;
      }
    });
    if (sums.weighted < need) {
      r.reason = "only " + std::to_string(sums.weighted) + " correspondences within max_correspondence_distance " +
                 fmt_length_m(max_d) + " at iteration " + std::to_string(it) + " (" + estimator.name() + " needs " +
                 std::to_string(need) + ")";
      r.T_target_source = T;
      r.iterations = static_cast<int>(it);
      return r;
    }
    const double rmse = std::sqrt(sums.sum_d2 / static_cast<double>(sums.pairs));
    r.rmse_per_iteration.push_back(rmse);
    Eigen::Isometry3d step;
    if (!estimator.solve(sums.stats, step)) {
      r.reason = std::string("degenerate geometry: the ") + estimator.name() + " estimate is undetermined at iteration " +
                 std::to_string(it);
      r.T_target_source = T;
      r.iterations = static_cast<int>(it);
      return r;
    }
    // The step is about the reference point c: back to target coordinates.
    Eigen::Isometry3d dT = step;
    dT.translation() = step.translation() + c - step.linear() * c;
    T = dT * T;
    r.iterations = static_cast<int>(it + 1);
    const double angle = Eigen::AngleAxisd(step.linear()).angle();
    spdlog::trace("{}: iteration {}: {} pairs, rmse {:.6f} m, step {:.3g} m / {:.3g} rad", plugin, it, sums.pairs, rmse,
                  step.translation().norm(), angle);
    const bool small_step = step.translation().squaredNorm() < o.criteria.transformation_epsilon &&
                            angle * angle < o.criteria.transformation_epsilon;
    const bool flat = prev_rmse >= 0 && std::abs(prev_rmse - rmse) <= o.criteria.relative_rmse * prev_rmse;
    prev_rmse = rmse;
    if (small_step || flat) {
      criteria = true;
      break;
    }
  }
  // Many products of rotations drift from orthonormal in the last bits.
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(T.linear(), Eigen::ComputeFullU | Eigen::ComputeFullV);
  T.linear() = svd.matrixU() * svd.matrixV().transpose();
  r.T_target_source = T;

  // The final pairs, at the final estimate, by distance alone (Open3D's
  // evaluate_registration and get_information_matrix_from_point_clouds).
  {
    const Eigen::Matrix3d R = T.linear();
    const Vec3 t = T.translation();
#pragma omp parallel for num_threads(nthreads) schedule(static)
    for (long i = 0; i < n; ++i)
      moved[static_cast<size_t>(i)] = (R * (*src)[static_cast<size_t>(i)].getVector3fMap().cast<double>() + t).cast<float>();
    // bounded: far-off points (partial overlap) cost as little as the rest
    tree.nearest(moved, nn, nn_d2, nthreads, static_cast<float>(max_d));
  }
  std::vector<Vec3> fq, fn;
  double sum_d2 = 0;
  for (long i = 0; i < n; ++i) {
    const auto k = static_cast<size_t>(i);
    if (nn[k] < 0 || nn_d2[k] > max_d2) continue;
    const Point& q = (*tgt)[static_cast<size_t>(nn[k])];
    fq.push_back(q.getVector3fMap().cast<double>());
    fn.push_back(normal_of(q));
    sum_d2 += nn_d2[k];
  }
  r.correspondences = fq.size();
  r.fitness = static_cast<double>(fq.size()) / static_cast<double>(n);
  r.inlier_rmse = fq.empty() ? 0 : std::sqrt(sum_d2 / static_cast<double>(fq.size()));
  for (const Vec3& q : fq) {
    Eigen::Matrix<double, 3, 6> G;
    G << 0, q.z(), -q.y(), 1, 0, 0,  //
        -q.z(), 0, q.x(), 0, 1, 0,   //
        q.y(), -q.x(), 0, 0, 0, 1;
    r.information.noalias() += G.transpose() * G;
  }

  r.converged = criteria || !o.criteria.fail_after_max_iterations;
  if (!r.converged) {
    r.reason = "reached max_iterations (" + std::to_string(o.criteria.max_iterations) +
               ") without meeting the convergence criteria";
    return r;
  }
  auto check_fitness = [&] {
    if (r.fitness < o.min_fitness) {
      r.converged = false;
      r.reason = "fitness " + number(r.fitness) + " is below min_fitness " + number(o.min_fitness) +
                 ": few source points land near the target (a wrong start, or too little overlap)";
    }
  };
  if (o.degeneracy_threshold > 0) {
    bool probed = false;
    const Degeneracy d = degeneracy(fq, fn);
    spdlog::debug("{}: degeneracy ratio {} over {} pairs (weakest: {})", plugin, d.ratio, d.pairs, d.weakest);
    r.degeneracy_ratio = d.ratio;
    if (d.ratio < o.degeneracy_threshold && o.degeneracy_probe > 0 && d.scale > 0) {
      // A low ratio says the cost is flat along one motion compared with the others,
      // not that it has no minimum there: restart from either side of the result and
      // see whether the pairs pull ICP back (a wall with a door frame, a floor with
      // furniture), or leave it where it starts (a bare corridor: then the result is
      // the initial estimate's along that motion, and not the data's).
      IcpOptions probe = o;
      probe.degeneracy_threshold = 0;
      probe.degeneracy_probe = 0;
      double worst = 0;
      bool back = true;
      for (const double sign : {1.0, -1.0}) {
        const Vec6 x = sign * o.degeneracy_probe * d.weakest_motion;  // [L w; displacement of c]
        const Vec3 w = x.head<3>() / d.scale;
        Eigen::Isometry3d step = Eigen::Isometry3d::Identity();
        if (w.norm() > 0) step.linear() = Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix();
        step.translation() = d.centroid + x.tail<3>() - step.linear() * d.centroid;
        const RefineResult p = run_icp(source, target, step * T, estimator, probe, plugin);
        const double off = displacement_along_weakest(d, T, p.T_target_source);
        worst = std::max(worst, off);
        spdlog::debug("{}: degeneracy probe {:+.4g} m along the weakest motion came back to {:.4g} m", plugin,
                      sign * o.degeneracy_probe, off);
        if (!p.converged || !(off <= o.degeneracy_probe / 3)) {
          back = false;
          break;
        }
      }
      r.degeneracy_probe_m = worst;
      probed = true;
      if (back) {
        check_fitness();
        return r;
      }
    }
    if (d.ratio < o.degeneracy_threshold) {
      // how far the refinement moved along that motion (~0: that component is
      // the initial estimate's; more: the weak pull of the pairs moved it)
      const double moved = displacement_along_weakest(d, T_init, T);
      r.converged = false;
      r.degenerate = true;
      r.weakest_motion = weakest_twist(d);
      r.moved_along_weakest_m = moved;
      r.reason = "degenerate geometry: the final pairs constrain " + d.weakest +
                 " hardly at all (smallest/largest eigenvalue of the point-to-plane normal equations " +
                 number(d.ratio) + " < degeneracy_threshold " + number(o.degeneracy_threshold) +
                 "); the refinement moved " + fmt_length_m(moved < 1e-6 ? 0.0 : moved) +
                 " along it from the initial estimate: along that motion the overlap hardly tells right from wrong" +
                 (probed ? " (restarted " + fmt_length_m(o.degeneracy_probe) + " along it, ICP ended " +
                               fmt_length_m(r.degeneracy_probe_m) + " from the result, not within a third of that)"
                         : std::string());
      return r;
    }
  }
  check_fitness();
  return r;
}

}  // namespace reglab::support
