// Uniform key points: every point of the cloud, or the point nearest each occupied
// voxel's centroid at `leaf` (PCL UniformSampling's rule). No saliency at all: the
// dense-feature protocol of Open3D's global registration (FPFH on every point of the
// down-sampled cloud), which stays robust on partial overlap where a salient
// detector's key points fall on the overlap border.
#include <cmath>
#include <unordered_map>

#include "reglab/plugin.hpp"
#include "reglab/support/support.hpp"

namespace {

// The parameters, read once (a misspelt name fails when the plugin is built, not
// on the branch that reads it); the leaf stays a Length ("2res" resolves per frame).
struct UniformSettings {
  reglab::Length leaf;
  explicit UniformSettings(const reglab::Params& p) : leaf(p.length("leaf")) {}
};

class Uniform : public reglab::Detector {
 public:
  explicit Uniform(const reglab::Params& p) : s_(p) {}

  reglab::Keypoints detect(const reglab::Frame& frame) const override {
    reglab::support::require_points(frame, 1, "uniform");
    const reglab::Cloud& cloud = *frame.cloud;
    const double leaf = reglab::support::length_m(s_.leaf, "leaf", frame, "uniform");
    std::vector<int> picked;
    if (leaf <= 0) {
      for (size_t i = 0; i < cloud.size(); ++i)
        if (reglab::is_finite(cloud[i])) picked.push_back(static_cast<int>(i));
      return reglab::support::keypoints_from_indices(frame, picked);
    }
    // voxel key -> (sum of positions, count); then the point nearest each centroid
    struct Cell {
      Eigen::Vector3d sum = Eigen::Vector3d::Zero();
      long count = 0;
      int best = -1;
      double best_d2 = 0;
    };
    auto key = [leaf](const reglab::Point& p) {
      const auto q = [leaf](float v) { return static_cast<long long>(std::floor(v / leaf)); };
      // 21 bits per axis: +-1e6 voxels, far beyond a Kinect's range at any sane leaf
      return ((q(p.x) & 0x1FFFFF) << 42) | ((q(p.y) & 0x1FFFFF) << 21) | (q(p.z) & 0x1FFFFF);
    };
    std::unordered_map<long long, Cell> cells;
    for (const auto& p : cloud)
      if (reglab::is_finite(p)) {
        Cell& c = cells[key(p)];
        c.sum += p.getVector3fMap().cast<double>();
        ++c.count;
      }
    for (size_t i = 0; i < cloud.size(); ++i) {
      const auto& p = cloud[i];
      if (!reglab::is_finite(p)) continue;
      Cell& c = cells[key(p)];
      const double d2 = (p.getVector3fMap().cast<double>() - c.sum / static_cast<double>(c.count)).squaredNorm();
      // ties go to the lower index: the result does not depend on hash order
      if (c.best < 0 || d2 < c.best_d2) {
        c.best = static_cast<int>(i);
        c.best_d2 = d2;
      }
    }
    picked.reserve(cells.size());
    for (const auto& [_, c] : cells) picked.push_back(c.best);
    return reglab::support::keypoints_from_indices(frame, picked);  // sorted: deterministic order
  }

 private:
  UniformSettings s_;
};

}  // namespace

REGLAB_PLUGIN(Uniform, "uniform", "1.0.0",
              "Every point, or one per voxel (uniform sampling): dense features as in Open3D's global registration",
              {reglab::p_length("leaf", "0", 0.0, 10.0,
                                "voxel size; 0 = every point of the cloud (put the density in coarse_preprocess)")})
