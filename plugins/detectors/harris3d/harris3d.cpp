// 3D Harris corners (PCL HarrisKeypoint3D, after Sipiran & Bustos 2011): the
// covariance of the surface normals in a neighbourhood replaces the image
// gradient covariance of the 2D Harris detector; corners are where normals
// vary in every direction.
#include <pcl/keypoints/harris_3d.h>
#include <pcl/search/kdtree.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "reglab/plugin.hpp"
#include "reglab/support/detectors.hpp"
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
    reglab::Cloud::ConstPtr input = view.cloud;
    if (method_of(p_.str("method")) == Harris::CURVATURE)
      input = reglab::support::with_curvature(
          view.cloud, normal_radius > 0 ? normal_radius : 3 * reglab::cloud_resolution(frame), nthreads, "harris3d");

    Harris harris(method_of(p_.str("method")), static_cast<float>(radius), static_cast<float>(p_.real("threshold")));
    harris.setInputCloud(input);
    harris.setNormals(input);
    harris.setSearchMethod(std::make_shared<pcl::search::KdTree<reglab::Point>>());
    harris.setNonMaxSupression(p_.boolean("non_max_suppression"));
    harris.setRefine(p_.boolean("refine"));
    harris.setNumberOfThreads(static_cast<unsigned>(nthreads));
    pcl::PointCloud<pcl::PointXYZI> out;
    harris.compute(out);
    const auto indices = harris.getKeypointsIndices();

    // PCL's non-maximum suppression collects key points in thread order; refined
    // positions leave the surface. Both are fixed by snapping: every refined corner
    // becomes the nearest cloud point within radius (a refinement that left the
    // neighbourhood, from a near-singular normal system, keeps its unrefined
    // point), the best score wins when two land on one point, sorted by index.
    const bool moved = p_.boolean("refine") && p_.boolean("non_max_suppression");
    const float threshold = static_cast<float>(p_.real("threshold"));
    const Eigen::Vector3f nowhere = Eigen::Vector3f::Constant(std::numeric_limits<float>::quiet_NaN());
    std::vector<Eigen::Vector3f> positions;
    std::vector<float> responses;
    std::vector<int> unrefined;
    for (size_t k = 0; k < out.size(); ++k) {
      const pcl::PointXYZI& q = out[k];
      if (!std::isfinite(q.intensity) || q.intensity < threshold) continue;
      positions.push_back(moved ? q.getVector3fMap() : nowhere);
      responses.push_back(q.intensity);
      unrefined.push_back(k < indices->indices.size() ? indices->indices[k] : -1);
    }
    const auto snapped = reglab::support::snap_to_cloud(*input, positions, responses, reglab::support::SnapTie::MaxScore,
                                                        radius, unrefined, nthreads);
    std::vector<int> original;
    original.reserve(snapped.index.size());
    for (int idx : snapped.index) original.push_back(view.original[static_cast<size_t>(idx)]);
    const std::vector<float>& scores = snapped.score;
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
