// Voxel-grid downsampling: one point per occupied voxel, the centroid of its
// points (positions, colours and normals averaged), as PCL's VoxelGrid.
#include <pcl/common/common.h>
#include <pcl/filters/voxel_grid.h>

#include <cmath>

#include "reglab/plugin.hpp"
#include "reglab/support/support.hpp"

namespace {

class VoxelGrid : public reglab::Filter {
 public:
  explicit VoxelGrid(const reglab::Params& p) : p_(p) {}

  reglab::Frame apply(const reglab::Frame& frame) const override {
    reglab::support::require_points(frame, 1, "voxel_grid");
    // not support::length_m: a leaf below the resolution is legal (it keeps every point)
    const reglab::Length l = p_.length("leaf");
    const double leaf = l.metres(l.in_resolution ? reglab::cloud_resolution(frame) : 0.0);
    auto input = reglab::remove_non_finite(*frame.cloud);
    // PCL's VoxelGrid silently returns its input when the voxel index would overflow 32 bits.
    Eigen::Vector4f lo, hi;
    pcl::getMinMax3D(*input, lo, hi);
    const double nx = std::floor((hi.x() - lo.x()) / leaf) + 1, ny = std::floor((hi.y() - lo.y()) / leaf) + 1,
                 nz = std::floor((hi.z() - lo.z()) / leaf) + 1;
    if (nx * ny * nz > static_cast<double>(std::numeric_limits<int32_t>::max()))
      throw reglab::InputError("voxel_grid: leaf " + std::to_string(leaf) + " m is too small for a cloud " +
                                   std::to_string(hi.x() - lo.x()) + " x " + std::to_string(hi.y() - lo.y()) +
                                   " x " + std::to_string(hi.z() - lo.z()) + " m",
                               "use a larger leaf, or crop the cloud first (range_crop)");
    pcl::VoxelGrid<reglab::Point> vg;
    vg.setInputCloud(input);
    vg.setLeafSize(static_cast<float>(leaf), static_cast<float>(leaf), static_cast<float>(leaf));
    vg.setMinimumPointsNumberPerVoxel(static_cast<unsigned>(p_.integer("min_points")));
    auto out = std::make_shared<reglab::Cloud>();
    vg.filter(*out);
    // averaged normals are no longer unit length
    for (auto& q : *out) {
      Eigen::Vector3f n = q.getNormalVector3fMap();
      const float len = n.norm();
      if (std::isfinite(len) && len > 1e-6f) q.getNormalVector3fMap() = n / len;
    }
    out->sensor_origin_ = frame.cloud->sensor_origin_;
    out->sensor_orientation_ = frame.cloud->sensor_orientation_;
    reglab::Frame f = frame;
    f.cloud = out;
    return f;
  }

 private:
  reglab::Params p_;
};

}  // namespace

REGLAB_PLUGIN(VoxelGrid, "voxel_grid", "1.0.0", "Voxel-grid downsampling to voxel centroids (PCL VoxelGrid)",
              {reglab::p_length("leaf", "1cm", 1e-4, 10.0, "voxel edge length"),
               reglab::p_int("min_points", 1, 1, 1e6, "voxels with fewer points are dropped")})
