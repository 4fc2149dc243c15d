#pragma once
// Cloud files: PCD (ascii, binary, binary_compressed) and PLY (ascii, binary
// little- and big-endian), read by reglab's own readers (core/src/io/pcd.cpp,
// ply.cpp) through one table from extension to format (core/src/io/cloud_io.cpp).
#include <string>
#include <vector>

#include "reglab/types.hpp"

namespace reglab {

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

}  // namespace reglab
