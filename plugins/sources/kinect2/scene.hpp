#pragma once
// Triangle scenes for the simulator: the built-in indoor room (procedural
// geometry and procedural surface patterns) or a user mesh (PLY / OBJ).
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <vector>

namespace reglab::kinect2 {

// A procedural surface pattern, evaluated at the hit point in world
// coordinates so colours are consistent from every view.
struct Material {
  enum class Pattern { Solid, Checker, Stripes, Planks, Bricks, Tiles, Dots, Noise, Vertex };
  Pattern pattern = Pattern::Solid;
  Eigen::Vector3f a{0.8f, 0.8f, 0.8f}, b{0.2f, 0.2f, 0.2f};  // linear RGB in [0, 1]
  float scale = 0.1f;                                        // metres per pattern cell
};

struct Mesh {
  std::vector<Eigen::Vector3f> vertices;
  std::vector<Eigen::Vector3i> triangles;
  std::vector<int> material;                  // per triangle
  std::vector<Eigen::Vector3f> vertex_colour;  // empty, or one per vertex (Pattern::Vertex)
};

struct Scene {
  Mesh mesh;
  std::vector<Material> materials;
  Eigen::AlignedBox3f bounds;
  Eigen::Vector3f view_centre = Eigen::Vector3f::Zero();  // default camera position of pan360 (x, y, height)
  std::string name;
};

// The built-in furnished room, about 6 x 5 x 2.7 m, world z up, floor at z = 0.
Scene make_room();
// A PLY (via PCL) or OBJ (v / f / optional vertex colours) mesh in world coordinates.
// Throws InputError with file (and line for OBJ) on bad input.
Scene load_mesh_scene(const std::string& path);

// Colour of material `m` at world point p with geometric normal n; `vertex` is
// the interpolated vertex colour (used by Pattern::Vertex).
Eigen::Vector3f shade(const Material& m, const Eigen::Vector3f& p, const Eigen::Vector3f& n,
                      const Eigen::Vector3f& vertex);

}  // namespace reglab::kinect2
