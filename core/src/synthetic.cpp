#include "reglab/synthetic.hpp"

#include <cmath>
#include <random>

namespace reglab {

namespace {

struct Builder {
  Cloud::Ptr cloud = std::make_shared<Cloud>();
  double h;
  std::mt19937_64 rng;
  std::normal_distribution<float> gauss;
  double noise;

  Builder(double spacing, double noise_sigma, uint64_t seed) : h(spacing), rng(seed), gauss(0.f, 1.f), noise(noise_sigma) {}

  void add(const Eigen::Vector3d& p, const Eigen::Vector3d& n, uint8_t r, uint8_t g, uint8_t b) {
    Point q;
    Eigen::Vector3d pp = p;
    if (noise > 0) pp += noise * Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng));
    q.getVector3fMap() = pp.cast<float>();
    q.getNormalVector3fMap() = n.normalized().cast<float>();
    q.curvature = 0;
    q.r = r, q.g = g, q.b = b, q.a = 255;
    cloud->push_back(q);
  }

  // Rectangle origin + s*u + t*v, s in [0, |u|], t in [0, |v|], with a checker colour.
  void rect(const Eigen::Vector3d& o, const Eigen::Vector3d& u, const Eigen::Vector3d& v, const Eigen::Vector3d& n,
            Eigen::Vector3i c1, Eigen::Vector3i c2, double checker = 0.25) {
    const double lu = u.norm(), lv = v.norm();
    const int nu = std::max(1, static_cast<int>(lu / h)), nv = std::max(1, static_cast<int>(lv / h));
    for (int i = 0; i <= nu; ++i)
      for (int j = 0; j <= nv; ++j) {
        const double s = static_cast<double>(i) / nu, t = static_cast<double>(j) / nv;
        const bool odd = (static_cast<int>(std::floor(s * lu / checker)) + static_cast<int>(std::floor(t * lv / checker))) % 2;
        const Eigen::Vector3i c = odd ? c1 : c2;
        add(o + s * u + t * v, n, static_cast<uint8_t>(c.x()), static_cast<uint8_t>(c.y()), static_cast<uint8_t>(c.z()));
      }
  }

  // Axis-aligned box without its bottom face.
  void box(const Eigen::Vector3d& lo, const Eigen::Vector3d& size, Eigen::Vector3i colour) {
    const Eigen::Vector3d X(size.x(), 0, 0), Y(0, size.y(), 0), Z(0, 0, size.z());
    const Eigen::Vector3i dark = (colour.cast<double>() * 0.6).cast<int>();
    rect(lo + Z, X, Y, Eigen::Vector3d::UnitZ(), colour, dark, 0.1);
    rect(lo, X, Z, -Eigen::Vector3d::UnitY(), colour, dark, 0.1);
    rect(lo + Y, X, Z, Eigen::Vector3d::UnitY(), colour, dark, 0.1);
    rect(lo, Y, Z, -Eigen::Vector3d::UnitX(), colour, dark, 0.1);
    rect(lo + X, Y, Z, Eigen::Vector3d::UnitX(), colour, dark, 0.1);
  }

  void sphere(const Eigen::Vector3d& c, double r, Eigen::Vector3i colour) {
    const int nt = std::max(4, static_cast<int>(M_PI * r / h));
    for (int i = 0; i <= nt; ++i) {
      const double th = M_PI * i / nt;
      const int np = std::max(1, static_cast<int>(2 * M_PI * r * std::sin(th) / h));
      for (int j = 0; j < np; ++j) {
        const double ph = 2 * M_PI * j / np;
        const Eigen::Vector3d n(std::sin(th) * std::cos(ph), std::sin(th) * std::sin(ph), std::cos(th));
        if (c.z() + r * n.z() < 0) continue;
        const int band = static_cast<int>(th / (M_PI / 6)) % 2;
        add(c + r * n, n, static_cast<uint8_t>(band ? colour.x() : 255 - colour.x()), static_cast<uint8_t>(colour.y()),
            static_cast<uint8_t>(band ? colour.z() : 40));
      }
    }
  }

  void cylinder(const Eigen::Vector3d& base, double r, double height, Eigen::Vector3i colour) {
    const int na = std::max(8, static_cast<int>(2 * M_PI * r / h)), nz = std::max(1, static_cast<int>(height / h));
    for (int i = 0; i < na; ++i) {
      const double a = 2 * M_PI * i / na;
      const Eigen::Vector3d n(std::cos(a), std::sin(a), 0);
      for (int k = 0; k <= nz; ++k) {
        const double z = height * k / nz;
        const bool stripe = static_cast<int>(z / 0.05) % 2;
        add(base + r * n + Eigen::Vector3d(0, 0, z), n, static_cast<uint8_t>(stripe ? colour.x() : 30),
            static_cast<uint8_t>(colour.y()), static_cast<uint8_t>(stripe ? 30 : colour.z()));
      }
    }
    // top disc
    for (double rr = 0; rr <= r; rr += h) {
      const int np = std::max(1, static_cast<int>(2 * M_PI * rr / h));
      for (int j = 0; j < np; ++j) {
        const double a = 2 * M_PI * j / np;
        add(base + Eigen::Vector3d(rr * std::cos(a), rr * std::sin(a), height), Eigen::Vector3d::UnitZ(),
            static_cast<uint8_t>(colour.x()), static_cast<uint8_t>(colour.y()), static_cast<uint8_t>(colour.z()));
      }
    }
  }
};

}  // namespace

Cloud::Ptr make_synthetic_scene(const SyntheticSceneOptions& o) {
  Builder b(o.spacing, o.noise, o.seed);
  const double L = o.extent;
  using V = Eigen::Vector3d;
  using C = Eigen::Vector3i;
  // floor and two walls (a room corner), checkered
  b.rect(V(0, 0, 0), V(L, 0, 0), V(0, L, 0), V::UnitZ(), C(180, 160, 120), C(120, 100, 80), 0.3);
  b.rect(V(0, 0, 0), V(L, 0, 0), V(0, 0, 0.6 * L), V::UnitY(), C(200, 200, 210), C(150, 160, 190), 0.4);
  b.rect(V(0, 0, 0), V(0, L, 0), V(0, 0, 0.6 * L), V::UnitX(), C(210, 190, 190), C(170, 140, 140), 0.4);
  // a table: top and four legs
  const double s = L / 2.0;
  b.box(V(0.5 * s, 0.6 * s, 0.7 * s), V(0.8 * s, 0.5 * s, 0.03), C(140, 90, 40));
  for (double x : {0.52 * s, 1.25 * s})
    for (double y : {0.62 * s, 1.05 * s}) b.box(V(x, y, 0), V(0.04, 0.04, 0.7 * s), C(90, 60, 30));
  // objects
  b.box(V(0.15 * s, 1.4 * s, 0), V(0.3 * s, 0.25 * s, 0.35 * s), C(40, 120, 200));
  b.box(V(1.5 * s, 0.2 * s, 0), V(0.2 * s, 0.3 * s, 0.5 * s), C(200, 60, 60));
  b.box(V(0.7 * s, 0.7 * s, 0.7 * s + 0.03), V(0.12 * s, 0.1 * s, 0.08 * s), C(60, 180, 80));
  b.sphere(V(1.2 * s, 1.5 * s, 0.2 * s), 0.2 * s, C(220, 200, 40));
  b.cylinder(V(1.6 * s, 1.1 * s, 0), 0.1 * s, 0.6 * s, C(180, 60, 200));
  b.cylinder(V(1.05 * s, 0.75 * s, 0.7 * s + 0.03), 0.04 * s, 0.15 * s, C(250, 140, 0));
  b.cloud->width = static_cast<uint32_t>(b.cloud->size());
  b.cloud->height = 1;
  b.cloud->is_dense = true;
  return b.cloud;
}

Eigen::Isometry3d make_transform(double angle_deg, const Eigen::Vector3d& axis, const Eigen::Vector3d& translation) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(angle_deg * M_PI / 180.0, axis.normalized()).toRotationMatrix();
  T.translation() = translation;
  return T;
}

}  // namespace reglab
