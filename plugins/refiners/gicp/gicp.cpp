// Generalized ICP (Segal, Haehnel, Thrun, "Generalized-ICP", Robotics: Science
// and Systems 2009): plane-to-plane. Each point carries a covariance from its k
// nearest neighbours, regularised to eigenvalues (epsilon, 1, 1) in its own
// eigenbasis (the paper's section III.B: a surface sample is exact along its
// normal, free within its plane), and a pair (p, q) contributes the Mahalanobis
// distance of e = T p - q under C_q + R C_p R^T:
//   e^T M e,  M = (C_q + R C_p R^T)^-1.
// Linearised about the current estimate for a left perturbation x = (w, t) about
// the loop's reference point, e(x) = e + J x with J = [-[p]x | I]: one
// Gauss-Newton step of the loop's shared 6x6 solve sums J^T M J and J^T M e, with
// M at the current rotation (the paper keeps it fixed within a step, as here).
//
// The covariances are computed once per registration in prepare(), each from
// its own neighbourhood (NearestNeighbours returns neighbours sorted by distance
// and index), so they do not depend on the thread count; the sums are the loop's
// fixed-chunk reduction. Because the two larger eigenvalues are both set to 1,
// the regularised covariance depends on the neighbourhood only through its
// smallest eigenvector, the surface normal: U diag(epsilon, 1, 1) U^T =
// I - (1 - epsilon) n n^T. With `covariance_from: auto` (the default) a point
// with a normal (the `normals` filter's, from its own neighbourhood) takes its
// covariance from it, with no neighbour search; the others from their
// `covariance_neighbours` nearest neighbours.
//
// The residual a robust kernel weighs is sqrt(2 epsilon e^T M e): for two samples
// of one plane (both covariances flat along the same normal, the sum 2 epsilon
// along it) it is their point-to-plane distance, in metres, so kernel_scale means
// what it means for the other refiners.
#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <vector>

#include "reglab/nearest.hpp"
#include "reglab/support/icp_refiner.hpp"
#include "reglab/support/support.hpp"

namespace {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using reglab::support::IcpAccumulator;
using reglab::support::IcpPair;

// The regularised covariance of every point of `cloud`: U diag(epsilon, 1, 1)
// U^T, U the eigenvectors of the sample covariance of its k nearest neighbours
// (itself included), smallest eigenvalue first; with `from_normals`, for a
// point with a normal, I - (1 - epsilon) n n^T (the same matrix with the
// normal's neighbourhood), the neighbour search only for the points without
// one. With fewer than three neighbours (a cloud of fewer points) the
// covariance is the identity: no shape.
std::vector<Mat3> covariances(const reglab::Cloud& cloud, int k, double epsilon, bool from_normals, int threads) {
  std::vector<Mat3> out(cloud.size(), Mat3::Identity());
  std::vector<size_t> search;  // the points whose covariance needs their neighbours
  for (size_t i = 0; i < cloud.size(); ++i) {
    if (from_normals && reglab::has_normal(cloud[i])) {
      const Vec3 n = cloud[i].getNormalVector3fMap().cast<double>().normalized();
      out[i] = Mat3::Identity() - (1 - epsilon) * n * n.transpose();
    } else {
      search.push_back(i);
    }
  }
  if (search.empty()) return out;
  const reglab::NearestNeighbours index(cloud);
  const Vec3 shape(epsilon, 1, 1);
  const size_t block = 16384;  // bounds the neighbour lists' memory
  std::vector<Eigen::Vector3f> queries;
  for (size_t start = 0; start < search.size(); start += block) {
    const size_t len = std::min(block, search.size() - start);
    queries.resize(len);
    for (size_t j = 0; j < len; ++j) queries[j] = cloud[search[start + j]].getVector3fMap();
    const auto nn = index.neighbours(queries, 0, k, threads);
#pragma omp parallel for num_threads(threads) schedule(static)
    for (long j = 0; j < static_cast<long>(len); ++j) {
      const std::vector<int>& list = nn[static_cast<size_t>(j)];
      if (list.size() < 3) continue;
      Vec3 mean = Vec3::Zero();
      for (const int i : list) mean += cloud[static_cast<size_t>(i)].getVector3fMap().cast<double>();
      mean /= static_cast<double>(list.size());
      Mat3 c = Mat3::Zero();
      for (const int i : list) {
        const Vec3 d = cloud[static_cast<size_t>(i)].getVector3fMap().cast<double>() - mean;
        c.noalias() += d * d.transpose();
      }
      Eigen::SelfAdjointEigenSolver<Mat3> eig;
      eig.computeDirect(c / static_cast<double>(list.size()));
      const Mat3& U = eig.eigenvectors();
      if (U.allFinite()) out[search[start + static_cast<size_t>(j)]] = U * shape.asDiagonal() * U.transpose();
    }
  }
  return out;
}

class GicpEstimator : public reglab::support::IcpEstimator {
 public:
  // Its own parameters, read once when the plugin is built.
  struct Settings {
    int neighbours;
    double epsilon;
    bool from_normals;  // covariance_from: auto
    explicit Settings(const reglab::Params& p)
        : neighbours(static_cast<int>(p.integer("covariance_neighbours"))),
          epsilon(p.real("covariance_epsilon")),
          from_normals(p.str("covariance_from") == "auto") {}
  };

  GicpEstimator(const Settings& s, const reglab::support::IcpOptions& o)
      : k_(s.neighbours), epsilon_(s.epsilon), from_normals_(s.from_normals), threads_(o.threads) {}

  const char* name() const override { return "generalized-ICP"; }
  long min_pairs() const override { return 6; }

  void prepare(const reglab::Cloud& source, const reglab::Cloud& target) override {
    IcpEstimator::prepare(source, target);
    source_cov_ = covariances(source, k_, epsilon_, from_normals_, threads_);
    target_cov_ = covariances(target, k_, epsilon_, from_normals_, threads_);
  }

  double residual(const IcpPair& pair) const override {
    const Vec3 e = pair.p - pair.q;
    return std::sqrt(std::max(0.0, 2 * epsilon_ * e.dot(information(pair) * e)));
  }

  void add(const IcpPair& pair, double w, IcpAccumulator& a) const override {
    const Mat3 M = w * information(pair);
    const Vec3 e = pair.p - pair.q;
    Mat3 P;  // -[p]x: the rotation block of J
    P << 0, pair.p.z(), -pair.p.y(), -pair.p.z(), 0, pair.p.x(), pair.p.y(), -pair.p.x(), 0;
    const Mat3 PtM = P.transpose() * M;
    a.H.topLeftCorner<3, 3>() += PtM * P;
    a.H.topRightCorner<3, 3>() += PtM;
    a.H.bottomLeftCorner<3, 3>() += PtM.transpose();
    a.H.bottomRightCorner<3, 3>() += M;
    a.b.head<3>() += PtM * e;
    a.b.tail<3>() += M * e;
  }

 private:
  // (C_q + R C_p R^T)^-1 at the current rotation.
  Mat3 information(const IcpPair& pair) const {
    const Mat3& R = pair.T.linear();
    const Mat3 C = target_cov_[static_cast<size_t>(pair.target)] +
                   R * source_cov_[static_cast<size_t>(pair.source)] * R.transpose();
    return C.inverse();  // 3x3: the closed form; C is positive definite (each term's eigenvalues >= epsilon)
  }

  int k_;
  double epsilon_;
  bool from_normals_;
  int threads_;
  std::vector<Mat3> source_cov_, target_cov_;
};

}  // namespace

REGLAB_ICP_REFINER_WITH(
    GicpEstimator, "gicp", "1.0.0", "Generalized ICP, plane-to-plane with per-point covariances (Segal 2009)",
    (reglab::ParamTable{
        reglab::p_int("covariance_neighbours", 20, 3, 200,
                      "nearest neighbours (the point itself included) whose covariance is each point's (small_gicp's "
                      "default)"),
        reglab::p_double("covariance_epsilon", 1e-3, 1e-6, 1.0,
                         "the regularised covariance's eigenvalue along the normal, the others 1 (the paper's epsilon)"),
        reglab::p_enum("covariance_from", "auto", {"auto", "neighbours"},
                       "auto: a point with a normal takes I - (1 - epsilon) n n^T (the same regularised "
                       "covariance, from the normal's neighbourhood; no neighbour search), the others as neighbours; "
                       "neighbours: every point from its covariance_neighbours nearest neighbours")}))
