#include "reglab/support/icp_credibility.hpp"

#include <Eigen/Eigenvalues>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <sstream>

#include "reglab/input_output.hpp"

namespace reglab::support {

namespace {

using Vec3 = Eigen::Vector3d;
using Vec6 = Eigen::Matrix<double, 6, 1>;
using Mat6 = Eigen::Matrix<double, 6, 6>;

std::string number(double x) {
  std::ostringstream s;
  s.precision(3);
  s << x;
  return s.str();
}

// The start `distance` along d's weakest motion (either way: sign) from T.
Eigen::Isometry3d moved_along_weakest(const Degeneracy& d, const Eigen::Isometry3d& T, double distance) {
  const Vec6 x = distance * d.weakest_motion;  // [L w; displacement of c]
  const Vec3 w = x.head<3>() / d.scale;
  Eigen::Isometry3d step = Eigen::Isometry3d::Identity();
  if (w.norm() > 0) step.linear() = Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix();
  step.translation() = d.centroid + x.tail<3>() - step.linear() * d.centroid;
  return step * T;
}

// A low ratio says the cost is flat along one motion compared with the others,
// not that it has no minimum there: restart from either side of the result and
// see whether the pairs pull ICP back (a wall with a door frame, a floor with
// furniture), or leave it where it starts (a bare corridor: then the result is
// the initial estimate's along that motion, and not the data's). True when both
// came back; r.degeneracy_probe_m says how far they ended.
bool probe_comes_back(RefineResult& r, const Degeneracy& d, const IcpOptions& o, const IcpRestart& restart,
                      const std::string& plugin) {
  double worst = 0;
  bool back = true;
  for (const double sign : {1.0, -1.0}) {
    const RefineResult p = restart(moved_along_weakest(d, r.T_target_source, sign * o.degeneracy_probe));
    const double off = displacement_along_weakest(d, r.T_target_source, p.T_target_source);
    worst = std::max(worst, off);
    spdlog::debug("{}: degeneracy probe {:+.4g} m along the weakest motion came back to {:.4g} m", plugin,
                  sign * o.degeneracy_probe, off);
    if (!p.converged || !(off <= o.degeneracy_probe / 3)) {
      back = false;
      break;
    }
  }
  r.degeneracy_probe_m = worst;
  return back;
}

// Weak: the result stands, the weakest motion named, and how many are below the
// threshold (a floor and a wall: one, the slide along both; a plane within
// itself: three, two slides and a turn). Failed when no motion can be named
// (fewer than 6 pairs with a normal, all pairs at one point). Measured on the
// partial-overlap bench: right answers on frag_115 views and a tabletop scan have
// 2 and 3 motions below 0.01, so the count does not tell right from wrong either.
void mark_degenerate(RefineResult& r, const Degeneracy& d, const Eigen::Isometry3d& T_init, const IcpOptions& o,
                     bool probed) {
  // how far the refinement moved along that motion (~0: that component is
  // the initial estimate's; more: the weak pull of the pairs moved it)
  const double moved = displacement_along_weakest(d, T_init, r.T_target_source);
  const int free = d.motions_below(o.degeneracy_threshold);
  r.converged = false;
  r.verdict = d.scale > 0 ? Verdict::weak : Verdict::failed;
  r.weak_motions = d.scale > 0 ? free : 0;
  r.degenerate = true;
  r.weakest_motion = weakest_twist(d);
  if (d.scale > 0) r.weakest_motion_words = d.weakest;
  r.moved_along_weakest_m = moved;
  r.reason = "degenerate geometry: the final pairs constrain " + d.weakest +
             " hardly at all (" +
             (d.further_rows > 0 ? "smallest eigenvalue of the joint normal equations over the geometric rows' largest "
                                 : "smallest/largest eigenvalue of the point-to-plane normal equations ") +
             number(d.ratio) +
             " < degeneracy_threshold " + number(o.degeneracy_threshold) + "); the refinement moved " +
             fmt_length_m(moved < 1e-6 ? 0.0 : moved) +
             " along it from the initial estimate: along that motion the overlap hardly tells right from wrong" +
             (probed ? " (restarted " + fmt_length_m(o.degeneracy_probe) + " along it, ICP ended " +
                           fmt_length_m(r.degeneracy_probe_m) + " from the result, not within a third of that)"
                     : std::string());
  if (d.scale > 0 && free > 1)
    r.reason += "; " + std::to_string(free) + " motions are below the threshold: the pairs fix " +
                std::to_string(6 - free) + " of the six well";
}

}  // namespace

Degeneracy degeneracy(const std::vector<Vec3>& q, const std::vector<Vec3>& n, const std::vector<Vec3>& row_q,
                      const std::vector<Vec3>& row_g) {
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
  // The ratios are taken against the geometric rows' largest eigenvalue: further
  // rows (coloured ICP's photometric ones) can then only raise the weakest
  // motion's constraint, never lower every ratio by adding a strong direction of
  // their own (a wall's texture slides it; it does not make the wall's normal
  // weaker). Without further rows this is the plain smallest / largest.
  double geometric_largest = 0;
  d.further_rows = row_q.size();
  if (!row_q.empty()) {
    geometric_largest = Eigen::SelfAdjointEigenSolver<Mat6>(H, Eigen::EigenvaluesOnly).eigenvalues()[5];
    for (size_t i = 0; i < row_q.size(); ++i) {
      Vec6 j;
      j << ((row_q[i] - c) / L).cross(row_g[i]), row_g[i];
      H.noalias() += j * j.transpose();
    }
  }
  const Eigen::SelfAdjointEigenSolver<Mat6> eig(H);
  const Vec6 lambda = eig.eigenvalues();
  const double largest = row_q.empty() ? lambda[5] : geometric_largest;
  for (int i = 0; i < 6; ++i) d.ratios[i] = largest > 0 ? std::min(1.0, std::max(0.0, lambda[i]) / largest) : 0.0;
  d.ratio = d.ratios[0];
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

void check_fitness(RefineResult& r, const IcpOptions& o) {
  if (r.fitness < o.min_fitness) {
    r.converged = false;
    r.verdict = Verdict::failed;
    // a degenerate result that also fails the floor: both reasons
    r.reason = "fitness " + number(r.fitness) + " is below min_fitness " + number(o.min_fitness) +
               ": few source points land near the target (a wrong start, or too little overlap)" +
               (r.reason.empty() ? std::string() : "; and " + r.reason);
  }
}

void check_credibility(RefineResult& r, const FinalPairs& f, const Eigen::Isometry3d& T_init, const IcpOptions& o,
                       const IcpRestart& restart, const std::string& plugin) {
  if (o.degeneracy_threshold > 0) {
    const Degeneracy d = degeneracy(f.q, f.n, f.row_q, f.row_g);
    spdlog::debug("{}: degeneracy ratio {} (next {}) over {} pairs (weakest: {})", plugin, d.ratio, d.ratios[1],
                  d.pairs, d.weakest);
    r.degeneracy_ratio = d.ratio;
    if (d.ratio < o.degeneracy_threshold) {
      const bool probed = o.degeneracy_probe > 0 && d.scale > 0;
      // weak: the result stands along the other five motions, if it passes the
      // other checks (a degenerate result with a low fitness fails)
      if (!probed || !probe_comes_back(r, d, o, restart, plugin)) mark_degenerate(r, d, T_init, o, probed);
    }
  }
  check_fitness(r, o);
}

}  // namespace reglab::support
