// Intrinsic Shape Signatures key points (Zhong 2009; PCL ISSKeypoint3D): points
// whose neighbourhood scatter has three well separated eigenvalues, kept where
// the smallest eigenvalue is a local maximum.
//
// PCL's criteria (pcl/keypoints/impl/iss_3d.hpp, 1.13) with its detection loop
// replaced, for two reasons:
//  - determinism: PCL keeps each point's eigenvalue ratios in a per-thread scratch
//    vector and copies it out even for points it skipped (a negative smallest
//    eigenvalue, a border point), leaving a skipped point with the values of
//    whatever point the same thread saw last: the key point set changed with the
//    thread count. Here every point's value is computed or set to "not salient".
//  - speed: PCL makes one k-d tree query per point and radius, each a FLANN
//    OpenMP region and a futex system call; here the neighbourhoods come from
//    reglab::NearestNeighbours in batches (the same FLANN tree parameters, exact
//    and sorted as pcl::search::KdTree's, so the same neighbours in the same order,
//    and the scatter sums are bit-identical to PCL's getScatterMatrix).
#define PCL_NO_PRECOMPILE  // PCL's templates from their headers: no libpcl_* to load (see voxel_grid.cpp)
#include <Eigen/Eigenvalues>
#include <pcl/features/boundary.h>

#include <algorithm>
#include <cmath>
#include <utility>

#include "reglab/nearest.hpp"
#include "reglab/plugin.hpp"
#include "reglab/support/support.hpp"

namespace {

struct IssSettings {
  double salient_radius = 0, non_max_radius = 0, border_radius = 0;
  double gamma_21 = 0, gamma_32 = 0;
  int min_neighbors = 1;
  float angle_threshold = 0;
  int threads = 1;
};

// Queries per neighbour batch: bounds the neighbour lists held at once (about
// 50-100 indices per point at the default radii) while keeping a batch large
// enough that FLANN's parallel region is opened rarely.
constexpr size_t kBatch = 8192;

std::vector<Eigen::Vector3f> positions(const reglab::Cloud& cloud, const std::vector<int>& which) {
  std::vector<Eigen::Vector3f> q;
  q.reserve(which.size());
  for (int i : which) q.push_back(cloud[static_cast<size_t>(i)].getVector3fMap());
  return q;
}

// Calls f(point index, its neighbours within `radius` sorted by (squared distance,
// index), their squared distances) for every index in `which`, in parallel within
// each batch (f must only write its own slots; it may take the list, by move).
template <class F>
void for_each_neighbourhood(const reglab::NearestNeighbours& index, const reglab::Cloud& cloud,
                            const std::vector<int>& which, double radius, int threads, F f) {
  std::vector<std::vector<float>> d2;
  for (size_t b0 = 0; b0 < which.size(); b0 += kBatch) {
    const std::vector<int> batch(which.begin() + static_cast<std::ptrdiff_t>(b0),
                                 which.begin() + static_cast<std::ptrdiff_t>(std::min(which.size(), b0 + kBatch)));
    auto nn = index.neighbours(positions(cloud, batch), radius, 0, threads, &d2);
    const int n = static_cast<int>(batch.size());
#pragma omp parallel for num_threads(threads) schedule(dynamic, 256)
    for (int k = 0; k < n; ++k)
      f(batch[static_cast<size_t>(k)], nn[static_cast<size_t>(k)], d2[static_cast<size_t>(k)]);
  }
}

std::vector<int> all_indices(size_t n) {
  std::vector<int> v(n);
  for (size_t i = 0; i < n; ++i) v[i] = static_cast<int>(i);
  return v;
}

struct IssResult {
  std::vector<int> keypoints;  // indices into the cloud, increasing
  std::vector<float> scores;
};

// ISS key points of `cloud` (all finite), from three batched searches: the
// salient neighbourhood of every point, the non-maximum one of the salient
// points, the salient one again of the key points (their score).
IssResult iss_keypoints(const reglab::Cloud& cloud, const reglab::Cloud* normals, const IssSettings& s,
                        const reglab::NearestNeighbours& index) {
  const size_t n = cloud.size();
  std::vector<char> border(n, 0);
  if (s.border_radius > 0.0 && normals) {
    // PCL: a point is an edge point when it has min_neighbors within the border
    // radius and BoundaryEstimation calls it a boundary; a point is a border point
    // when an edge point lies within the border radius. One search serves both.
    std::vector<std::vector<int>> nn(n);
    std::vector<char> edge(n, 0);
    // stateless in these two calls: shared by the threads, as PCL does
    pcl::BoundaryEstimation<reglab::Point, reglab::Point, pcl::Boundary> boundary;
    for_each_neighbourhood(index, cloud, all_indices(n), s.border_radius, s.threads,
                           [&](int i, std::vector<int>& found, const std::vector<float>&) {
                             const auto si = static_cast<size_t>(i);
                             nn[si] = std::move(found);
                             const std::vector<int>& list = nn[si];
                             if (static_cast<int>(list.size()) < s.min_neighbors) return;
                             Eigen::Vector4f u = Eigen::Vector4f::Zero(), v = Eigen::Vector4f::Zero();
                             boundary.getCoordinateSystemOnPlane((*normals)[si], u, v);
                             const pcl::Indices idx(list.begin(), list.end());
                             edge[si] = boundary.isBoundaryPoint(cloud, i, idx, u, v, s.angle_threshold);
                           });
    const int ni = static_cast<int>(n);
#pragma omp parallel for num_threads(s.threads) schedule(dynamic, 256)
    for (int i = 0; i < ni; ++i)
      for (const int j : nn[static_cast<size_t>(i)])
        if (edge[static_cast<size_t>(j)]) {
          border[static_cast<size_t>(i)] = 1;
          break;
        }
  }
  // The smallest eigenvalue of salient points, 0 for every other point. Each
  // neighbourhood is used as the search finds it (visit_neighbours), never kept:
  // the non-maximum neighbourhoods and the key points' salient ones are searched
  // again, which costs less than keeping every salient point's list.
  std::vector<double> third(n, 0.0);
  std::vector<int> candidates;
  candidates.reserve(n);
  for (size_t i = 0; i < n; ++i)
    if (!border[i]) candidates.push_back(static_cast<int>(i));
  index.visit_neighbours(positions(cloud, candidates), s.salient_radius, s.threads, true,
                         [&](size_t k, const reglab::Neighbourhood& nn) {
    if (static_cast<int>(nn.size()) < s.min_neighbors) return;  // PCL: a zero scatter matrix, not salient
    // PCL's getScatterMatrix: the scatter about the point itself (not the mean), in
    // double, summed in the neighbours' order.
    const auto si = static_cast<size_t>(candidates[k]);
    const auto& c = cloud[si];
    const double central[3] = {c.x, c.y, c.z};
    double cov[9]{};
    for (const int j : nn) {
      const auto& q = cloud[static_cast<size_t>(j)];
      const double p[3] = {q.x, q.y, q.z};
      for (int a = 0; a < 3; a++)
        for (int b = 0; b < 3; b++) cov[a * 3 + b] += (p[a] - central[a]) * (p[b] - central[b]);
    }
    Eigen::Matrix3d m;
    m << cov[0], cov[1], cov[2], cov[3], cov[4], cov[5], cov[6], cov[7], cov[8];
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(m, Eigen::EigenvaluesOnly);
    const double e1 = solver.eigenvalues()[2], e2 = solver.eigenvalues()[1], e3 = solver.eigenvalues()[0];
    if (!std::isfinite(e1) || !std::isfinite(e2) || !std::isfinite(e3) || e3 < 0) return;
    if (!(e2 / e1 < s.gamma_21 && e3 / e2 < s.gamma_32)) return;
    third[si] = e3;
  });
  // Non-maximum suppression over the salient points only (the others cannot win),
  // in any order (comparisons only). A point is its own neighbour, so every
  // salient point is visited.
  std::vector<int> salient;
  for (size_t i = 0; i < n; ++i)
    if (third[i] > 0.0) salient.push_back(static_cast<int>(i));
  std::vector<char> is_max(n, 0);
  index.visit_neighbours(positions(cloud, salient), s.non_max_radius, s.threads, false,
                         [&](size_t k, const reglab::Neighbourhood& nn) {
    if (static_cast<int>(nn.size()) < s.min_neighbors) return;
    const auto i = static_cast<size_t>(salient[k]);
    const double e = third[i];
    for (const int j : nn)
      if (e < third[static_cast<size_t>(j)]) return;
    is_max[i] = 1;
  });
  IssResult out;
  for (size_t i = 0; i < n; ++i)
    if (is_max[i]) out.keypoints.push_back(static_cast<int>(i));
  // Score: the smallest eigenvalue of the covariance (about the mean) of the
  // salient neighbourhood (ISS saliency), summed in the neighbours' order.
  out.scores.assign(out.keypoints.size(), 0.0f);
  index.visit_neighbours(positions(cloud, out.keypoints), s.salient_radius, s.threads, true,
                         [&](size_t k, const reglab::Neighbourhood& nn) {
    if (nn.size() < 3) return;
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (int j : nn) mean += cloud[static_cast<size_t>(j)].getVector3fMap().cast<double>();
    mean /= static_cast<double>(nn.size());
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
    for (int j : nn) {
      const Eigen::Vector3d d = cloud[static_cast<size_t>(j)].getVector3fMap().cast<double>() - mean;
      cov += d * d.transpose();
    }
    cov /= static_cast<double>(nn.size());
    out.scores[k] = static_cast<float>(
        Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(cov, Eigen::EigenvaluesOnly).eigenvalues()(0));
  });
  return out;
}

// The parameters, read once when the plugin is built (a misspelt name fails then,
// not on the branch that reads it); radii stay Lengths, resolved per frame.
struct IssParams {
  reglab::Length salient_radius, non_max_radius, border_radius;
  double gamma_21, gamma_32;
  int min_neighbors;
  float angle_threshold;
  long long threads;
  explicit IssParams(const reglab::Params& p)
      : salient_radius(p.length("salient_radius")),
        non_max_radius(p.length("non_max_radius")),
        border_radius(p.length("border_radius")),
        gamma_21(p.real("gamma_21")),
        gamma_32(p.real("gamma_32")),
        min_neighbors(static_cast<int>(p.integer("min_neighbors"))),
        angle_threshold(static_cast<float>(p.angle("angle_threshold"))),
        threads(p.integer("threads")) {}

  IssSettings resolve(const reglab::Frame& frame) const {
    IssSettings s;
    s.salient_radius = reglab::support::length_m(salient_radius, "salient_radius", frame, "iss3d");
    s.non_max_radius = reglab::support::length_m(non_max_radius, "non_max_radius", frame, "iss3d");
    s.border_radius = reglab::support::length_m(border_radius, "border_radius", frame, "iss3d");
    s.gamma_21 = gamma_21;
    s.gamma_32 = gamma_32;
    s.min_neighbors = min_neighbors;
    s.angle_threshold = angle_threshold;
    s.threads = std::max(1, reglab::support::threads(threads));
    return s;
  }
};

class Iss3d : public reglab::Detector {
 public:
  explicit Iss3d(const reglab::Params& p) : p_(p) {}

  reglab::Keypoints detect(const reglab::Frame& frame) const override {
    reglab::support::require_points(frame, 1, "iss3d");
    const auto view = reglab::support::finite_view(frame);
    if (view.cloud->size() < static_cast<size_t>(p_.min_neighbors)) return {};
    const IssSettings s = p_.resolve(frame);
    reglab::Cloud::Ptr normals;
    if (s.border_radius > 0) {
      // border detection needs normals and compares angles between neighbours
      auto with_n = reglab::support::with_normals(frame, "iss3d");
      normals = std::make_shared<reglab::Cloud>();
      for (int i : view.original) normals->push_back((*with_n)[static_cast<size_t>(i)]);
    }
    const reglab::NearestNeighbours index(*view.cloud);
    const IssResult r = iss_keypoints(*view.cloud, normals.get(), s, index);
    std::vector<int> original;
    original.reserve(r.keypoints.size());
    for (int i : r.keypoints) original.push_back(view.original[static_cast<size_t>(i)]);
    return reglab::support::keypoints_from_indices(frame, original, r.scores);
  }

 private:
  IssParams p_;
};

}  // namespace
REGLAB_PLUGIN(Iss3d, "iss3d", "1.0.0", "Intrinsic Shape Signatures key points (Zhong 2009, PCL ISSKeypoint3D)",
              {reglab::p_length("salient_radius", "6res", 1e-4, 10.0, "radius of the scatter matrix neighbourhood"),
               reglab::p_length("non_max_radius", "4res", 1e-4, 10.0, "radius of the non-maximum suppression"),
               reglab::p_double("gamma_21", 0.975, 0.0, 1.0, "upper bound on lambda2/lambda1"),
               reglab::p_double("gamma_32", 0.975, 0.0, 1.0, "upper bound on lambda3/lambda2"),
               reglab::p_int("min_neighbors", 5, 1, 100000, "points needed in the salient neighbourhood"),
               reglab::p_length("border_radius", "0", 0.0, 10.0, "drop key points near borders (0 = keep, needs normals)"),
               reglab::p_angle("angle_threshold", "90deg", 0.0, 180.0, "border test angle (used with border_radius)"),
               reglab::p_int("threads", 0, 0, 1024, "OpenMP threads (0 = this run's share of the thread budget)")})
