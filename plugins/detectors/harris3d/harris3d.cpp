// 3D Harris corners (PCL HarrisKeypoint3D, after Sipiran & Bustos 2011): the
// covariance of the surface normals in a neighbourhood replaces the image
// gradient covariance of the 2D Harris detector; corners are where normals
// vary in every direction.
#include <pcl/keypoints/harris_3d.h>
#include <pcl/search/kdtree.h>

#include <algorithm>
#include <cmath>
#include <map>

#include "reglab/plugin.hpp"
#include "reglab/support/support.hpp"

namespace {

using Harris = pcl::HarrisKeypoint3D<reglab::Point, pcl::PointXYZI, reglab::Point>;

Harris::ResponseMethod method_of(const std::string& name) {
  if (name == "NOBLE") return Harris::NOBLE;
  if (name == "LOWE") return Harris::LOWE;
  if (name == "TOMASI") return Harris::TOMASI;
  if (name == "CURVATURE") return Harris::CURVATURE;
  return Harris::HARRIS;
}

class Harris3d : public reglab::Detector {
 public:
  explicit Harris3d(const reglab::Params& p) : p_(p) {}

  reglab::Keypoints detect(const reglab::Frame& frame) const override {
    reglab::support::require_points(frame, 1, "harris3d");
    const double radius = reglab::support::length_m(p_, "radius", frame, "harris3d");
    const double normal_radius = reglab::support::length_m(p_, "normal_radius", frame, "harris3d");
    const int nthreads = reglab::support::threads(p_.integer("threads"));

    // Normals of the frame (or estimated once); HarrisKeypoint3D would otherwise
    // estimate them itself with its own radius and a single thread.
    const reglab::Frame with_n = reglab::support::frame_with_normals(frame, normal_radius, nthreads, "harris3d");
    // The finite points carry their normals; PCL needs a dense cloud for its tree.
    const auto view = reglab::support::finite_view(with_n);
    if (view.cloud->size() < 5) return {};
    if (method_of(p_.str("method")) == Harris::CURVATURE) {
      // Normals from a generator or a mesh may come without curvature (all zero);
      // the CURVATURE response would then be flat everywhere.
      float max_curvature = 0;
      for (const auto& q : *view.cloud)
        if (std::isfinite(q.curvature)) max_curvature = std::max(max_curvature, q.curvature);
      if (max_curvature <= 0) {
        reglab::support::warn_once("harris3d.curvature",
                                   "harris3d: method CURVATURE and the cloud's normals carry no curvature: "
                                   "re-estimating normals (radius 3res, or normal_radius when given)");
        const double r = normal_radius > 0 ? normal_radius : 3 * reglab::cloud_resolution(frame);
        reglab::support::estimate_normals(*view.cloud, r, 0, nthreads);
      }
    }

    auto tree = std::make_shared<pcl::search::KdTree<reglab::Point>>();
    Harris harris(method_of(p_.str("method")), static_cast<float>(radius), static_cast<float>(p_.real("threshold")));
    harris.setInputCloud(view.cloud);
    harris.setNormals(view.cloud);
    harris.setSearchMethod(tree);
    harris.setNonMaxSupression(p_.boolean("non_max_suppression"));
    harris.setRefine(p_.boolean("refine"));
    harris.setNumberOfThreads(static_cast<unsigned>(nthreads));
    pcl::PointCloud<pcl::PointXYZI> out;
    harris.compute(out);
    const auto indices = harris.getKeypointsIndices();

    // PCL's non-maximum suppression collects key points in thread order; refined
    // positions leave the surface. Both are fixed below: every key point becomes
    // the nearest finite cloud point (the best score wins when two land on one),
    // sorted by index so that results do not depend on the thread count.
    const bool moved = p_.boolean("refine") && p_.boolean("non_max_suppression");
    const float threshold = static_cast<float>(p_.real("threshold"));
    std::map<int, float> best;  // view index -> score
    std::vector<int> nn(1);
    std::vector<float> d2(1);
    for (size_t k = 0; k < out.size(); ++k) {
      const pcl::PointXYZI& q = out[k];
      if (!std::isfinite(q.intensity) || q.intensity < threshold) continue;
      int idx = k < indices->indices.size() ? indices->indices[k] : -1;
      if (moved && std::isfinite(q.x) && std::isfinite(q.y) && std::isfinite(q.z)) {
        reglab::Point s;
        s.x = q.x;
        s.y = q.y;
        s.z = q.z;
        // A refinement that left the neighbourhood (near-singular normal system)
        // keeps the unrefined point.
        if (tree->nearestKSearch(s, 1, nn, d2) == 1 && d2[0] <= radius * radius) idx = nn[0];
      }
      if (idx < 0 || static_cast<size_t>(idx) >= view.original.size()) continue;
      auto it = best.find(idx);
      if (it == best.end())
        best.emplace(idx, q.intensity);
      else
        it->second = std::max(it->second, q.intensity);
    }
    std::vector<int> original;
    std::vector<float> scores;
    original.reserve(best.size());
    scores.reserve(best.size());
    for (const auto& [idx, score] : best) {
      original.push_back(view.original[static_cast<size_t>(idx)]);
      scores.push_back(score);
    }
    return reglab::support::keypoints_from_indices(frame, original, scores);
  }

 private:
  reglab::Params p_;
};

}  // namespace

REGLAB_PLUGIN(Harris3d, "harris3d", "1.0.0", "3D Harris corners on normal covariance (PCL HarrisKeypoint3D)",
              {reglab::p_enum("method", "HARRIS", {"HARRIS", "NOBLE", "LOWE", "TOMASI", "CURVATURE"},
                              "corner response: det-k*trace^2, det/trace, det/trace^2, smallest eigenvalue, curvature"),
               reglab::p_length("radius", "5res", 1e-4, 10.0, "neighbourhood of the response and of the non-maximum suppression"),
               reglab::p_double("threshold", 1e-3, 0.0, 1.0, "minimum response of a key point (PCL: 0)"),
               reglab::p_bool("non_max_suppression", true, "keep only local maxima of the response within radius"),
               reglab::p_bool("refine", true, "move corners to the least-squares intersection of tangent planes, then snap to the nearest cloud point"),
               reglab::p_length("normal_radius", "0", 0.0, 10.0, "re-estimate normals with this radius (0 = the frame's normals, or 3res when it has none)"),
               reglab::p_int("threads", 0, 0, 1024, "OpenMP threads (0 = this run's share of the thread budget)")})
