#pragma once
// The credibility checks of the one ICP loop (issue 10) and the verdict they
// give (RefineResult::verdict, DESIGN 9):
// - failed: fitness below min_fitness (the source mostly lands where the target
//   is not), with the reason;
// - weak: degenerate geometry: the smallest eigenvalue of the point-to-plane
//   normal equations of the final pairs, relative to the largest, below
//   degeneracy_threshold (a plane slides within itself, a line along and about
//   itself). The point-to-plane system is the test for every estimator: pairs
//   found by nearest neighbour on a smooth surface constrain only the normal
//   direction, whatever the estimator (Gelfand et al. 2003). The result names
//   that motion (words and unit twist) and says how far the refinement moved
//   along it. Measured on the partial-overlap bench: neither that distance nor
//   the coarse alignment's evidence separates right answers on weak geometry
//   from wrong ones (bench/partial_overlap.py counts the verdicts against the
//   truth), so a degenerate result is never ok, even after a coarse alignment;
//   it is weak, naming the weakest motion and counting those below the
//   threshold, and failed when no motion can be named (fewer than 6 pairs with a
//   normal) or when it also falls below the fitness floor;
// - ok, unless one of those: also a degenerate result when the degeneracy probe
//   (degeneracy_probe > 0) restarts ICP either side of the result along the
//   weakest motion and both restarts come back.
#include <Eigen/Geometry>
#include <functional>
#include <string>
#include <vector>

#include "reglab/support/icp_evaluation.hpp"
#include "reglab/support/icp_options.hpp"

namespace reglab::support {

// The degeneracy measure of a set of pairs (target points q with unit normals n):
// eigenvalues of sum j j^T, j = [((q - c) / L) x n ; n] (c their centroid, L their
// RMS distance from it, so rotations and translations compare as displacements).
struct Degeneracy {
  double ratio = 0;          // smallest / largest eigenvalue (0 when fewer than 6 pairs)
  // every eigenvalue / the largest, ascending (ratios[0] == ratio; zero when fewer than 6 pairs)
  Eigen::Matrix<double, 6, 1> ratios = Eigen::Matrix<double, 6, 1>::Zero();
  size_t pairs = 0;          // pairs with a finite normal
  size_t further_rows = 0;   // the estimator's further constraint rows (coloured ICP's photometric ones)
  std::string weakest;       // the least constrained motion, in words
  // That motion as a unit vector x = [L w; t] (w rotation vector about c, t
  // translation, both in metres of displacement), with c and L.
  Eigen::Matrix<double, 6, 1> weakest_motion = Eigen::Matrix<double, 6, 1>::Zero();
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  double scale = 0;
  // how many motions the pairs hardly constrain: eigenvalue ratios below `threshold`
  int motions_below(double threshold) const {
    int n = 0;
    for (int i = 0; i < 6; ++i) n += ratios[i] < threshold;
    return n;
  }
};
// With rows (row_q, row_g), an estimator's further constraint rows (FinalPairs)
// join them, j = [((row_q - c) / L) x row_g ; row_g], unnormalised; the ratios
// are then eigenvalues of the joint matrix over the largest of the geometric
// rows alone (at most 1), so further rows never lower a ratio.
Degeneracy degeneracy(const std::vector<Eigen::Vector3d>& q, const std::vector<Eigen::Vector3d>& n,
                      const std::vector<Eigen::Vector3d>& row_q = {}, const std::vector<Eigen::Vector3d>& row_g = {});

// d's least constrained motion as a unit twist (rx, ry, rz, tx, ty, tz) about the
// origin of the pairs' frame (RefineResult::weakest_motion); zero when d has none.
Eigen::Matrix<double, 6, 1> weakest_twist(const Degeneracy& d);

// How far the motion from `from` to `to` goes along d's least constrained
// motion (metres of displacement, >= 0).
double displacement_along_weakest(const Degeneracy& d, const Eigen::Isometry3d& from, const Eigen::Isometry3d& to);

// The fitness floor: failed (not converged), with the reason, below o.min_fitness.
void check_fitness(RefineResult& r, const IcpOptions& o);

// ICP from a start, with the registration's clouds and options, the fitness floor
// checked and no degeneracy check (what the probe restarts run).
using IcpRestart = std::function<RefineResult(const Eigen::Isometry3d& start)>;

// The checks on a converged result r of ICP from T_init with final pairs f.
void check_credibility(RefineResult& r, const FinalPairs& f, const Eigen::Isometry3d& T_init, const IcpOptions& o,
                       const IcpRestart& restart, const std::string& plugin);

}  // namespace reglab::support
