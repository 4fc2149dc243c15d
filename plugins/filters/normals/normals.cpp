// Surface normals and curvature by PCA of each point's neighbourhood (PCL
// NormalEstimationOMP), oriented towards the sensor origin.
#include "reglab/plugin.hpp"
#include "reglab/support/support.hpp"

namespace {

class Normals : public reglab::Filter {
 public:
  explicit Normals(const reglab::Params& p)
      : radius_(p.length("radius")), k_(static_cast<int>(p.integer("k"))), threads_(p.integer("threads")) {}

  reglab::Frame apply(const reglab::Frame& frame) const override {
    reglab::support::require_points(frame, 3, "normals");
    const double radius = k_ > 0 ? 0.0 : reglab::support::length_m(radius_, "radius", frame, "normals");
    // keeps the cloud's layout (organized clouds stay organized; NaN points get NaN normals)
    auto cloud = std::make_shared<reglab::Cloud>(*frame.cloud);
    reglab::support::estimate_normals(*cloud, radius, k_, reglab::support::threads(threads_));
    return reglab::support::with_filtered_cloud(frame, cloud);
  }

 private:
  // the parameters, read once
  reglab::Length radius_;
  int k_;
  long long threads_;
};

}  // namespace

REGLAB_PLUGIN(Normals, "normals", "1.0.0", "Normals and curvature by local PCA (PCL NormalEstimationOMP)",
              {reglab::p_length("radius", "3res", 1e-4, 10.0, "neighbourhood radius"),
               reglab::p_int("k", 0, 0, 1000, "use the k nearest neighbours instead of a radius (0 = use radius)"),
               reglab::p_int("threads", 0, 0, 1024, "OpenMP threads (0 = this run's share of the thread budget)")})
