// Signature of Histograms of OrienTations (Tombari, Salti & Di Stefano 2010;
// PCL SHOTEstimationOMP, 352 floats) and its colour variant SHOT-colour
// (Tombari et al. 2011; PCL SHOTColorEstimationOMP, 1344 floats): histograms of
// normal angles (and CIELab colour differences) in 32 spatial sectors of a
// repeatable local reference frame (LRF), over the whole frame as search surface.
//
// The LRFs are computed here, before the descriptor, so that key points whose
// LRF is invalid (too few neighbours, degenerate scatter) are left out of PCL's
// descriptor loop: PCL would otherwise print one warning per such point. They
// are marked invalid with a zero column and counted in a single log line.
#include <pcl/features/shot_lrf_omp.h>
#include <pcl/features/shot_omp.h>
#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/search/kdtree.h>
#include <spdlog/spdlog.h>

#include <cmath>

#include "reglab/plugin.hpp"
#include "reglab/support/support.hpp"

namespace {

// PCL's computePointSHOT refuses (with a warning) neighbourhoods smaller than this.
constexpr size_t kMinNeighbours = 5;

bool finite_lrf(const pcl::ReferenceFrame& rf) {
  for (int i = 0; i < 9; ++i)
    if (!std::isfinite(rf.rf[i])) return false;
  return true;
}

class Shot : public reglab::Descriptor {
 public:
  explicit Shot(const reglab::Params& p)
      : radius_(p.length("radius")), lrf_radius_(p.length("lrf_radius")), colour_mode_(p.str("color")),
        threads_(p.integer("threads")) {}

  reglab::Descriptors describe(const reglab::Frame& frame, const reglab::Keypoints& kp) const override {
    // "auto": SHOT-colour when the frame has colour, plain SHOT when it has none
    const bool color = colour_mode_ == "true" || (colour_mode_ == "auto" && reglab::has_colour(*frame.cloud));
    const long dim = color ? 1344 : 352;
    reglab::Descriptors d;
    d.data = Eigen::MatrixXf::Zero(dim, static_cast<long>(kp.size()));
    d.valid.assign(kp.size(), false);
    if (kp.size() == 0) return d;
    reglab::support::require_points(frame, 1, "shot");
    if (color && !reglab::has_colour(*frame.cloud))
      throw reglab::InputError("shot: color: true but frame '" + frame.id + "' has no colour (every point is black)",
                               "use color: false (or auto: colour when the cloud has it) or a coloured cloud");
    const double radius = reglab::support::length_m(radius_, "radius", frame, "shot");
    double lrf_radius = reglab::support::length_m(lrf_radius_, "lrf_radius", frame, "shot");
    if (!(lrf_radius > 0)) lrf_radius = radius;
    const unsigned nthreads = static_cast<unsigned>(reglab::support::threads(threads_));

    // The search surface: finite points with finite normals (PCL warns per point
    // about NaN normals in a neighbourhood, and they carry no information).
    const auto surface = reglab::support::surface_with_normals(frame, "shot");
    if (surface->size() < kMinNeighbours) {
      spdlog::info("shot: frame '{}' has {} points with normals; all {} key points are marked invalid", frame.id,
                   surface->size(), kp.size());
      return d;
    }

    const auto keypoints = reglab::support::keypoint_cloud(kp);

    auto tree = std::make_shared<pcl::search::KdTree<reglab::Point>>();
    tree->setInputCloud(surface);

    // Local reference frames, as PCL's SHOT would compute them itself (PCL's
    // LRF estimator reports invalid frames as NaN without printing anything).
    auto finite = std::make_shared<pcl::Indices>();
    for (size_t i = 0; i < kp.size(); ++i)
      if (kp.positions[i].allFinite()) finite->push_back(static_cast<int>(i));
    pcl::SHOTLocalReferenceFrameEstimationOMP<reglab::Point, pcl::ReferenceFrame> lrf_est;
    lrf_est.setNumberOfThreads(nthreads);
    lrf_est.setInputCloud(keypoints);
    lrf_est.setIndices(finite);
    lrf_est.setSearchSurface(surface);
    lrf_est.setSearchMethod(tree);
    lrf_est.setRadiusSearch(lrf_radius);
    pcl::PointCloud<pcl::ReferenceFrame> frames;
    if (!finite->empty()) lrf_est.compute(frames);

    // Key points SHOT can describe: finite position, valid LRF, enough neighbours.
    auto usable = std::make_shared<pcl::Indices>();
    auto usable_frames = std::make_shared<pcl::PointCloud<pcl::ReferenceFrame>>();
    size_t bad_lrf = 0, sparse = 0;
    {
      pcl::Indices nn;
      std::vector<float> d2;
      bad_lrf = kp.size() - finite->size();
      for (size_t n = 0; n < finite->size(); ++n) {
        const int i = (*finite)[n];
        if (n >= frames.size() || !finite_lrf(frames[n])) {
          ++bad_lrf;
          continue;
        }
        if (tree->radiusSearch((*keypoints)[static_cast<size_t>(i)], radius, nn, d2) <
            static_cast<int>(kMinNeighbours)) {
          ++sparse;
          continue;
        }
        usable->push_back(i);
        usable_frames->push_back(frames[n]);
      }
    }

    size_t non_finite = 0;
    if (!usable->empty()) {
      auto run = [&](auto& est, auto& out) {
        est.setNumberOfThreads(nthreads);
        est.setInputCloud(keypoints);
        est.setIndices(usable);
        est.setSearchSurface(surface);
        est.setInputNormals(surface);
        est.setSearchMethod(tree);
        est.setRadiusSearch(radius);
        est.setLRFRadius(lrf_radius);
        est.setInputReferenceFrames(usable_frames);
        est.compute(out);
        for (size_t n = 0; n < out.size() && n < usable->size(); ++n) {
          const auto i = static_cast<long>((*usable)[n]);
          Eigen::Map<const Eigen::VectorXf> h(out[n].descriptor, dim);
          const bool ok = h.allFinite() && h.squaredNorm() > 0;
          if (ok) {
            d.data.col(i) = h;
            d.valid[static_cast<size_t>(i)] = true;
          } else {
            ++non_finite;
          }
        }
      };
      if (color) {
        pcl::SHOTColorEstimationOMP<reglab::Point, reglab::Point, pcl::SHOT1344, pcl::ReferenceFrame> est;
        pcl::PointCloud<pcl::SHOT1344> out;
        run(est, out);
      } else {
        pcl::SHOTEstimationOMP<reglab::Point, reglab::Point, pcl::SHOT352, pcl::ReferenceFrame> est;
        pcl::PointCloud<pcl::SHOT352> out;
        run(est, out);
      }
    }
    const size_t invalid = bad_lrf + sparse + non_finite;
    if (invalid)
      spdlog::info(
          "shot: {} of {} key points marked invalid ({} without a valid local reference frame within {:.4f} m, {} with "
          "fewer than {} neighbours within {:.4f} m, {} empty descriptors)",
          invalid, kp.size(), bad_lrf, lrf_radius, sparse, kMinNeighbours, radius, non_finite);
    return d;
  }

 private:
  // the parameters, read once
  reglab::Length radius_, lrf_radius_;
  std::string colour_mode_;  // false, true or auto
  long long threads_;
};

}  // namespace

REGLAB_PLUGIN(Shot, "shot", "1.0.0",
              "Signature of Histograms of OrienTations, 352 floats, or SHOT-colour, 1344 (Tombari 2010/2011, PCL "
              "SHOTEstimationOMP)",
              {reglab::p_length("radius", "10res", 1e-4, 10.0,
                                "descriptor support radius; 10res is about 7.5 cm after a 1 cm voxel grid"),
               reglab::p_length("lrf_radius", "0", 0.0, 10.0, "local reference frame radius (0 = same as radius)"),
               reglab::p_enum("color", "false", {"false", "true", "auto"},
                              "SHOT-colour (1344 floats, adds CIELab colour): true needs a coloured cloud; auto uses "
                              "colour when the frame has it (both frames of a pair must agree)"),
               reglab::p_int("threads", 0, 0, 1024, "OpenMP threads (0 = this run's share of the thread budget)")})
