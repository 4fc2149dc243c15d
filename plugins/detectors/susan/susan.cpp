// SUSAN key points in 3D (PCL SUSANKeypoint, after Smith & Brady 1997): the
// "USAN" of a point is the part of its neighbourhood that looks like it (normal
// within an angle, or colour within a threshold); corners are points whose USAN
// covers less than half of the neighbourhood, the smaller the stronger.
//
// Two things PCL's defaults get wrong at Kinect scale, fixed here:
// - its intensity test compares colours, and a cloud without colour has every
//   point black, so every neighbour joins the USAN and nothing is ever found:
//   without colour the intensity test is switched off and normals decide alone;
// - its non-maximum suppression indexes the response cloud with indices of the
//   input cloud (reads past the end) and keeps minima of the response: it is
//   done here instead, keeping maxima of the response (smallest USAN).
#define PCL_NO_PRECOMPILE  // PCL's templates from their headers: no libpcl_* to load (see voxel_grid.cpp)
#include <pcl/keypoints/susan.h>
#include <pcl/search/kdtree.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>

#include "reglab/nearest.hpp"
#include "reglab/plugin.hpp"
#include "reglab/support/detectors.hpp"
#include "reglab/support/support.hpp"

namespace {

// PCL's normal test value 1 - n_i . n_j between the normals of every 4th point
// and of its neighbours within `radius`, at quantile q: the relative angular
// threshold (a fraction q of the cloud's neighbour pairs count as alike). Every
// 4th point bounds the cost at a quarter of SUSAN's own search; the order of the
// values is the points' order, so the result does not depend on the threads.
float relative_normal_threshold(const reglab::Cloud& cloud, double radius, double q, int threads) {
  std::vector<Eigen::Vector3f> queries;
  std::vector<size_t> which;
  for (size_t i = 0; i < cloud.size(); i += 4) {
    queries.push_back(cloud[i].getVector3fMap());
    which.push_back(i);
  }
  const reglab::NearestNeighbours index(cloud);
  const auto nn = index.neighbours(queries, radius, 0, threads);
  std::vector<float> values;
  for (size_t k = 0; k < which.size(); ++k) {
    const Eigen::Vector3f n0 = cloud[which[k]].getNormalVector3fMap();
    for (const int j : nn[k])
      if (static_cast<size_t>(j) != which[k])
        values.push_back(1.0f - n0.dot(cloud[static_cast<size_t>(j)].getNormalVector3fMap()));
  }
  return reglab::support::quantile(values, q);
}

// The parameters, read once when the plugin is built (a misspelt name fails then,
// not on the branch that reads it); lengths stay Lengths, resolved per frame.
struct SusanSettings {
  reglab::Length radius, distance_threshold, normal_radius;
  double angular_threshold;  // radians; 0: relative (angle_quantile)
  double angle_quantile;
  double intensity_threshold;
  bool nonmax, geometric_validation;
  long long threads;
  explicit SusanSettings(const reglab::Params& p)
      : radius(p.length("radius")),
        distance_threshold(p.length("distance_threshold")),
        normal_radius(p.length("normal_radius")),
        angular_threshold(p.angle("angular_threshold")),
        angle_quantile(p.real("angle_quantile")),
        intensity_threshold(p.real("intensity_threshold")),
        nonmax(p.boolean("nonmax")),
        geometric_validation(p.boolean("geometric_validation")),
        threads(p.integer("threads")) {}
};

class Susan : public reglab::Detector {
 public:
  explicit Susan(const reglab::Params& p) : s_(p) {}

  reglab::Keypoints detect(const reglab::Frame& frame) const override {
    reglab::support::require_points(frame, 1, "susan");
    const double radius = reglab::support::length_m(s_.radius, "radius", frame, "susan");
    const double distance = reglab::support::length_m(s_.distance_threshold, "distance_threshold", frame, "susan");
    const double normal_radius = reglab::support::length_m(s_.normal_radius, "normal_radius", frame, "susan");
    const int nthreads = reglab::support::threads(s_.threads);

    const reglab::Frame with_n = reglab::support::frame_with_normals(frame, normal_radius, nthreads, "susan");
    const auto view = reglab::support::finite_view(with_n);
    if (view.cloud->size() < 5) return {};

    // PCL's test is 1 - n_i . n_0 <= t; the parameter is the angle between normals.
    const float angular = s_.angular_threshold > 0
                              ? static_cast<float>(1.0 - std::cos(s_.angular_threshold))
                              : relative_normal_threshold(*view.cloud, radius, s_.angle_quantile, nthreads);
    const bool colour = reglab::has_colour(*frame.cloud) && s_.intensity_threshold >= 0;
    const float intensity = colour ? static_cast<float>(s_.intensity_threshold) : -1.0f;

    // The constructor is the only place that sets PCL's line tolerance of the
    // geometric validation (2 x distance threshold).
    pcl::SUSANKeypoint<reglab::Point, pcl::PointXYZI, reglab::Point> susan(
        static_cast<float>(radius), static_cast<float>(distance), angular, intensity);
    susan.setInputCloud(view.cloud);
    susan.setNormals(view.cloud);
    susan.setSearchMethod(std::make_shared<pcl::search::KdTree<reglab::Point>>());
    susan.setNonMaxSupression(false);
    susan.setGeometricValidation(s_.geometric_validation);
    susan.setNumberOfThreads(static_cast<unsigned>(nthreads));
    pcl::PointCloud<pcl::PointXYZI> response;
    susan.compute(response);

    // Response points are copies of input points: find their indices (with
    // duplicate points in the cloud the strongest response wins).
    std::vector<Eigen::Vector3f> positions;
    std::vector<float> strength;
    positions.reserve(response.size());
    strength.reserve(response.size());
    for (const auto& q : response) {
      positions.push_back(q.getVector3fMap());
      strength.push_back(q.intensity);
    }
    const auto snapped = reglab::support::snap_to_cloud(*view.cloud, positions, strength,
                                                        reglab::support::SnapTie::MaxScore, 0, {}, nthreads);
    const size_t m = snapped.index.size();
    std::vector<size_t> kept;
    if (!s_.nonmax) {
      for (size_t k = 0; k < m; ++k) kept.push_back(k);
    } else if (m > 0) {
      // A point is kept when no response within radius is larger; ties go to the
      // lower input index so plateaus give one key point, independent of order.
      auto rcloud = std::make_shared<reglab::Cloud>();
      for (int idx : snapped.index) rcloud->push_back((*view.cloud)[static_cast<size_t>(idx)]);
      pcl::search::KdTree<reglab::Point> rtree;
      rtree.setInputCloud(rcloud);
      std::vector<int> rn;
      std::vector<float> rd;
      for (size_t k = 0; k < m; ++k) {
        const float s = snapped.score[k];
        if (!(s > 0)) continue;
        rtree.radiusSearch((*rcloud)[k], radius, rn, rd);
        bool is_max = true;
        for (int j : rn) {
          const auto u = static_cast<size_t>(j);
          if (u == k) continue;
          // snapped.index ascends, so u < k is the lower input index
          if (snapped.score[u] > s || (snapped.score[u] == s && u < k)) {
            is_max = false;
            break;
          }
        }
        if (is_max) kept.push_back(k);
      }
    }

    std::vector<int> original;
    std::vector<float> scores;
    for (size_t k : kept) {
      original.push_back(view.original[static_cast<size_t>(snapped.index[k])]);
      scores.push_back(snapped.score[k]);
    }
    if (original.empty())
      reglab::support::warn_once(
          "susan.none",
          "susan: no key points on frame '" + frame.id + "' (" + std::to_string(view.cloud->size()) +
              " points; radius " + std::to_string(radius) + " m, angular_threshold " +
              std::to_string(std::acos(1.0 - angular) * 180.0 / M_PI) + " deg" +
              (s_.geometric_validation ? ", geometric_validation on" : "") +
              "): returning none. Lower angular_threshold, raise radius" +
              (s_.geometric_validation ? ", or set geometric_validation: false" : "") +
              " (further frames without key points are not reported)");
    return reglab::support::keypoints_from_indices(frame, original, scores);
  }

 private:
  SusanSettings s_;
};

}  // namespace

REGLAB_PLUGIN(Susan, "susan", "1.0.0", "SUSAN corners on normals (and colour) in 3D (PCL SUSANKeypoint)",
              {reglab::p_length("radius", "4res", 1e-4, 10.0, "neighbourhood of the USAN and of the non-maximum suppression"),
               reglab::p_length("distance_threshold", "1res", 0.0, 10.0,
                                "geometric validation: minimum nucleus-to-USAN-centroid distance (PCL: 1mm)"),
               reglab::p_angle("angular_threshold", "0deg", 0.0, 180.0,
                               "neighbours whose normal is within this angle join the USAN (PCL: 0.81deg); 0 = relative: see angle_quantile"),
               reglab::p_double("angle_quantile", 0.5, 0.0, 1.0,
                                "with angular_threshold 0: the angle is this quantile of the angles between neighbours' normals in the cloud"),
               reglab::p_double("intensity_threshold", -1.0, -1.0, 255.0,
                                "neighbours within this grey level (0-255) join the USAN (PCL: 7); -1 or no colour = off"),
               reglab::p_bool("nonmax", true, "keep only local maxima of the response within radius"),
               reglab::p_bool("geometric_validation", false, "keep only points whose USAN lies between nucleus and centroid"),
               reglab::p_length("normal_radius", "0", 0.0, 10.0, "re-estimate normals with this radius (0 = the frame's normals, or 3res when it has none)"),
               reglab::p_int("threads", 0, 0, 1024, "OpenMP threads for normal estimation (PCL's SUSAN loop is serial)")})
