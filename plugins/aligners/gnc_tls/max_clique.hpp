#pragma once
// TEASER++'s outlier pre-filter (Yang, Shi, Carlone, "TEASER: Fast and Certifiable
// Point Cloud Registration", T-RO 2021): two correspondences are consistent when
// the distance between their source points and the distance between their target
// points agree within 2 x the noise bound (a rigid motion preserves distances);
// the inliers are among the largest set of mutually consistent correspondences,
// a maximum clique of that graph. Exact branch and bound (core-number pruning,
// greedy colouring bound, as Tomita's MCQ on bitsets), bounded in graph size and
// time: it gives up with a reason instead of running away.
#include <Eigen/Core>
#include <string>
#include <vector>

namespace gnc_tls {

struct CliqueResult {
  std::vector<int> clique;  // indices into the correspondences, ascending
  bool complete = false;    // false: gave up (see reason), clique is empty
  std::string reason;
  long nodes = 0;           // branch-and-bound nodes visited
  long edges = 0;           // edges of the consistency graph
};

// `p[i]` <-> `q[i]` are the correspondences. Gives up when there are more than
// `max_vertices` of them (before any allocation) or when `time_budget_s` runs out.
// Single-threaded search (deterministic); the graph is built with `threads`.
CliqueResult max_consistent_clique(const std::vector<Eigen::Vector3d>& p, const std::vector<Eigen::Vector3d>& q,
                                   double tolerance, long max_vertices, double time_budget_s, int threads);

}  // namespace gnc_tls
