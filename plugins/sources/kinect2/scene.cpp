#include "scene.hpp"

#include <pcl/point_types.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "reglab/cloud.hpp"
#include "reglab/errors.hpp"

namespace fs = std::filesystem;

namespace reglab::kinect2 {

namespace {

using V3 = Eigen::Vector3f;
constexpr float kPi = 3.14159265358979f;

// Integer hash -> [0, 1): varies brightness per pattern cell so repeated
// patterns still differ locally (colour descriptors need that).
float hash01(int a, int b, int c = 0) {
  uint32_t h = static_cast<uint32_t>(a) * 73856093u ^ static_cast<uint32_t>(b) * 19349663u ^
               static_cast<uint32_t>(c) * 83492791u;
  h ^= h >> 13;
  h *= 0x5bd1e995u;
  h ^= h >> 15;
  return static_cast<float>(h & 0xffffff) / static_cast<float>(0x1000000);
}

float value_noise(float x, float y) {
  const int xi = static_cast<int>(std::floor(x)), yi = static_cast<int>(std::floor(y));
  const float fx = x - std::floor(x), fy = y - std::floor(y);
  const float sx = fx * fx * (3 - 2 * fx), sy = fy * fy * (3 - 2 * fy);
  const float a = hash01(xi, yi), b = hash01(xi + 1, yi), c = hash01(xi, yi + 1), d = hash01(xi + 1, yi + 1);
  return (a * (1 - sx) + b * sx) * (1 - sy) + (c * (1 - sx) + d * sx) * sy;
}

class Builder {
 public:
  explicit Builder(Scene& s) : s_(s) {}

  int material(Material::Pattern p, V3 a, V3 b = V3(0.2f, 0.2f, 0.2f), float scale = 0.1f) {
    s_.materials.push_back(Material{p, a, b, scale});
    return static_cast<int>(s_.materials.size()) - 1;
  }

  void tri(const V3& a, const V3& b, const V3& c, int m) {
    const int i = static_cast<int>(s_.mesh.vertices.size());
    s_.mesh.vertices.push_back(a);
    s_.mesh.vertices.push_back(b);
    s_.mesh.vertices.push_back(c);
    s_.mesh.triangles.emplace_back(i, i + 1, i + 2);
    s_.mesh.material.push_back(m);
  }
  void quad(const V3& a, const V3& b, const V3& c, const V3& d, int m) {
    tri(a, b, c, m);
    tri(a, c, d, m);
  }

  // Axis-aligned box in a frame rotated by `yaw` about z around its centre.
  void box(const V3& centre, const V3& half, int m, float yaw = 0) {
    const Eigen::Matrix3f R = Eigen::AngleAxisf(yaw, V3::UnitZ()).toRotationMatrix();
    V3 c[8];
    for (int i = 0; i < 8; ++i)
      c[i] = centre + R * V3((i & 1) ? half.x() : -half.x(), (i & 2) ? half.y() : -half.y(),
                             (i & 4) ? half.z() : -half.z());
    quad(c[0], c[1], c[3], c[2], m);  // bottom
    quad(c[4], c[6], c[7], c[5], m);  // top
    quad(c[0], c[4], c[5], c[1], m);  // -y
    quad(c[2], c[3], c[7], c[6], m);  // +y
    quad(c[0], c[2], c[6], c[4], m);  // -x
    quad(c[1], c[5], c[7], c[3], m);  // +x
  }
  // Box from min/max corners (axis aligned).
  void aabb(const V3& lo, const V3& hi, int m) { box((lo + hi) / 2, (hi - lo) / 2, m); }

  // Truncated cone along z from `base` (radius r0) to base + h (radius r1).
  void frustum(const V3& base, float r0, float r1, float h, int m, int segments = 32, bool caps = true) {
    const V3 top = base + V3(0, 0, h);
    for (int i = 0; i < segments; ++i) {
      const float a0 = 2 * kPi * i / segments, a1 = 2 * kPi * (i + 1) / segments;
      const V3 d0(std::cos(a0), std::sin(a0), 0), d1(std::cos(a1), std::sin(a1), 0);
      quad(base + r0 * d0, base + r0 * d1, top + r1 * d1, top + r1 * d0, m);
      if (caps) {
        if (r0 > 0) tri(base, base + r0 * d1, base + r0 * d0, m);
        if (r1 > 0) tri(top, top + r1 * d0, top + r1 * d1, m);
      }
    }
  }
  void cylinder(const V3& base, float r, float h, int m, int segments = 32) { frustum(base, r, r, h, m, segments); }

  void sphere(const V3& c, float r, int m, int stacks = 16, int slices = 32, float z_scale = 1.0f) {
    for (int i = 0; i < stacks; ++i) {
      const float t0 = kPi * i / stacks - kPi / 2, t1 = kPi * (i + 1) / stacks - kPi / 2;
      for (int j = 0; j < slices; ++j) {
        const float p0 = 2 * kPi * j / slices, p1 = 2 * kPi * (j + 1) / slices;
        auto pt = [&](float t, float p) {
          return V3(c.x() + r * std::cos(t) * std::cos(p), c.y() + r * std::cos(t) * std::sin(p),
                    c.z() + z_scale * r * std::sin(t));
        };
        quad(pt(t0, p0), pt(t0, p1), pt(t1, p1), pt(t1, p0), m);
      }
    }
  }

  // Torus about z: a ring (handles, lamp rings).
  void torus(const V3& c, float R, float r, int m, int seg = 24, int sides = 10) {
    auto pt = [&](int i, int j) {
      const float u = 2 * kPi * i / seg, v = 2 * kPi * j / sides;
      return V3(c.x() + (R + r * std::cos(v)) * std::cos(u), c.y() + (R + r * std::cos(v)) * std::sin(u),
                c.z() + r * std::sin(v));
    };
    for (int i = 0; i < seg; ++i)
      for (int j = 0; j < sides; ++j) quad(pt(i, j), pt(i + 1, j), pt(i + 1, j + 1), pt(i, j + 1), m);
  }

 private:
  Scene& s_;
};

void chair(Builder& b, const V3& at, float yaw, int wood, int fabric) {
  const Eigen::Matrix3f R = Eigen::AngleAxisf(yaw, V3::UnitZ()).toRotationMatrix();
  auto P = [&](float x, float y, float z) { return V3(at + R * V3(x, y, z)); };
  for (int sx : {-1, 1})
    for (int sy : {-1, 1}) b.box(P(sx * 0.2f, sy * 0.2f, 0.22f), V3(0.02f, 0.02f, 0.22f), wood, yaw);
  b.box(P(0, 0, 0.46f), V3(0.23f, 0.23f, 0.025f), fabric, yaw);       // seat
  b.box(P(0, 0.21f, 0.75f), V3(0.23f, 0.02f, 0.2f), wood, yaw);       // back rest
  for (int sx : {-1, 1}) b.box(P(sx * 0.2f, 0.21f, 0.6f), V3(0.02f, 0.02f, 0.14f), wood, yaw);
}

}  // namespace

Eigen::Vector3f shade(const Material& m, const Eigen::Vector3f& p, const Eigen::Vector3f& n,
                      const Eigen::Vector3f& vertex) {
  using P = Material::Pattern;
  if (m.pattern == P::Solid) return m.a;
  if (m.pattern == P::Vertex) return vertex;
  // Planar coordinates of the face: the two axes orthogonal to the dominant normal axis.
  const Eigen::Vector3f an = n.cwiseAbs();
  float u, v;
  int face = 0;
  if (an.z() >= an.x() && an.z() >= an.y()) {
    u = p.x(), v = p.y(), face = 2;
  } else if (an.x() >= an.y()) {
    u = p.y(), v = p.z(), face = 0;
  } else {
    u = p.x(), v = p.z(), face = 1;
  }
  const float s = m.scale;
  const int iu = static_cast<int>(std::floor(u / s)), iv = static_cast<int>(std::floor(v / s));
  switch (m.pattern) {
    case P::Checker: {
      const float k = 0.85f + 0.3f * hash01(iu, iv, face);
      return (((iu + iv) & 1) ? m.a : m.b) * k;
    }
    case P::Stripes: {
      const float w = u / s - std::floor(u / s);
      return (w < 0.5f ? m.a : m.b) * (0.9f + 0.2f * hash01(iu, face));
    }
    case P::Planks: {
      // planks along v (width s), each with its own shade and a wavy grain
      const float shade_k = 0.75f + 0.5f * hash01(iu, 7, face);
      const float grain = 0.5f + 0.5f * std::sin(v * 40.0f + 6.0f * value_noise(u * 8.0f, v * 2.0f) + iu * 1.7f);
      const float gap = (u / s - std::floor(u / s)) < 0.04f ? 0.35f : 1.0f;
      return (m.a * (1 - 0.35f * grain) + m.b * 0.35f * grain) * shade_k * gap;
    }
    case P::Bricks: {
      const float h = s, w = 2 * s;
      const int row = static_cast<int>(std::floor(v / h));
      const float uu = u + ((row & 1) ? w / 2 : 0);
      const int col = static_cast<int>(std::floor(uu / w));
      const float fu = uu / w - std::floor(uu / w), fv = v / h - std::floor(v / h);
      if (fu < 0.04f || fv < 0.08f) return m.b;
      return m.a * (0.75f + 0.45f * hash01(col, row, face));
    }
    case P::Tiles: {
      const float fu = u / s - std::floor(u / s), fv = v / s - std::floor(v / s);
      if (fu < 0.05f || fv < 0.05f) return m.b;
      return m.a * (0.85f + 0.3f * hash01(iu, iv, face));
    }
    case P::Dots: {
      const float fu = u / s - std::floor(u / s) - 0.5f, fv = v / s - std::floor(v / s) - 0.5f;
      const float r = 0.2f + 0.15f * hash01(iu, iv, face);
      return fu * fu + fv * fv < r * r ? m.b : m.a;
    }
    case P::Noise: {
      const float t = 0.6f * value_noise(u / s, v / s) + 0.4f * value_noise(u / s * 3.1f, v / s * 3.1f);
      return m.a * (1 - t) + m.b * t;
    }
    default:
      return m.a;
  }
}

namespace {

// The built-in room, one piece of furniture group after another (the order of
// the calls is the order of the triangles, so it fixes the simulated frames'
// bits). Materials are members, so each group's code names them as it did.
class Room {
 public:
  explicit Room(Builder& builder) : b(builder) {
    using P = Material::Pattern;
    wall_a = b.material(P::Noise, V3(0.85f, 0.80f, 0.65f), V3(0.70f, 0.62f, 0.45f), 0.25f);  // warm plaster
    wall_b = b.material(P::Stripes, V3(0.55f, 0.70f, 0.80f), V3(0.80f, 0.85f, 0.90f), 0.12f);  // wallpaper
    brick = b.material(P::Bricks, V3(0.65f, 0.30f, 0.22f), V3(0.80f, 0.78f, 0.72f), 0.075f);
    wall_d = b.material(P::Dots, V3(0.70f, 0.80f, 0.60f), V3(0.35f, 0.50f, 0.30f), 0.15f);
    floor_m = b.material(P::Planks, V3(0.62f, 0.42f, 0.24f), V3(0.35f, 0.22f, 0.10f), 0.15f);
    ceiling = b.material(P::Tiles, V3(0.92f, 0.92f, 0.90f), V3(0.60f, 0.60f, 0.60f), 0.6f);
    wood = b.material(P::Planks, V3(0.50f, 0.32f, 0.18f), V3(0.25f, 0.15f, 0.07f), 0.08f);
    dark_wood = b.material(P::Noise, V3(0.30f, 0.18f, 0.10f), V3(0.15f, 0.08f, 0.04f), 0.05f);
    white = b.material(P::Solid, V3(0.95f, 0.95f, 0.93f));
    fabric_red = b.material(P::Checker, V3(0.70f, 0.15f, 0.15f), V3(0.45f, 0.08f, 0.10f), 0.05f);
    fabric_blue = b.material(P::Noise, V3(0.20f, 0.30f, 0.65f), V3(0.10f, 0.15f, 0.40f), 0.04f);
    fabric_green = b.material(P::Stripes, V3(0.25f, 0.55f, 0.30f), V3(0.85f, 0.85f, 0.70f), 0.06f);
    rug = b.material(P::Checker, V3(0.75f, 0.60f, 0.20f), V3(0.30f, 0.20f, 0.45f), 0.2f);
    metal = b.material(P::Solid, V3(0.60f, 0.62f, 0.65f));
    black = b.material(P::Solid, V3(0.08f, 0.08f, 0.09f));
    screen = b.material(P::Noise, V3(0.10f, 0.15f, 0.35f), V3(0.45f, 0.60f, 0.85f), 0.1f);
    glass = b.material(P::Noise, V3(0.65f, 0.80f, 0.95f), V3(0.90f, 0.95f, 1.0f), 0.3f);
    shade_m = b.material(P::Stripes, V3(0.95f, 0.85f, 0.55f), V3(0.90f, 0.70f, 0.35f), 0.03f);
    ceramic = b.material(P::Dots, V3(0.90f, 0.90f, 0.85f), V3(0.20f, 0.35f, 0.70f), 0.03f);
    orange = b.material(P::Solid, V3(0.95f, 0.50f, 0.10f));
    yellow = b.material(P::Checker, V3(0.95f, 0.85f, 0.15f), V3(0.20f, 0.20f, 0.25f), 0.04f);
    leaves = b.material(P::Noise, V3(0.15f, 0.50f, 0.15f), V3(0.40f, 0.70f, 0.20f), 0.03f);
    terracotta = b.material(P::Solid, V3(0.75f, 0.40f, 0.25f));
    painting_a = b.material(P::Checker, V3(0.90f, 0.20f, 0.20f), V3(0.15f, 0.25f, 0.80f), 0.1f);
    painting_b = b.material(P::Noise, V3(0.95f, 0.75f, 0.20f), V3(0.20f, 0.45f, 0.30f), 0.08f);
    const V3 book_colours[6] = {V3(0.8f, 0.1f, 0.1f), V3(0.1f, 0.3f, 0.8f), V3(0.1f, 0.6f, 0.2f),
                                V3(0.9f, 0.8f, 0.2f), V3(0.5f, 0.2f, 0.6f), V3(0.9f, 0.5f, 0.1f)};
    for (int i = 0; i < 6; ++i) book_m[i] = b.material(P::Stripes, book_colours[i], book_colours[i] * 0.5f, 0.02f);
  }
  void build() {
    shell();
    window_and_bookshelf();
    sofa_corner();
    floor_lamp();
    door_and_radiator();
    wall_shelf_clock_coat();
    cabinet_corner();
    dining_table();
    tv_wall();
  }

 private:
  // shell: x in [-3, 3], y in [-2.5, 2.5], z in [0, 2.7]; walls are slabs so corners are solid
  static constexpr float X = 3.0f, Y = 2.5f, H = 2.7f, T = 0.1f;
  Builder& b;
  // the materials' indices
  int wall_a, wall_b, brick, wall_d, floor_m, ceiling, wood, dark_wood, white, fabric_red, fabric_blue, fabric_green;
  int rug, metal, black, screen, glass, shade_m, ceramic, orange, yellow, leaves, terracotta, painting_a, painting_b;
  int book_m[6];

  // the floor, ceiling, walls, skirting boards, ceiling beam and lamp
  void shell() {
    b.aabb(V3(-X - T, -Y - T, -T), V3(X + T, Y + T, 0), floor_m);
    b.aabb(V3(-X - T, -Y - T, H), V3(X + T, Y + T, H + T), ceiling);
    b.aabb(V3(X, -Y, 0), V3(X + T, Y, H), brick);     // +x
    b.aabb(V3(-X - T, -Y, 0), V3(-X, Y, H), wall_a);  // -x
    b.aabb(V3(-X, Y, 0), V3(X, Y + T, H), wall_b);    // +y
    b.aabb(V3(-X, -Y - T, 0), V3(X, -Y, H), wall_d);  // -y
    // skirting boards
    b.aabb(V3(-X, -Y, 0), V3(X, -Y + 0.015f, 0.09f), white);
    b.aabb(V3(-X, Y - 0.015f, 0), V3(X, Y, 0.09f), white);
    b.aabb(V3(-X, -Y, 0), V3(-X + 0.015f, Y, 0.09f), white);
    b.aabb(V3(X - 0.015f, -Y, 0), V3(X, Y, 0.09f), white);
    // ceiling beam and lamp
    b.aabb(V3(-X, -0.15f, H - 0.25f), V3(X, 0.15f, H), dark_wood);
    b.cylinder(V3(1.2f, 1.2f, H - 0.12f), 0.25f, 0.12f, white);
  }

  // +x wall: window (recess with frame, sill, cross bars) and a bookshelf
  void window_and_bookshelf() {
    b.aabb(V3(X - 0.02f, 0.4f, 0.9f), V3(X, 1.8f, 2.1f), glass);
    b.aabb(V3(X - 0.08f, 0.35f, 0.85f), V3(X, 0.4f, 2.15f), white);
    b.aabb(V3(X - 0.08f, 1.8f, 0.85f), V3(X, 1.85f, 2.15f), white);
    b.aabb(V3(X - 0.08f, 0.35f, 2.1f), V3(X, 1.85f, 2.15f), white);
    b.aabb(V3(X - 0.2f, 0.3f, 0.82f), V3(X, 1.9f, 0.88f), white);  // sill
    b.aabb(V3(X - 0.05f, 1.08f, 0.9f), V3(X - 0.02f, 1.12f, 2.1f), white);
    b.aabb(V3(X - 0.05f, 0.4f, 1.48f), V3(X - 0.02f, 1.8f, 1.52f), white);
    b.frustum(V3(X - 0.12f, 1.5f, 0.88f), 0.07f, 0.09f, 0.12f, terracotta);  // pot on the sill
    b.sphere(V3(X - 0.12f, 1.5f, 1.08f), 0.1f, leaves, 10, 16);
    {
      const float x0 = X - 0.35f, y0 = -1.6f, y1 = -0.4f;
      b.aabb(V3(x0, y0, 0), V3(X, y0 + 0.03f, 2.0f), wood);
      b.aabb(V3(x0, y1 - 0.03f, 0), V3(X, y1, 2.0f), wood);
      b.aabb(V3(X - 0.02f, y0, 0), V3(X, y1, 2.0f), dark_wood);
      uint32_t k = 1;
      for (int shelf = 0; shelf < 5; ++shelf) {
        const float z = 0.05f + shelf * 0.48f;
        b.aabb(V3(x0, y0, z - 0.025f), V3(X, y1, z), wood);
        if (shelf == 4) break;
        // books of varied height, thickness and depth; some lying flat
        float y = y0 + 0.05f;
        while (y < y1 - 0.1f) {
          k = k * 1664525u + 1013904223u;
          const float t = 0.02f + 0.03f * ((k >> 8) % 100) / 100.0f;
          const float h = 0.18f + 0.15f * ((k >> 16) % 100) / 100.0f;
          const float d = 0.16f + 0.1f * ((k >> 4) % 100) / 100.0f;
          const int mi = book_m[(k >> 20) % 6];
          if ((k >> 28) % 7 == 0 && y + 0.25f < y1) {  // a lying stack
            for (int j = 0; j < 3; ++j) b.aabb(V3(X - 0.3f, y, z + j * 0.04f), V3(X - 0.3f + d, y + 0.22f, z + (j + 1) * 0.04f), book_m[(k + j) % 6]);
            y += 0.26f;
          } else {
            b.aabb(V3(X - 0.05f - d, y, z), V3(X - 0.05f, y + t, z + h), mi);
            y += t + 0.003f;
          }
        }
        if (shelf == 1) b.sphere(V3(X - 0.18f, y1 - 0.09f, z + 0.07f), 0.06f, orange);
      }
    }
  }

  // -x wall: sofa with cushions, paintings above, coffee table with objects and a rug
  void sofa_corner() {
    {
      const float x0 = -X + 0.05f;
      b.aabb(V3(x0, -1.1f, 0.08f), V3(x0 + 0.9f, 1.1f, 0.45f), fabric_blue);    // base
      b.aabb(V3(x0, -1.1f, 0.45f), V3(x0 + 0.22f, 1.1f, 0.95f), fabric_blue);   // back
      b.aabb(V3(x0, -1.3f, 0.08f), V3(x0 + 0.9f, -1.1f, 0.65f), fabric_blue);   // arms
      b.aabb(V3(x0, 1.1f, 0.08f), V3(x0 + 0.9f, 1.3f, 0.65f), fabric_blue);
      for (int i = 0; i < 3; ++i) {
        const float y = -1.1f + i * 0.733f;
        b.aabb(V3(x0 + 0.22f, y + 0.01f, 0.45f), V3(x0 + 0.88f, y + 0.72f, 0.58f), fabric_red);  // seat cushions
      }
      b.box(V3(x0 + 0.35f, -0.6f, 0.72f), V3(0.07f, 0.2f, 0.17f), yellow, 0.25f);  // throw cushions
      b.box(V3(x0 + 0.35f, 0.7f, 0.72f), V3(0.07f, 0.18f, 0.16f), fabric_green, -0.3f);
      for (float y : {-1.3f, -1.1f, 1.1f, 1.3f})
        b.aabb(V3(x0 + 0.05f, y - 0.03f, 0), V3(x0 + 0.11f, y + 0.03f, 0.08f), black);  // feet
      b.aabb(V3(-X, -1.2f, 1.3f), V3(-X + 0.04f, -0.2f, 2.0f), dark_wood);
      b.aabb(V3(-X + 0.04f, -1.15f, 1.35f), V3(-X + 0.045f, -0.25f, 1.95f), painting_a);
      b.aabb(V3(-X, 0.3f, 1.2f), V3(-X + 0.04f, 0.9f, 1.9f), dark_wood);
      b.aabb(V3(-X + 0.04f, 0.35f, 1.25f), V3(-X + 0.045f, 0.85f, 1.85f), painting_b);
      b.aabb(V3(-2.1f, -1.0f, 0), V3(-0.9f, 1.0f, 0.01f), rug);
      b.aabb(V3(-1.8f, -0.5f, 0.38f), V3(-1.2f, 0.5f, 0.42f), dark_wood);  // coffee table
      for (float x : {-1.75f, -1.25f})
        for (float y : {-0.45f, 0.45f}) b.cylinder(V3(x, y, 0.01f), 0.025f, 0.37f, metal, 12);
      b.sphere(V3(-1.5f, 0.2f, 0.5f), 0.08f, ceramic);  // teapot: body, spout, lid
      b.cylinder(V3(-1.5f, 0.2f, 0.57f), 0.03f, 0.03f, ceramic, 16);
      b.box(V3(-1.4f, 0.2f, 0.5f), V3(0.05f, 0.012f, 0.012f), ceramic);
      b.torus(V3(-1.5f, -0.2f, 0.43f), 0.07f, 0.012f, orange);
      b.aabb(V3(-1.65f, -0.35f, 0.42f), V3(-1.45f, -0.05f, 0.45f), book_m[1]);
    }
  }

  // floor lamp in the (-x, +y) corner
  void floor_lamp() {
    b.cylinder(V3(-2.5f, 2.0f, 0), 0.18f, 0.03f, black);
    b.cylinder(V3(-2.5f, 2.0f, 0.03f), 0.015f, 1.45f, metal, 12);
    b.frustum(V3(-2.5f, 2.0f, 1.45f), 0.25f, 0.14f, 0.3f, shade_m, 32, false);
    b.torus(V3(-2.5f, 2.0f, 1.45f), 0.25f, 0.008f, metal);
  }

  // +y wall: door with frame and handle, radiator with ribs
  void door_and_radiator() {
    b.aabb(V3(-1.0f, Y - 0.04f, 0), V3(-0.1f, Y, 2.05f), wood);
    b.aabb(V3(-1.08f, Y - 0.06f, 0), V3(-1.0f, Y, 2.13f), white);
    b.aabb(V3(-0.1f, Y - 0.06f, 0), V3(-0.02f, Y, 2.13f), white);
    b.aabb(V3(-1.08f, Y - 0.06f, 2.05f), V3(-0.02f, Y, 2.13f), white);
    for (int i = 0; i < 2; ++i) b.aabb(V3(-0.9f, Y - 0.05f, 0.2f + i * 1.0f), V3(-0.2f, Y - 0.04f, 0.9f + i * 1.0f), dark_wood);
    b.sphere(V3(-0.22f, Y - 0.09f, 1.0f), 0.03f, metal, 8, 12);
    for (int i = 0; i < 12; ++i)
      b.aabb(V3(0.6f + i * 0.07f, Y - 0.12f, 0.2f), V3(0.64f + i * 0.07f, Y - 0.04f, 0.8f), white);
    b.aabb(V3(0.6f, Y - 0.1f, 0.15f), V3(1.41f, Y - 0.06f, 0.2f), white);
  }

  // +y wall: a wall shelf with objects, a clock, a framed picture, a coat stand
  void wall_shelf_clock_coat() {
    b.aabb(V3(-2.7f, Y - 0.25f, 1.45f), V3(-1.5f, Y, 1.48f), wood);
    for (float x : {-2.6f, -1.6f}) b.aabb(V3(x - 0.02f, Y - 0.2f, 1.3f), V3(x + 0.02f, Y, 1.45f), dark_wood);
    b.frustum(V3(-2.45f, Y - 0.12f, 1.48f), 0.06f, 0.03f, 0.25f, ceramic, 20);
    b.box(V3(-2.1f, Y - 0.12f, 1.56f), V3(0.12f, 0.08f, 0.08f), painting_a, 0.2f);
    b.sphere(V3(-1.75f, Y - 0.12f, 1.56f), 0.08f, orange, 10, 20);
    for (int j = 0; j < 4; ++j) b.aabb(V3(-1.98f + j * 0.035f, Y - 0.2f, 1.48f), V3(-1.95f + j * 0.035f, Y - 0.04f, 1.70f - 0.03f * j), book_m[j]);
    {
      // the clock faces the room: a disc in the wall plane (a cylinder along y)
      const int n = 32;
      for (int i = 0; i < n; ++i) {
        const float a0 = 2 * kPi * i / n, a1 = 2 * kPi * (i + 1) / n;
        const V3 c0(0.3f, Y - 0.05f, 1.9f);
        const V3 p0 = c0 + V3(0.17f * std::cos(a0), 0, 0.17f * std::sin(a0)), p1 = c0 + V3(0.17f * std::cos(a1), 0, 0.17f * std::sin(a1));
        b.tri(c0, p0, p1, ceramic);
        b.quad(p0, p1, p1 + V3(0, 0.05f, 0), p0 + V3(0, 0.05f, 0), black);
      }
      b.box(V3(0.3f, Y - 0.06f, 1.95f), V3(0.01f, 0.01f, 0.06f), black);
      b.box(V3(0.34f, Y - 0.065f, 1.9f), V3(0.05f, 0.01f, 0.008f), black);
    }
    b.aabb(V3(1.55f, Y - 0.04f, 1.15f), V3(2.45f, Y, 1.85f), dark_wood);
    b.aabb(V3(1.6f, Y - 0.045f, 1.2f), V3(2.4f, Y - 0.04f, 1.8f), painting_b);
    b.cylinder(V3(-1.35f, Y - 0.3f, 0), 0.2f, 0.03f, black);
    b.cylinder(V3(-1.35f, Y - 0.3f, 0.03f), 0.02f, 1.75f, dark_wood, 12);
    for (int k = 0; k < 4; ++k) {
      const float a = kPi / 4 + k * kPi / 2;
      b.box(V3(-1.35f + 0.1f * std::cos(a), Y - 0.3f + 0.1f * std::sin(a), 1.7f), V3(0.1f, 0.012f, 0.012f), metal, a);
      b.sphere(V3(-1.35f + 0.2f * std::cos(a), Y - 0.3f + 0.2f * std::sin(a), 1.72f), 0.02f, metal, 6, 10);
    }
    b.box(V3(-1.35f, Y - 0.2f, 1.3f), V3(0.12f, 0.06f, 0.3f), fabric_red, 0.3f);  // a coat
  }

  // the (-x, -y) corner: wall cabinet with objects, a corner shelf, a picture, a stool
  void cabinet_corner() {
    b.aabb(V3(-2.9f, -Y, 1.35f), V3(-2.0f, -Y + 0.3f, 1.75f), white);
    b.aabb(V3(-2.88f, -Y + 0.3f, 1.38f), V3(-2.47f, -Y + 0.31f, 1.72f), fabric_green);  // cabinet doors
    b.aabb(V3(-2.43f, -Y + 0.3f, 1.38f), V3(-2.02f, -Y + 0.31f, 1.72f), fabric_red);
    b.sphere(V3(-2.6f, -Y + 0.15f, 1.83f), 0.08f, yellow, 10, 20);
    b.frustum(V3(-2.3f, -Y + 0.15f, 1.75f), 0.05f, 0.08f, 0.2f, ceramic, 20);
    for (int j = 0; j < 3; ++j) b.aabb(V3(-X, -Y + 0.05f, 0.9f + 0.35f * j), V3(-X + 0.35f - 0.05f * j, -Y + 0.4f - 0.05f * j, 0.93f + 0.35f * j), wood);
    b.box(V3(-X + 0.15f, -Y + 0.2f, 1.03f), V3(0.06f, 0.06f, 0.1f), book_m[2], 0.5f);
    b.sphere(V3(-X + 0.12f, -Y + 0.15f, 1.33f), 0.06f, painting_a, 10, 16);
    b.aabb(V3(-X, -2.1f, 1.2f), V3(-X + 0.03f, -1.6f, 1.9f), black);
    b.aabb(V3(-X + 0.03f, -2.05f, 1.25f), V3(-X + 0.035f, -1.65f, 1.85f), yellow);
    b.cylinder(V3(-2.3f, -1.7f, 0), 0.16f, 0.45f, dark_wood, 16);  // stool
    b.torus(V3(-2.3f, -1.7f, 0.2f), 0.17f, 0.015f, metal);
    b.aabb(V3(-2.45f, -1.85f, 0.45f), V3(-2.2f, -1.6f, 0.5f), book_m[5]);
  }

  // dining table near (1.2, 1.0) with chairs and objects on it
  void dining_table() {
    {
      const V3 c(1.3f, 1.0f, 0);
      b.aabb(c + V3(-0.6f, -0.4f, 0.72f), c + V3(0.6f, 0.4f, 0.76f), wood);
      for (int sx : {-1, 1})
        for (int sy : {-1, 1}) b.aabb(c + V3(sx * 0.55f - 0.03f, sy * 0.35f - 0.03f, 0), c + V3(sx * 0.55f + 0.03f, sy * 0.35f + 0.03f, 0.72f), dark_wood);
      chair(b, c + V3(-0.35f, -0.65f, 0), kPi + 0.1f, dark_wood, fabric_green);
      chair(b, c + V3(0.3f, -0.62f, 0), kPi - 0.15f, dark_wood, fabric_green);
      chair(b, c + V3(0.85f, 0.05f, 0), -kPi / 2 + 0.2f, dark_wood, fabric_red);
      const float z = 0.76f;
      b.cylinder(c + V3(-0.3f, 0.1f, z), 0.04f, 0.1f, ceramic, 24);              // cup
      b.torus(c + V3(-0.3f, 0.1f, z + 0.1f), 0.04f, 0.004f, ceramic, 24, 6);
      b.sphere(c + V3(0.0f, -0.15f, z + 0.04f), 0.1f, orange, 12, 24, 0.45f);    // bowl-ish
      for (int j = 0; j < 3; ++j)
        b.box(c + V3(0.35f, 0.15f, z + 0.02f + j * 0.04f), V3(0.12f - 0.015f * j, 0.09f, 0.02f), book_m[(j + 3) % 6], 0.3f * j);
      b.sphere(c + V3(0.2f, 0.25f, z + 0.06f), 0.06f, yellow, 12, 24);        // ball
      b.frustum(c + V3(-0.1f, 0.25f, z), 0.05f, 0.02f, 0.22f, fabric_red, 24);  // vase
      b.box(c + V3(-0.45f, -0.2f, z + 0.05f), V3(0.06f, 0.04f, 0.05f), painting_b, 0.6f);
    }
  }

  // -y wall: TV on a cabinet, a plant, boxes on the floor
  void tv_wall() {
    {
      b.aabb(V3(-0.5f, -Y, 0), V3(1.1f, -Y + 0.45f, 0.5f), dark_wood);
      for (int i = 0; i < 3; ++i) b.aabb(V3(-0.45f + i * 0.52f, -Y + 0.45f, 0.06f), V3(-0.01f + i * 0.52f, -Y + 0.46f, 0.44f), wood);
      b.aabb(V3(-0.2f, -Y + 0.15f, 0.5f), V3(0.8f, -Y + 0.2f, 1.1f), black);
      b.aabb(V3(-0.18f, -Y + 0.2f, 0.52f), V3(0.78f, -Y + 0.205f, 1.08f), screen);
      b.aabb(V3(0.25f, -Y + 0.12f, 0.5f), V3(0.35f, -Y + 0.3f, 0.52f), black);
      b.frustum(V3(1.6f, -Y + 0.35f, 0), 0.15f, 0.2f, 0.35f, terracotta);
      b.sphere(V3(1.6f, -Y + 0.35f, 0.65f), 0.28f, leaves, 12, 20, 1.3f);
      b.box(V3(-1.3f, -Y + 0.4f, 0.2f), V3(0.25f, 0.2f, 0.2f), yellow, 0.4f);
      b.box(V3(-1.3f, -Y + 0.4f, 0.5f), V3(0.15f, 0.12f, 0.1f), book_m[4], 0.9f);
      b.aabb(V3(-2.6f, -Y, 0), V3(-1.9f, -Y + 0.5f, 0.8f), white);  // side board
      b.cylinder(V3(-2.2f, -Y + 0.25f, 0.8f), 0.08f, 0.25f, ceramic);
    }
  }
};

}  // namespace

Scene make_room() {
  Scene s;
  s.name = "room";
  Builder b(s);
  Room(b).build();
  s.bounds.setEmpty();
  for (const auto& v : s.mesh.vertices) s.bounds.extend(v);
  s.view_centre = V3(0.1f, -0.2f, 1.4f);
  return s;
}

namespace {

Scene finish_mesh(Scene s, const std::string& path) {
  if (s.mesh.triangles.empty()) throw InputError("the mesh has no triangles", "give a triangle mesh", {path});
  s.bounds.setEmpty();
  for (const auto& v : s.mesh.vertices) {
    if (!v.allFinite()) throw InputError("the mesh has a non-finite vertex", "fix or re-export the mesh", {path});
    s.bounds.extend(v);
  }
  const int n = static_cast<int>(s.mesh.vertices.size());
  for (const auto& t : s.mesh.triangles)
    if (t.minCoeff() < 0 || t.maxCoeff() >= n)
      throw InputError("a face refers to a vertex that does not exist", "fix or re-export the mesh", {path});
  // No colour in the file: a neutral checker so colour still varies over the surface.
  if (s.mesh.vertex_colour.empty())
    s.materials.push_back(
        Material{Material::Pattern::Checker, Eigen::Vector3f(0.8f, 0.8f, 0.8f), Eigen::Vector3f(0.4f, 0.4f, 0.45f), 0.1f});
  else
    s.materials.push_back(Material{Material::Pattern::Vertex, Eigen::Vector3f::Ones(), Eigen::Vector3f::Zero(), 1});
  s.mesh.material.assign(s.mesh.triangles.size(), 0);
  s.view_centre = s.bounds.center();
  s.name = fs::path(path).filename().string();
  return s;
}

Scene load_obj(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError("cannot open the mesh", "check the path and permissions", {path});
  Scene s;
  std::string line;
  int no = 0;
  bool colours = true;
  std::vector<Eigen::Vector3f> cols;
  while (std::getline(in, line)) {
    ++no;
    std::istringstream ls(line);
    std::string tag;
    if (!(ls >> tag) || tag[0] == '#') continue;
    if (tag == "v") {
      std::vector<float> v;
      float x;
      while (ls >> x) v.push_back(x);
      if (v.size() < 3 || !ls.eof())
        throw InputError("a vertex line needs 3 numbers (optionally 3 more for colour)", "write 'v x y z [r g b]'",
                         {path, no, 0});
      s.mesh.vertices.emplace_back(v[0], v[1], v[2]);
      if (v.size() >= 6) {
        Eigen::Vector3f c(v[3], v[4], v[5]);
        if (c.maxCoeff() > 1.0f) c /= 255.0f;
        cols.push_back(c);
      } else {
        colours = false;
      }
    } else if (tag == "f") {
      std::vector<int> idx;
      std::string tok;
      while (ls >> tok) {
        // "i", "i/t", "i//n", "i/t/n"; negative indices count from the end
        char* end = nullptr;
        const long i = std::strtol(tok.c_str(), &end, 10);
        if (end == tok.c_str() || i == 0 || (*end != '\0' && *end != '/'))
          throw InputError("bad face index '" + tok + "'", "write 'f i j k' with 1-based vertex indices", {path, no, 0});
        idx.push_back(i > 0 ? static_cast<int>(i - 1) : static_cast<int>(s.mesh.vertices.size()) + static_cast<int>(i));
      }
      if (idx.size() < 3) throw InputError("a face needs at least 3 vertices", "write 'f i j k'", {path, no, 0});
      for (size_t k = 1; k + 1 < idx.size(); ++k) s.mesh.triangles.emplace_back(idx[0], idx[k], idx[k + 1]);
    }
  }
  if (colours && cols.size() == s.mesh.vertices.size()) s.mesh.vertex_colour = cols;
  return finish_mesh(std::move(s), path);
}

Scene load_ply(const std::string& path) {
  const PlyMesh pm = load_ply_mesh(path);
  Scene s;
  const bool colour = has_colour(*pm.vertices);
  for (const auto& p : *pm.vertices) {
    s.mesh.vertices.emplace_back(p.x, p.y, p.z);
    if (colour) s.mesh.vertex_colour.emplace_back(p.r / 255.0f, p.g / 255.0f, p.b / 255.0f);
  }
  for (const auto& v : pm.faces)
    for (size_t k = 1; k + 1 < v.size(); ++k) s.mesh.triangles.emplace_back(v[0], v[k], v[k + 1]);
  return finish_mesh(std::move(s), path);
}

}  // namespace

Scene load_mesh_scene(const std::string& path) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec))
    throw InputError("no such mesh file", "give `scene: room` or the path of a .ply or .obj mesh", {path});
  std::string ext = fs::path(path).extension().string();
  for (auto& c : ext) c = static_cast<char>(std::tolower(c));
  if (ext == ".obj") return load_obj(path);
  if (ext == ".ply") return load_ply(path);
  throw InputError("unknown mesh format '" + ext + "'", "give a .ply or .obj mesh", {path});
}

}  // namespace reglab::kinect2
