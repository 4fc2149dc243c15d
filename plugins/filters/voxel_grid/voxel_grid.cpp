// Voxel-grid downsampling: one point per occupied voxel, the centroid of its
// points (positions, colours and normals averaged), as PCL's VoxelGrid.
//
// PCL's VoxelGrid is instantiated here from its headers (PCL_NO_PRECOMPILE), not
// taken from libpcl_filters: loading that library and the four it needs was 27
// of the default pipeline's 70 ms of start-up (issue 20). The same template,
// compiled here: the same points.
#define PCL_NO_PRECOMPILE
#include <pcl/common/centroid.h>
#include <pcl/common/common.h>
#include <pcl/filters/voxel_grid.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <tuple>
#include <unordered_map>

#include "reglab/plugin.hpp"
#include "reglab/support/support.hpp"

namespace {

// PCL's VoxelGrid numbers the cells of the bounding box in 32 bits and returns
// its input unfiltered when they do not fit (one far point, a tiny leaf); it
// also keeps the first cell's coordinates in an int. True when it would.
bool pcl_grid_overflows(const reglab::Cloud& cloud, float leaf) {
  Eigen::Vector4f lo, hi;
  pcl::getMinMax3D(cloud, lo, hi);
  const float inverse = 1.0f / leaf;  // PCL's inverse_leaf_size_
  double cells = 1, far = 0;
  for (int a = 0; a < 3; ++a) {
    cells *= std::floor(static_cast<double>((hi[a] - lo[a]) * inverse)) + 1;  // PCL's dx, dy, dz
    far = std::max({far, std::abs(static_cast<double>(lo[a] * inverse)), std::abs(static_cast<double>(hi[a] * inverse))});
  }
  return cells > static_cast<double>(std::numeric_limits<int32_t>::max()) ||
         far >= static_cast<double>(std::numeric_limits<int32_t>::max() / 2);
}

struct VoxelKey {
  std::int64_t x, y, z;
  bool operator==(const VoxelKey& o) const { return x == o.x && y == o.y && z == o.z; }
};
struct VoxelKeyHash {
  size_t operator()(const VoxelKey& k) const {
    return std::hash<std::int64_t>()(k.x) ^ (std::hash<std::int64_t>()(k.y) * 0x9e3779b97f4a7c15ULL) ^
           (std::hash<std::int64_t>()(k.z) * 0xc2b2ae3d27d4eb4fULL);
  }
};

// The same voxels and centroids as PCL's grid (cell = floor(p / leaf) in float,
// pcl::CentroidPoint per cell, output ordered by z, then y, then x cell), but
// cells keyed in a hash map: memory per occupied voxel, not per cell of the
// bounding box, so no extent overflows it. Points sum in input order, PCL's in
// its sort's order: centroids agree to float rounding.
reglab::Cloud hashed_voxel_grid(const reglab::Cloud& input, float leaf, unsigned min_points) {
  const float inverse = 1.0f / leaf;
  // a point 1e11 m away at the smallest leaf (0.1 mm) is cell 1e15: the clamp
  // only keeps the cast defined for garbage values past that
  auto cell = [&](float v) {
    return static_cast<std::int64_t>(std::clamp(std::floor(static_cast<double>(v * inverse)), -1e15, 1e15));
  };
  std::unordered_map<VoxelKey, size_t, VoxelKeyHash> slot;
  std::vector<VoxelKey> keys;
  std::vector<pcl::CentroidPoint<reglab::Point>> sums;
  for (const auto& p : input) {
    if (!reglab::is_finite(p)) continue;
    const VoxelKey k{cell(p.x), cell(p.y), cell(p.z)};
    const auto [it, fresh] = slot.emplace(k, sums.size());
    if (fresh) keys.push_back(k), sums.emplace_back();
    sums[it->second].add(p);
  }
  std::vector<size_t> order(keys.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    const VoxelKey &ka = keys[a], &kb = keys[b];
    return std::tie(ka.z, ka.y, ka.x) < std::tie(kb.z, kb.y, kb.x);
  });
  reglab::Cloud out;
  for (const size_t i : order) {
    if (sums[i].getSize() < min_points) continue;
    reglab::Point q;
    sums[i].get(q);
    out.push_back(q);
  }
  return out;
}

class VoxelGrid : public reglab::Filter {
 public:
  explicit VoxelGrid(const reglab::Params& p)
      : leaf_(p.length("leaf")), min_points_(static_cast<unsigned>(p.integer("min_points"))) {}

  reglab::Frame apply(const reglab::Frame& frame) const override {
    reglab::support::require_points(frame, 1, "voxel_grid");
    // not support::length_m: a leaf below the resolution is legal (it keeps every point)
    const double leaf = leaf_.metres(leaf_.in_resolution ? reglab::cloud_resolution(frame) : 0.0);
    // PCL's grid skips the non-finite points of a cloud not marked dense, as the
    // hashed grid does: copying the finite ones out first (a camera frame's
    // 198 thousand points of 307 thousand pixels, mOSD learn17) was a fifth of the
    // preprocessing. Only a cloud marked dense that is not is copied.
    reglab::Cloud::ConstPtr input = frame.cloud;
    if (input->is_dense && reglab::count_finite(*input) != input->size()) input = reglab::remove_non_finite(*input);
    const auto leaf_f = static_cast<float>(leaf);
    auto out = std::make_shared<reglab::Cloud>();
    if (pcl_grid_overflows(*input, leaf_f)) {
      *out = hashed_voxel_grid(*input, leaf_f, min_points_);
    } else {
      pcl::VoxelGrid<reglab::Point> vg;
      vg.setInputCloud(input);
      vg.setLeafSize(leaf_f, leaf_f, leaf_f);
      vg.setMinimumPointsNumberPerVoxel(min_points_);
      vg.filter(*out);
    }
    // averaged normals are no longer unit length
    for (auto& q : *out) {
      Eigen::Vector3f n = q.getNormalVector3fMap();
      const float len = n.norm();
      if (std::isfinite(len) && len > 1e-6f) q.getNormalVector3fMap() = n / len;
    }
    return reglab::support::with_filtered_cloud(frame, out);
  }

  std::optional<reglab::Length> voxel_leaf() const override { return leaf_; }

 private:
  // the parameters, read once
  reglab::Length leaf_;
  unsigned min_points_;
};

}  // namespace

REGLAB_PLUGIN(VoxelGrid, "voxel_grid", "1.0.0", "Voxel-grid downsampling to voxel centroids (PCL VoxelGrid)",
              {reglab::p_length("leaf", "1cm", 1e-4, 10.0, "voxel edge length"),
               reglab::p_int("min_points", 1, 1, 1e6, "voxels with fewer points are dropped")})
