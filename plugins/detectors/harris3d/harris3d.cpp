// 3D Harris corners (PCL HarrisKeypoint3D, after Sipiran & Bustos 2011): the
// covariance of the surface normals in a neighbourhood replaces the image
// gradient covariance of the 2D Harris detector; corners are where normals
// vary in every direction.
#define PCL_NO_PRECOMPILE  // PCL's templates from their headers: no libpcl_* to load (see voxel_grid.cpp)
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

// The parameters, read once when the plugin is built (a misspelt name fails then,
// not on the branch that reads it); lengths stay Lengths, resolved per frame.
// the least response a relative threshold keeps (see detect)
constexpr float kRelativeFloor = 1e-6f;

struct HarrisSettings {
  Harris::ResponseMethod method;
  reglab::Length radius, normal_radius;
  double threshold;          // absolute minimum response; < 0: relative (response_quantile)
  double response_quantile;  // with threshold < 0: the local maxima kept are those above this quantile
  bool non_max_suppression, refine;
  long long threads;
  explicit HarrisSettings(const reglab::Params& p)
      : method(method_of(p.str("method"))),
        radius(p.length("radius")),
        normal_radius(p.length("normal_radius")),
        threshold(p.real("threshold")),
        response_quantile(p.real("response_quantile")),
        non_max_suppression(p.boolean("non_max_suppression")),
        refine(p.boolean("refine")),
        threads(p.integer("threads")) {}
};

class Harris3d : public reglab::Detector {
 public:
  explicit Harris3d(const reglab::Params& p) : s_(p) {}

  reglab::Keypoints detect(const reglab::Frame& frame) const override {
    reglab::support::require_points(frame, 1, "harris3d");
    const double radius = reglab::support::length_m(s_.radius, "radius", frame, "harris3d");
    const double normal_radius = reglab::support::length_m(s_.normal_radius, "normal_radius", frame, "harris3d");
    const int nthreads = reglab::support::threads(s_.threads);

    // Normals of the frame (or estimated once); HarrisKeypoint3D would otherwise
    // estimate them itself with its own radius and a single thread.
    const reglab::Frame with_n = reglab::support::frame_with_normals(frame, normal_radius, nthreads, "harris3d");
    // The finite points carry their normals; PCL needs a dense cloud for its tree.
    const auto view = reglab::support::finite_view(with_n);
    if (view.cloud->size() < 5) return {};
    reglab::Cloud::ConstPtr input = view.cloud;
    if (s_.method == Harris::CURVATURE)
      input = reglab::support::with_curvature(
          view.cloud, normal_radius > 0 ? normal_radius : 3 * reglab::cloud_resolution(frame), nthreads, "harris3d");

    // Relative threshold: PCL keeps every positive local maximum (a response of 0,
    // a plane without noise, is nobody's key point), and the quantile of their
    // responses below decides; an absolute threshold is PCL's own, as given.
    const bool relative = s_.threshold < 0;
    const float pcl_threshold = relative ? std::numeric_limits<float>::min() : static_cast<float>(s_.threshold);
    Harris harris(s_.method, static_cast<float>(radius), pcl_threshold);
    harris.setInputCloud(input);
    harris.setNormals(input);
    harris.setSearchMethod(std::make_shared<pcl::search::KdTree<reglab::Point>>());
    harris.setNonMaxSupression(s_.non_max_suppression);
    harris.setRefine(s_.refine);
    harris.setNumberOfThreads(static_cast<unsigned>(nthreads));
    pcl::PointCloud<pcl::PointXYZI> out;
    harris.compute(out);
    const auto indices = harris.getKeypointsIndices();

    // PCL's non-maximum suppression collects key points in thread order; refined
    // positions leave the surface. Both are fixed by snapping: every refined corner
    // becomes the nearest cloud point within radius (a refinement that left the
    // neighbourhood, from a near-singular normal system, keeps its unrefined
    // point), the best score wins when two land on one point, sorted by index.
    const bool moved = s_.refine && s_.non_max_suppression;
    std::vector<float> all;
    if (relative)
      for (const auto& q : out)
        if (std::isfinite(q.intensity) && q.intensity >= pcl_threshold) all.push_back(q.intensity);
    // relative: strictly above the quantile, so a plateau of equal responses (the
    // planes of a noise-free cloud, each point its own maximum) is not kept whole
    // and never below kRelativeFloor: the maxima of a noise-free synthetic scene's
    // planes are rounding noise, orders below the real scans' (their 10 % quantile
    // is 1.4e-6 to 3.8e-6 on the mOSD tabletops: build/bin/detector_counts)
    const float threshold =
        relative ? std::max(kRelativeFloor, reglab::support::quantile(all, s_.response_quantile)) : pcl_threshold;
    const auto kept = [&](float r) { return relative ? r > threshold : r >= threshold; };
    const Eigen::Vector3f nowhere = Eigen::Vector3f::Constant(std::numeric_limits<float>::quiet_NaN());
    std::vector<Eigen::Vector3f> positions;
    std::vector<float> responses;
    std::vector<int> unrefined;
    for (size_t k = 0; k < out.size(); ++k) {
      const pcl::PointXYZI& q = out[k];
      if (!std::isfinite(q.intensity) || !kept(q.intensity)) continue;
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
  HarrisSettings s_;
};

}  // namespace

REGLAB_PLUGIN(Harris3d, "harris3d", "1.0.0", "3D Harris corners on normal covariance (PCL HarrisKeypoint3D)",
              {reglab::p_enum("method", "HARRIS", {"HARRIS", "NOBLE", "LOWE", "TOMASI", "CURVATURE"},
                              "corner response: det-k*trace^2, det/trace, det/trace^2, smallest eigenvalue, curvature"),
               reglab::p_length("radius", "5res", 1e-4, 10.0, "neighbourhood of the response and of the non-maximum suppression"),
               reglab::p_double("threshold", -1.0, -1.0, 1.0,
                                "minimum response of a key point (PCL: 0); -1 = relative to the cloud: see response_quantile"),
               reglab::p_double("response_quantile", 0.1, 0.0, 1.0,
                                "with threshold -1: keep the local maxima whose response exceeds this quantile of all local maxima's"),
               reglab::p_bool("non_max_suppression", true, "keep only local maxima of the response within radius"),
               reglab::p_bool("refine", true, "move corners to the least-squares intersection of tangent planes, then snap to the nearest cloud point"),
               reglab::p_length("normal_radius", "0", 0.0, 10.0, "re-estimate normals with this radius (0 = the frame's normals, or 3res when it has none)"),
               reglab::p_int("threads", 0, 0, 1024, "OpenMP threads (0 = this run's share of the thread budget)")})
