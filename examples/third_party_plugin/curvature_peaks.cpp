// Example third-party detector built on reglab's plugin kit (reglab::plugin_support,
// <reglab/support/...>): key points where the surface curvature is the largest
// within a radius and above a floor. The kit gives it the input checks, the
// normals and curvature, the finite points and deterministic key points.
#include <pcl/kdtree/kdtree_flann.h>

#include "reglab/cloud.hpp"
#include "reglab/plugin.hpp"
#include "reglab/support/detectors.hpp"
#include "reglab/support/support.hpp"

namespace {

constexpr const char* kName = "curvature_peaks";

class CurvaturePeaks : public reglab::Detector {
 public:
  // parameters read once, lengths kept as given ("4res" resolves per frame)
  explicit CurvaturePeaks(const reglab::Params& p)
      : radius_(p.length("radius")), min_curvature_(p.real("min_curvature")), threads_(p.integer("threads")) {}

  reglab::Keypoints detect(const reglab::Frame& frame) const override {
    reglab::support::require_points(frame, 1, kName);
    const double resolution = reglab::cloud_resolution(frame);
    const double radius = radius_.metres(resolution);
    const int threads = reglab::support::threads(threads_);
    // curvature from the frame's normals, re-estimated when they carry none
    reglab::Frame f = frame;
    f.cloud = reglab::support::with_curvature(reglab::support::with_normals(frame, kName), 3 * resolution, threads, kName);
    const reglab::support::FiniteView finite = reglab::support::finite_view(f);
    pcl::KdTreeFLANN<reglab::Point> tree;
    tree.setInputCloud(finite.cloud);
    std::vector<int> indices, neighbours;
    std::vector<float> scores, distances;
    const auto& c = *finite.cloud;
    for (size_t i = 0; i < c.size(); ++i) {
      const float k = c[i].curvature;
      if (!(k >= min_curvature_)) continue;
      tree.radiusSearch(c[i], radius, neighbours, distances);
      bool peak = true;  // ties go to the lower index, so the set does not depend on the search order
      for (int j : neighbours)
        if (c[j].curvature > k || (c[j].curvature == k && static_cast<size_t>(j) < i)) peak = false;
      if (peak) indices.push_back(finite.original[i]), scores.push_back(k);
    }
    return reglab::support::keypoints_from_indices(frame, indices, scores);
  }

 private:
  reglab::Length radius_;
  double min_curvature_;
  long long threads_;
};

}  // namespace

REGLAB_PLUGIN(CurvaturePeaks, kName, "1.0.0", "Curvature maxima within a radius (example on the plugin kit)",
              {reglab::p_length("radius", "4res", 0.0, 1.0, "neighbourhood a peak is the largest in"),
               reglab::p_double("min_curvature", 0.01, 0.0, 1.0 / 3.0, "smallest curvature (PCL's surface variation) kept"),
               reglab::p_int("threads", 0, 0, 4096, "threads for the normals (0 = this run's share)")})
