// Intrinsic Shape Signatures key points (Zhong 2009; PCL ISSKeypoint3D): points
// whose neighbourhood scatter has three well separated eigenvalues, kept where
// the smallest eigenvalue is a local maximum.
#include <pcl/keypoints/iss_3d.h>
#include <pcl/search/kdtree.h>

#include <cmath>

#include "reglab/plugin.hpp"
#include "reglab/support/support.hpp"

namespace {

// PCL's ISSKeypoint3D with its detection loop replaced: PCL 1.13 keeps each
// point's eigenvalue ratios in a per-thread scratch vector and copies it out even
// for points it skipped (a negative smallest eigenvalue, a border point), and
// leaves the slot of a skipped point uninitialised: such a point inherits the
// values of whatever point the same thread saw last, or heap garbage. Which point
// that is depends on how OpenMP splits the loop, so the key point set changed
// with the thread count. Here every point's values are computed or set to "not
// salient" on their own; the criteria are PCL's (same scatter matrix, same
// thresholds, same non-maximum suppression), so results equal PCL's one-thread
// results where PCL's are well defined.
class DeterministicIss : public pcl::ISSKeypoint3D<reglab::Point, pcl::PointXYZ, reglab::Point> {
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
    // The smallest eigenvalue of salient points, 0 for every other point.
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
    // in index order, not in the order threads finish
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

class Iss3d : public reglab::Detector {
 public:
  explicit Iss3d(const reglab::Params& p) : p_(p) {}

  reglab::Keypoints detect(const reglab::Frame& frame) const override {
    reglab::support::require_points(frame, 1, "iss3d");
    const auto view = reglab::support::finite_view(frame);
    if (view.cloud->size() < static_cast<size_t>(p_.integer("min_neighbors"))) return {};
    const double salient = reglab::support::length_m(p_, "salient_radius", frame, "iss3d");
    const double non_max = reglab::support::length_m(p_, "non_max_radius", frame, "iss3d");
    const double border = reglab::support::length_m(p_, "border_radius", frame, "iss3d");
    auto tree = std::make_shared<pcl::search::KdTree<reglab::Point>>();
    DeterministicIss iss;
    iss.setInputCloud(view.cloud);
    iss.setSearchMethod(tree);
    iss.setSalientRadius(salient);
    iss.setNonMaxRadius(non_max);
    iss.setThreshold21(p_.real("gamma_21"));
    iss.setThreshold32(p_.real("gamma_32"));
    iss.setMinNeighbors(static_cast<int>(p_.integer("min_neighbors")));
    iss.setNumberOfThreads(static_cast<unsigned>(reglab::support::threads(p_.integer("threads"))));
    if (border > 0) {
      // border detection needs normals and compares angles between neighbours
      auto with_n = reglab::support::with_normals(frame, "iss3d");
      auto normals = std::make_shared<reglab::Cloud>();
      for (int i : view.original) normals->push_back((*with_n)[static_cast<size_t>(i)]);
      iss.setNormals(normals);
      iss.setBorderRadius(border);
      iss.setAngleThreshold(static_cast<float>(p_.angle("angle_threshold")));
    }
    pcl::PointCloud<pcl::PointXYZ> out;
    iss.compute(out);
    const auto indices = iss.getKeypointsIndices();
    std::vector<int> original;
    std::vector<float> scores;
    // Score: the smallest eigenvalue of the scatter matrix (ISS saliency).
    std::vector<int> nn;
    std::vector<float> d2;
    for (int i : indices->indices) {
      original.push_back(view.original[static_cast<size_t>(i)]);
      float score = 0;
      if (tree->radiusSearch((*view.cloud)[static_cast<size_t>(i)], salient, nn, d2) >= 3) {
        Eigen::Vector3d mean = Eigen::Vector3d::Zero();
        for (int j : nn) mean += (*view.cloud)[static_cast<size_t>(j)].getVector3fMap().cast<double>();
        mean /= static_cast<double>(nn.size());
        Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
        for (int j : nn) {
          const Eigen::Vector3d d = (*view.cloud)[static_cast<size_t>(j)].getVector3fMap().cast<double>() - mean;
          cov += d * d.transpose();
        }
        cov /= static_cast<double>(nn.size());
        score = static_cast<float>(Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(cov, Eigen::EigenvaluesOnly)
                                       .eigenvalues()(0));
      }
      scores.push_back(score);
    }
    return reglab::support::keypoints_from_indices(frame, original, scores);
  }

 private:
  reglab::Params p_;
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
