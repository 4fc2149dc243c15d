// 3D SIFT key points (PCL SIFTKeypoint, after Lowe 2004): extrema of a
// difference-of-Gaussians scale space of a scalar field over the points, with
// the cloud voxel-downsampled once per octave. The scalar field is the colour
// intensity when the cloud has colour, otherwise the surface curvature (PCL's
// PointNormal example) or the depth z (PCL's PointXYZ example).
#define PCL_NO_PRECOMPILE  // PCL's templates from their headers: no libpcl_* to load (see voxel_grid.cpp)
#include <pcl/keypoints/sift_keypoint.h>
#include <pcl/search/kdtree.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>

#include "reglab/plugin.hpp"
#include "reglab/support/detectors.hpp"
#include "reglab/support/support.hpp"

namespace {

enum class Field { Colour, Curvature, Z };

const char* to_string(Field f) {
  switch (f) {
    case Field::Colour: return "colour";
    case Field::Curvature: return "curvature";
    case Field::Z: return "z";
  }
  return "?";
}

// The parameters, read once when the plugin is built (a misspelt name fails then,
// not on the branch that reads it); min_scale stays a Length, resolved per frame.
struct SiftSettings {
  std::string intensity;  // auto, colour, curvature, z
  reglab::Length min_scale;
  int octaves, scales_per_octave;
  double min_contrast;  // < 0: the field's default
  long long threads;
  explicit SiftSettings(const reglab::Params& p)
      : intensity(p.str("intensity")),
        min_scale(p.length("min_scale")),
        octaves(static_cast<int>(p.integer("octaves"))),
        scales_per_octave(static_cast<int>(p.integer("scales_per_octave"))),
        min_contrast(p.real("min_contrast")),
        threads(p.integer("threads")) {}
};

class Sift3d : public reglab::Detector {
 public:
  explicit Sift3d(const reglab::Params& p) : s_(p) {}

  reglab::Keypoints detect(const reglab::Frame& frame) const override {
    reglab::support::require_points(frame, 1, "sift3d");
    const Field field = choose_field(frame);
    const double min_scale = reglab::support::length_m(s_.min_scale, "min_scale", frame, "sift3d");
    const int nthreads = reglab::support::threads(s_.threads);

    // PCL stops at an octave with fewer than 25 points; below that nothing is found.
    if (reglab::count_finite(*frame.cloud) < 25) return {};
    reglab::Frame source = frame;
    if (field == Field::Curvature) source.cloud = curvature_cloud(frame, nthreads);
    const auto view = reglab::support::finite_view(source);

    auto cloud = std::make_shared<pcl::PointCloud<pcl::PointXYZI>>();
    cloud->resize(view.cloud->size());
    for (size_t i = 0; i < view.cloud->size(); ++i) {
      const reglab::Point& q = (*view.cloud)[i];
      pcl::PointXYZI& o = (*cloud)[i];
      o.x = q.x;
      o.y = q.y;
      o.z = q.z;
      switch (field) {
        case Field::Colour: o.intensity = (0.299f * q.r + 0.587f * q.g + 0.114f * q.b) / 255.0f; break;
        case Field::Curvature: o.intensity = std::isfinite(q.curvature) ? q.curvature : 0.0f; break;
        case Field::Z: o.intensity = q.z; break;
      }
    }
    cloud->width = static_cast<uint32_t>(cloud->size());
    cloud->height = 1;
    cloud->is_dense = true;

    pcl::SIFTKeypoint<pcl::PointXYZI, pcl::PointWithScale> sift;
    sift.setInputCloud(cloud);
    sift.setSearchMethod(std::make_shared<pcl::search::KdTree<pcl::PointXYZI>>());
    sift.setScales(static_cast<float>(min_scale), s_.octaves, s_.scales_per_octave);
    sift.setMinimumContrast(static_cast<float>(contrast(field)));
    pcl::PointCloud<pcl::PointWithScale> out;
    sift.compute(out);

    // SIFT reports voxel centroids of its octaves, not cloud points: each becomes
    // the nearest finite point; when several land on one, the largest scale wins.
    std::vector<Eigen::Vector3f> positions;
    std::vector<float> scales;
    for (const auto& k : out)
      if (std::isfinite(k.scale)) {
        positions.push_back(k.getVector3fMap());
        scales.push_back(k.scale);
      }
    const auto snapped = reglab::support::snap_to_cloud(*view.cloud, positions, scales,
                                                        reglab::support::SnapTie::MaxScore, 0, {}, nthreads);
    std::vector<int> original;
    for (int idx : snapped.index) original.push_back(view.original[static_cast<size_t>(idx)]);
    const std::vector<float>& scores = snapped.score;
    spdlog::debug("sift3d: {} key points on {} ({} points, intensity {})", original.size(), frame.id,
                  cloud->size(), to_string(field));
    return reglab::support::keypoints_from_indices(frame, original, scores);
  }

 private:
  Field choose_field(const reglab::Frame& frame) const {
    const std::string& want = s_.intensity;
    if (want == "colour") {
      if (!reglab::has_colour(*frame.cloud))
        throw reglab::InputError("sift3d: intensity: colour, but frame '" + frame.id + "' has no colour (all black)",
                                 "use intensity: curvature (or z, or auto) for clouds without colour");
      return Field::Colour;
    }
    if (want == "curvature") return Field::Curvature;
    if (want == "z") return Field::Z;
    return reglab::has_colour(*frame.cloud) ? Field::Colour : Field::Curvature;
  }

  // min_contrast < 0 selects a default per field: the fields live on different
  // scales (colour in [0, 1], curvature in [0, 1/3], z in metres).
  double contrast(Field field) const {
    const double c = s_.min_contrast;
    if (c >= 0) return c;
    switch (field) {
      case Field::Colour: return 0.01;
      case Field::Curvature: return 0.01;
      case Field::Z: return 0.003;
    }
    return 0.0;
  }

  // The frame with normals whose curvature is usable (see support::with_curvature).
  reglab::Cloud::ConstPtr curvature_cloud(const reglab::Frame& frame, int nthreads) const {
    return reglab::support::with_curvature(reglab::support::with_normals(frame, "sift3d"),
                                           3 * reglab::cloud_resolution(frame), nthreads, "sift3d");
  }

  SiftSettings s_;
};

}  // namespace

REGLAB_PLUGIN(Sift3d, "sift3d", "1.0.0", "3D SIFT key points on colour, curvature or z (PCL SIFTKeypoint)",
              {reglab::p_enum("intensity", "auto", {"auto", "colour", "curvature", "z"},
                              "scalar field of the scale space (auto: colour when present, else curvature)"),
               reglab::p_length("min_scale", "1res", 1e-4, 10.0, "standard deviation of the smallest scale"),
               reglab::p_int("octaves", 6, 1, 32, "number of octaves (the scale doubles per octave)"),
               reglab::p_int("scales_per_octave", 4, 1, 64, "scales computed per octave"),
               reglab::p_double("min_contrast", -1.0, -1.0, 1e6,
                                "minimum |DoG| of a key point (-1 = per field: colour 0.01, curvature 0.01, z 0.003)"),
               reglab::p_int("threads", 0, 0, 1024, "OpenMP threads for normal estimation (SIFT itself is serial)")})
