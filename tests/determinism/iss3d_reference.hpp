#pragma once
// The ISS3D detector as the iss3d plugin computed it before its neighbour searches
// were batched (reglab 8c4f971): PCL's ISSKeypoint3D with its detection loop
// replaced by a deterministic one, every neighbourhood a per-point PCL k-d tree
// query, PCL's getScatterMatrix. Kept as the reference the batched plugin must
// equal bit for bit (tests/determinism) and as the "old" side of
// bench/iss3d_bench.cpp. `stock_pcl` runs PCL's own ISSKeypoint3D instead (its
// loop is well defined with one thread unless a point is skipped).
// PCL's ISS implementation calls omp_* without including omp.h (it used to come
// through Eigen, which reglab builds with EIGEN_DONT_PARALLELIZE)
#ifdef _OPENMP
#include <omp.h>
#endif
#include <pcl/keypoints/iss_3d.h>
#include <pcl/search/kdtree.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "reglab/types.hpp"

namespace reglab::test {

struct IssReference {
  double salient_radius = 0, non_max_radius = 0, border_radius = 0;
  double gamma_21 = 0.975, gamma_32 = 0.975;
  int min_neighbors = 5;
  float angle_threshold = static_cast<float>(M_PI / 2);
  int threads = 1;
  bool stock_pcl = false;
};

namespace detail {
class DeterministicIss : public pcl::ISSKeypoint3D<Point, pcl::PointXYZ, Point> {
 protected:
  void detectKeypoints(PointCloudOut& output) override {
    output.clear();
    const auto& input = *this->input_;
    const int n = static_cast<int>(input.size());
    const int nthreads = static_cast<int>(std::max(1u, this->threads_));
    std::vector<char> border(static_cast<size_t>(n), 0);
    if (this->border_radius_ > 0.0) {
      this->edge_points_ = this->getBoundaryPoints(*(this->input_->makeShared()), this->border_radius_,
                                                   this->angle_threshold_);
#pragma omp parallel for num_threads(nthreads) schedule(dynamic, 256)
      for (int i = 0; i < n; ++i) {
        if (!pcl::isFinite(input[static_cast<size_t>(i)])) continue;
        pcl::Indices nn;
        std::vector<float> d2;
        this->searchForNeighbors(i, this->border_radius_, nn, d2);
        for (const auto j : nn)
          if (this->edge_points_[j]) {
            border[static_cast<size_t>(i)] = 1;
            break;
          }
      }
    }
    std::vector<double> third(static_cast<size_t>(n), 0.0);
#pragma omp parallel for num_threads(nthreads) schedule(dynamic, 256)
    for (int i = 0; i < n; ++i) {
      if (border[static_cast<size_t>(i)] || !pcl::isFinite(input[static_cast<size_t>(i)])) continue;
      Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
      this->getScatterMatrix(i, cov);
      const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(cov, Eigen::EigenvaluesOnly);
      const double e1 = solver.eigenvalues()[2], e2 = solver.eigenvalues()[1], e3 = solver.eigenvalues()[0];
      if (!std::isfinite(e1) || !std::isfinite(e2) || !std::isfinite(e3) || e3 < 0) continue;
      if (e2 / e1 < this->gamma_21_ && e3 / e2 < this->gamma_32_) third[static_cast<size_t>(i)] = e3;
    }
    std::vector<char> is_max(static_cast<size_t>(n), 0);
#pragma omp parallel for num_threads(nthreads) schedule(dynamic, 256)
    for (int i = 0; i < n; ++i) {
      const double e = third[static_cast<size_t>(i)];
      if (!(e > 0.0)) continue;
      pcl::Indices nn;
      std::vector<float> d2;
      this->searchForNeighbors(i, this->non_max_radius_, nn, d2);
      if (static_cast<int>(nn.size()) < this->min_neighbors_) continue;
      bool max = true;
      for (const auto j : nn)
        if (e < third[static_cast<size_t>(j)]) {
          max = false;
          break;
        }
      is_max[static_cast<size_t>(i)] = max;
    }
    for (int i = 0; i < n; ++i)
      if (is_max[static_cast<size_t>(i)]) {
        pcl::PointXYZ p;
        p.getVector3fMap() = input[static_cast<size_t>(i)].getVector3fMap();
        output.push_back(p);
        this->keypoints_indices_->indices.push_back(i);
      }
    output.header = input.header;
    output.width = static_cast<uint32_t>(output.size());
    output.height = 1;
  }
};
}  // namespace detail

// Key points of `cloud` (all points finite; `cloud` also gives the normals when
// border_radius > 0), indices into it in increasing order, with the plugin's score.
inline Keypoints iss3d_reference(const Cloud::ConstPtr& cloud, const IssReference& s) {
  auto tree = std::make_shared<pcl::search::KdTree<Point>>();
  detail::DeterministicIss deterministic;
  pcl::ISSKeypoint3D<Point, pcl::PointXYZ, Point> stock;
  pcl::ISSKeypoint3D<Point, pcl::PointXYZ, Point>& iss = s.stock_pcl ? stock : deterministic;
  iss.setInputCloud(cloud);
  iss.setSearchMethod(tree);
  iss.setSalientRadius(s.salient_radius);
  iss.setNonMaxRadius(s.non_max_radius);
  iss.setThreshold21(s.gamma_21);
  iss.setThreshold32(s.gamma_32);
  iss.setMinNeighbors(s.min_neighbors);
  iss.setNumberOfThreads(static_cast<unsigned>(s.threads));
  if (s.border_radius > 0) {
    iss.setNormals(cloud);
    iss.setBorderRadius(s.border_radius);
    iss.setAngleThreshold(s.angle_threshold);
  }
  pcl::PointCloud<pcl::PointXYZ> out;
  iss.compute(out);
  std::vector<int> idx = iss.getKeypointsIndices()->indices;
  std::sort(idx.begin(), idx.end());
  Keypoints kp;
  std::vector<int> nn;
  std::vector<float> d2;
  for (int i : idx) {
    float score = 0;
    if (tree->radiusSearch((*cloud)[static_cast<size_t>(i)], s.salient_radius, nn, d2) >= 3) {
      Eigen::Vector3d mean = Eigen::Vector3d::Zero();
      for (int j : nn) mean += (*cloud)[static_cast<size_t>(j)].getVector3fMap().cast<double>();
      mean /= static_cast<double>(nn.size());
      Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
      for (int j : nn) {
        const Eigen::Vector3d d = (*cloud)[static_cast<size_t>(j)].getVector3fMap().cast<double>() - mean;
        cov += d * d.transpose();
      }
      cov /= static_cast<double>(nn.size());
      score = static_cast<float>(
          Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(cov, Eigen::EigenvaluesOnly).eigenvalues()(0));
    }
    kp.indices.push_back(i);
    kp.scores.push_back(score);
  }
  return kp;
}

}  // namespace reglab::test
