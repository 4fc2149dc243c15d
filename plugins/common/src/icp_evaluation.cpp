#include "reglab/support/icp_evaluation.hpp"

#include <algorithm>
#include <cmath>
#include <utility>

#include "reglab/information.hpp"

namespace reglab::support {

FinalPairs evaluate(const CorrespondenceSearch& search, const Eigen::Isometry3d& T, RefineResult& r,
                    const IcpEstimator* estimator, NearestTrack track) {
  Correspondences c;
  c.track = std::move(track);
  search.nearest(T, c);
  if (estimator != nullptr) estimator->prepare_targets(c.target);
  const Cloud& tgt = *search.clouds().target;
  const Eigen::Vector3d& ref = search.clouds().reference;
  FinalPairs f;
  // one allocation each, not a doubling series: two of 3.5 MB for a room view
  const auto pairs = static_cast<size_t>(std::count_if(c.target.begin(), c.target.end(), [](int t) { return t >= 0; }));
  f.q.reserve(pairs);
  f.n.reserve(pairs);
  std::vector<Eigen::Vector3d> directions;
  double sum_d2 = 0;
  for (size_t k = 0; k < c.target.size(); ++k) {
    if (c.target[k] < 0) continue;
    const Point& q = tgt[static_cast<size_t>(c.target[k])];
    f.q.push_back(q.getVector3fMap().cast<double>());
    f.n.push_back(q.getNormalVector3fMap().cast<double>());
    sum_d2 += c.d2[k];
    if (estimator == nullptr) continue;
    directions.clear();
    const IcpPair pair{static_cast<int>(k), c.target[k], c.moved[k].cast<double>() - ref, f.q.back() - ref, T};
    estimator->add_constraint_rows(pair, directions);
    for (const Eigen::Vector3d& g : directions) f.row_q.push_back(f.q.back()), f.row_g.push_back(g);
  }
  r.correspondences = f.q.size();
  r.fitness = static_cast<double>(f.q.size()) / static_cast<double>(c.target.size());
  r.inlier_rmse = f.q.empty() ? 0 : std::sqrt(sum_d2 / static_cast<double>(f.q.size()));
  for (const Eigen::Vector3d& q : f.q) add_point_information(r.information, q);
  for (size_t k = 0; k < f.row_q.size(); ++k) add_row_information(r.information, f.row_q[k], f.row_g[k]);
  return f;
}

}  // namespace reglab::support
