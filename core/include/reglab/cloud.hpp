#pragma once
// Small cloud utilities every stage needs: resolution, validity, transforms, I/O.
#include <string>

#include "reglab/types.hpp"

namespace reglab {

bool is_finite(const Point& p);
size_t count_finite(const Cloud& cloud);
bool has_normals(const Cloud& cloud);  // at least one finite normal
bool has_colour(const Cloud& cloud);   // at least one non-black point

// Mean distance to the nearest neighbour over finite points (PCL's
// computeCloudResolution), estimated on up to 5000 evenly spaced points.
// Measures every time it is called (no cache keyed on addresses).
double cloud_resolution(const Cloud::ConstPtr& cloud);
// frame.resolution when set (the pipeline sets it once per frame after
// preprocessing, one value per pair), otherwise measured on frame.cloud.
double cloud_resolution(const Frame& frame);
// The one resolution a pair resolves "Nres" against: the mean of the two measured
// resolutions (either alone when the other is 0).
double pair_resolution(double source_resolution, double target_resolution);

// A copy without non-finite points (unorganized).
Cloud::Ptr remove_non_finite(const Cloud& cloud);
// Transforms points and normals.
Cloud::Ptr transformed(const Cloud& cloud, const Eigen::Isometry3d& T);

// Reads a PCD or PLY file. Throws InputError (exit 2) for a missing file, a
// directory, an unknown extension, an unreadable/truncated file, an empty cloud
// or one without a finite point. Missing normals are NaN, missing colour is black.
Cloud::Ptr load_cloud(const std::string& path);
// Writes PLY (binary) or PCD (binary) by extension. Throws RuntimeError on failure.
void save_cloud(const std::string& path, const Cloud& cloud);
Frame load_frame(const std::string& path);

// A polygon mesh from a PLY file: the vertices as load_cloud reads them (colour
// when the file has it), and each face's vertex indices (element `face`, list
// property `vertex_indices`), checked to be within the vertices. For sources
// that render meshes (kinect2's scene: mesh.ply).
struct PlyMesh {
  Cloud::Ptr vertices;
  std::vector<std::vector<int>> faces;
};
PlyMesh load_ply_mesh(const std::string& path);

// A 4x4 matrix (16 numbers, row-major, whitespace or commas) from a text file.
Eigen::Isometry3d load_transform(const std::string& path);
// Checks that a 4x4 matrix is a rigid transform; throws InputError naming `what`.
Eigen::Isometry3d to_isometry(const Eigen::Matrix4d& m, const std::string& what);

}  // namespace reglab
