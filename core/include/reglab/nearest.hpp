#pragma once
// Exact nearest-neighbour search in 3D for many queries at once, one parallel
// batch: radius queries from a uniform grid of cells as wide as the radius (built
// once per radius asked for; 1.8-2.9x faster than the k-d tree on a 1 cm room view
// at 2.5 and 7.5 cm, the same results to the bit), nearest and k-nearest queries
// from a FLANN k-d tree, and ICP's hinted and tracked nearest queries from a k-d tree of our
// own (each built on first use). Per-point queries through pcl::KdTreeFLANN
// inside an OpenMP loop open a nested parallel region per query in FLANN;
// batching them is what makes ICP iterations and fit evaluation cheap.
#include <limits>
#include <memory>
#include <type_traits>
#include <vector>

#include "reglab/types.hpp"

namespace reglab {

// What one sequence of searches for the same queries (ICP's iterations: each
// source point moved a little by each estimate) carries from one call of
// NearestNeighbours::nearest_tracked to the next.
struct NearestTrack {
  // per query: where it was last searched, the (packed) indices of the
  // per_query nearest points found there (-1 past the last found), and the
  // squared distance of the per_query-th (max_distance squared when fewer)
  std::vector<Eigen::Vector3f> at;
  std::vector<int> near;
  std::vector<float> reach;
  int per_query = 0;
  float max_distance = -1;      // the bound the state was found with
  const void* owner = nullptr;  // the index it was found in
};

// One query's neighbours as a radius search hands them over: n indices (as
// NearestNeighbours' results: into the indexed cloud or points) and their squared
// distances, nearest first when the search was sorted. Valid during the call only.
struct Neighbourhood {
  const int* index = nullptr;
  const float* sq_distance = nullptr;
  size_t n = 0;
  size_t size() const { return n; }
  bool empty() const { return n == 0; }
  const int* begin() const { return index; }
  const int* end() const { return index + n; }
  int operator[](size_t m) const { return index[m]; }
};

class NearestNeighbours {
 public:
  // Indexes the finite points of `cloud`; results are indices into `cloud`.
  explicit NearestNeighbours(const Cloud& cloud);
  // Indexes the finite positions (key points); results are indices into `points`.
  explicit NearestNeighbours(const std::vector<Eigen::Vector3f>& points);
  ~NearestNeighbours();
  NearestNeighbours(const NearestNeighbours&) = delete;
  NearestNeighbours& operator=(const NearestNeighbours&) = delete;

  size_t size() const;
  // For each query its nearest indexed point: index (-1 when the index is empty, or
  // nothing lies within `max_distance`) and squared distance (infinity then).
  // `threads` 0 = the caller's thread budget. A finite `max_distance` makes queries
  // far from the data cheap: give it whenever farther pairs are discarded anyway.
  // From FLANN's k-d tree: of equally near points, the one its traversal meets first.
  void nearest(const std::vector<Eigen::Vector3f>& queries, std::vector<int>& index, std::vector<float>& sq_distance,
               int threads = 0, float max_distance = std::numeric_limits<float>::infinity()) const;
  // nearest(), from a k-d tree of our own searched from a hint: `hint` holds one
  // index per query (-1 for none; empty: no hints), an earlier answer such as ICP's
  // last iteration's partners, and queries whose answer is near the hinted point
  // are cheap. The answer is the least (squared distance, index) strictly within
  // `max_distance`, so the same with any hint or none; ties may resolve otherwise
  // than nearest()'s. ICP's correspondences come from this tree (through
  // nearest_tracked): an iteration of point-to-plane on 83k points took 15.5 ms
  // where FLANN's tree took 22.8 ms (build/bin/reglab_bench_icp, one thread). The
  // other callers keep nearest(), so their answers (key points snapped to the
  // cloud, metrics) are FLANN's as before.
  void nearest_from(const std::vector<int>& hint, const std::vector<Eigen::Vector3f>& queries,
                    std::vector<int>& index, std::vector<float>& sq_distance, int threads = 0,
                    float max_distance = std::numeric_limits<float>::infinity()) const;
  // How many of the queries have an indexed point strictly within `max_distance`
  // (nearest_from's answers that are not -1, counted): each search stops at the
  // first such point. For a fitness (RANSAC's dense verification).
  size_t count_within(const std::vector<Eigen::Vector3f>& queries, float max_distance, int threads = 0) const;
  // nearest_from()'s answers (index, sq_distance) for queries that move a little
  // from one call to the next, `track` carried between the calls. Where a query
  // was last searched the search kept its 4 nearest points within twice the bound;
  // while the least of their distances from the query is below what any other
  // point could have come to (the 4th's distance there less how far the query
  // moved, less a margin for float rounding: triangle inequality), that least is
  // the answer and no search is needed. The same answers as nearest_from's, whatever the track held:
  // tests/unit/test_nearest.cpp. A track of another size, bound or index starts over.
  void nearest_tracked(const std::vector<Eigen::Vector3f>& queries, NearestTrack& track, std::vector<int>& index,
                       std::vector<float>& sq_distance, int threads = 0,
                       float max_distance = std::numeric_limits<float>::infinity()) const;
  // For each of `points` (indices into the indexed cloud) the squared distance
  // to the nearest other indexed point: the second of neighbours(its position, 0,
  // 2)'s sq_distances (0 when another point shares its position; infinity when
  // it is not indexed or alone), the same bits (FLANN's distance arithmetic),
  // found leaf by leaf of nearest_from()'s k-d tree: one walk of the tree for the
  // points of a leaf, where a search per point walked it once per point (the
  // resolution measure: tests/unit/test_nearest.cpp).
  std::vector<float> nearest_other_sq_distance(const std::vector<int>& points, int threads = 0) const;
  // For each query the indexed points within `radius`, or its `k` nearest when k > 0
  // (radius then ignored), nearest first, as indices as above. One parallel batch:
  // what a per-point search (pcl::KdTreeFLANN in an OpenMP loop) costs one FLANN
  // parallel region and a futex system call per query for. The same neighbours in
  // the same order as pcl::search::KdTree's radiusSearch(point, radius)
  // (tests/unit/test_nearest.cpp: FLANN's distance arithmetic and strict test, and
  // radius squared in double then rounded to float as PCL does; for a float radius
  // that equals the float product).
  // Results are sorted by (squared distance, index), so they do not depend on the
  // search structure: the neighbours within a smaller radius are a prefix of these.
  // With `sq_distances`, each neighbour's squared distance as FLANN computes it.
  // `sorted` false: the same neighbours of a radius query in an order of the
  // search's own (for callers that only count or sum in integers, as FPFH's SPFH:
  // sorting was a tenth of its time).
  std::vector<std::vector<int>> neighbours(const std::vector<Eigen::Vector3f>& queries, double radius, int k = 0,
                                           int threads = 0,
                                           std::vector<std::vector<float>>* sq_distances = nullptr,
                                           bool sorted = true) const;
  // The radius search of neighbours(queries, radius, 0, threads, ..., sorted), each
  // list handed to `visit(query, neighbourhood)` as it is found, never stored: the
  // same neighbours in the same order, without a std::vector per query (two
  // allocations and two frees each). For callers that turn a list into a few
  // numbers (a normal, a histogram, counts). `visit` is called concurrently from
  // up to `threads` threads, once for each finite query that has a neighbour, in
  // no particular order; it must only write what belongs to its query.
  template <class Visit>
  void visit_neighbours(const std::vector<Eigen::Vector3f>& queries, double radius, int threads, bool sorted,
                        Visit&& visit) const {
    visit_neighbours_impl(queries, radius, threads, sorted, &visit, [](void* v, size_t i, const Neighbourhood& n) {
      (*static_cast<std::remove_reference_t<Visit>*>(v))(i, n);
    });
  }

 private:
  using VisitFn = void (*)(void*, size_t, const Neighbourhood&);
  std::vector<std::vector<int>> flann_neighbours(const std::vector<Eigen::Vector3f>& queries, double radius, int k,
                                                 int threads, std::vector<std::vector<float>>* sq_distances) const;
  void visit_neighbours_impl(const std::vector<Eigen::Vector3f>& queries, double radius, int threads, bool sorted,
                             void* visitor, VisitFn fn) const;
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace reglab
