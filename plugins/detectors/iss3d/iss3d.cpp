// Intrinsic Shape Signatures key points (Zhong 2009; PCL ISSKeypoint3D): points
// whose neighbourhood scatter has three well separated eigenvalues, kept where
// the smallest eigenvalue is a local maximum.
#include <pcl/keypoints/iss_3d.h>
#include <pcl/search/kdtree.h>

#include "reglab/plugin.hpp"
#include "reglab/support/support.hpp"

namespace {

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
    pcl::ISSKeypoint3D<reglab::Point, pcl::PointXYZ, reglab::Point> iss;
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
