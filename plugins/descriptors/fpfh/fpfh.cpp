// Fast Point Feature Histograms (Rusu et al. 2009; PCL FPFHEstimationOMP):
// 33-bin histograms of the angles between normals around each key point,
// computed over the whole frame as search surface.
#include <pcl/features/fpfh_omp.h>
#include <pcl/search/kdtree.h>
#include <spdlog/spdlog.h>

#include "reglab/plugin.hpp"
#include "reglab/support/support.hpp"

namespace {

class Fpfh : public reglab::Descriptor {
 public:
  explicit Fpfh(const reglab::Params& p) : p_(p) {}

  reglab::Descriptors describe(const reglab::Frame& frame, const reglab::Keypoints& kp) const override {
    reglab::Descriptors d;
    d.data = Eigen::MatrixXf::Zero(33, static_cast<long>(kp.size()));
    d.valid.assign(kp.size(), false);
    if (kp.size() == 0) return d;
    reglab::support::require_points(frame, 1, "fpfh");
    const double radius = reglab::support::length_m(p_, "radius", frame, "fpfh");
    const auto surface = reglab::support::surface_with_normals(frame, "fpfh");
    if (surface->empty()) return d;
    const auto keypoints = reglab::support::keypoint_cloud(kp);
    pcl::FPFHEstimationOMP<reglab::Point, reglab::Point, pcl::FPFHSignature33> est(
        static_cast<unsigned>(reglab::support::threads(p_.integer("threads"))));
    est.setInputCloud(keypoints);
    est.setSearchSurface(surface);
    est.setInputNormals(surface);
    est.setSearchMethod(std::make_shared<pcl::search::KdTree<reglab::Point>>());
    est.setRadiusSearch(radius);
    pcl::PointCloud<pcl::FPFHSignature33> out;
    est.compute(out);
    size_t invalid = 0;
    for (size_t i = 0; i < out.size() && i < kp.size(); ++i) {
      Eigen::Map<const Eigen::VectorXf> h(out[i].histogram, 33);
      const bool ok = h.allFinite() && h.squaredNorm() > 0;
      d.valid[i] = ok;
      if (ok)
        d.data.col(static_cast<long>(i)) = h;
      else
        ++invalid;
    }
    if (invalid)
      spdlog::info("fpfh: {} of {} key points have too few neighbours within {:.4f} m and are marked invalid", invalid,
                   kp.size(), radius);
    return d;
  }

 private:
  reglab::Params p_;
};

}  // namespace

REGLAB_PLUGIN(Fpfh, "fpfh", "1.0.0", "Fast Point Feature Histograms, 33 bins (Rusu 2009, PCL FPFHEstimationOMP)",
              {reglab::p_length("radius", "5res", 1e-4, 10.0, "feature radius (must exceed the normals radius)"),
               reglab::p_int("threads", 0, 0, 1024, "OpenMP threads (0 = this run's share of the thread budget)")})
