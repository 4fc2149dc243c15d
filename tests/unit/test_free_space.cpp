// The free-space check (reglab/engine/free_space.hpp): which clouds give a depth
// view, and the counts of points in front of a measured wall (hand-computed).
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "reglab/cloud.hpp"
#include "reglab/cloud_io.hpp"
#include "reglab/engine/free_space.hpp"
#include "reglab/synthetic.hpp"
#include "test_support.hpp"

using namespace reglab;

namespace {

// A pinhole (fx = fy = 100, cx = 31.5, cy = 23.5) of 64 x 48 pixels looking at a
// wall at z = 2 m: pixel (u, v) holds ((u - cx) z / fx, (v - cy) z / fy, z).
Cloud::Ptr wall_view(double z = 2.0) {
  Cloud::Ptr c(new Cloud);
  c->width = 64;
  c->height = 48;
  c->resize(64 * 48);
  for (int v = 0; v < 48; ++v)
    for (int u = 0; u < 64; ++u) {
      Point& p = (*c)[static_cast<size_t>(v) * 64 + static_cast<size_t>(u)];
      p.x = static_cast<float>((u - 31.5) * z / 100.0);
      p.y = static_cast<float>((v - 23.5) * z / 100.0);
      p.z = static_cast<float>(z);
    }
  return c;
}

Cloud points_at(const std::vector<Eigen::Vector3f>& ps) {
  Cloud c;
  for (const auto& q : ps) {
    Point p;
    p.x = q.x();
    p.y = q.y();
    p.z = q.z();
    c.push_back(p);
  }
  return c;
}

}  // namespace

TEST_CASE("depth view: an organized cloud on a pinhole's rays from its viewpoint, and no view otherwise") {
  const auto wall = wall_view();
  std::string why;
  const auto v = depth_view(*wall, &why);
  INFO(why);
  REQUIRE(v);
  // the fitted projection is K (fx = fy = 100, cx = 31.5, cy = 23.5) up to scale,
  // with a unit last row: depth along the optical axis
  Eigen::Matrix3d K;
  K << 100, 0, 31.5, 0, 100, 23.5, 0, 0, 1;
  CHECK((v->P - K).norm() < 1e-6);
  CHECK((*v->near)[0] == Approx(2.0f));
  // a file's sensor orientation is not needed (PCL's captures carry 180 degrees about x)
  Cloud turned = *wall;
  turned.sensor_orientation_ = Eigen::Quaternionf(0, 1, 0, 0);
  const auto t = depth_view(turned);
  REQUIRE(t);
  CHECK((t->P - K).norm() < 1e-6);

  // an unorganized cloud: no depth image
  Cloud flat = *wall;
  flat.width = static_cast<uint32_t>(flat.size());
  flat.height = 1;
  CHECK_FALSE(depth_view(flat, &why));
  CHECK(why.find("organized") != std::string::npos);

  // points moved without their viewpoint (as PCL's transformPointCloud does): the
  // rays no longer meet at the sensor origin. A plane moved so still fits a
  // pinhole (a homography), so the surface here is corrugated
  Cloud::Ptr bumpy = wall_view();
  for (int v2 = 0; v2 < 48; ++v2)
    for (int u = 0; u < 64; ++u) {
      Point& p = (*bumpy)[static_cast<size_t>(v2) * 64 + static_cast<size_t>(u)];
      const double z = 2.0 + 0.3 * std::sin(0.3 * u) + 0.2 * std::cos(0.25 * v2);
      p.x = static_cast<float>((u - 31.5) * z / 100.0);
      p.y = static_cast<float>((v2 - 23.5) * z / 100.0);
      p.z = static_cast<float>(z);
    }
  REQUIRE(depth_view(*bumpy));
  const Eigen::Isometry3d A = make_transform(10, Eigen::Vector3d::UnitY(), {1.0, 0.2, 0.5});
  Cloud stale = *transformed(*bumpy, A);
  stale.sensor_origin_ = bumpy->sensor_origin_;
  stale.sensor_orientation_ = bumpy->sensor_orientation_;
  CHECK_FALSE(depth_view(stale, &why));
  CHECK(why.find("pinhole") != std::string::npos);
  // moved with its viewpoint (reglab's transformed): the same camera, moved
  const auto moved = depth_view(*transformed(*bumpy, A));
  REQUIRE(moved);
  const auto before = depth_view(*bumpy);
  CHECK((moved->origin - A.translation()).norm() < 1e-5);
  CHECK((moved->P - before->moved(A).P).norm() < 1e-4);
  CHECK(before->moved(A).near == before->near);  // a moved view shares its depth image
  // a point of the moved cloud projects to its own pixel (row 10, column 20)
  const Point& p = transformed(*bumpy, A)->at(20, 10);
  const Eigen::Vector3d w = moved->P * (Eigen::Vector3d(p.x, p.y, p.z) - moved->origin);
  CHECK(w.x() / w.z() == Approx(20).margin(1e-3));
  CHECK(w.y() / w.z() == Approx(10).margin(1e-3));
}

TEST_CASE("free space: points in front of the measured wall by more than the tolerance, counted by hand") {
  const auto view = depth_view(*wall_view(2.0));
  REQUIRE(view);
  // tolerance at 2 m with a 1 cm resolution: max(3 cm, 5 cm) + 0.005 * 4 = 7 cm
  CHECK(free_space_tolerance(2.0, 0.01) == Approx(0.07));
  std::vector<Eigen::Vector3f> ps;
  // 10 points at 1 m straight ahead (in front of the wall by 1 m: violations)
  for (int i = 0; i < 10; ++i) ps.emplace_back(0.01f * i, 0.0f, 1.0f);
  // 5 points at 1.95 m (5 cm in front: within the tolerance)
  for (int i = 0; i < 5; ++i) ps.emplace_back(0.0f, 0.01f * i, 1.95f);
  // 4 behind the wall (occluded: seen, no contradiction)
  for (int i = 0; i < 4; ++i) ps.emplace_back(0.0f, 0.0f, 3.0f + i);
  // 3 outside the field of view and 2 behind the camera: not seen
  ps.emplace_back(5.0f, 0.0f, 1.0f);
  ps.emplace_back(0.0f, -5.0f, 1.0f);
  ps.emplace_back(-5.0f, 0.0f, 1.0f);
  ps.emplace_back(0.0f, 0.0f, -1.0f);
  ps.emplace_back(0.1f, 0.0f, -2.0f);
  const Cloud pts = points_at(ps);
  const FreeSpace f = free_space(*view, pts, Eigen::Isometry3d::Identity(), 0.01);
  CHECK(f.seen == 19);
  CHECK(f.violations == 10);
  CHECK(f.fraction() == Approx(10.0 / 19.0));
  // the same points given in a frame 1 m further back (T moves them 1 m forward,
  // to z = 2, 2.95, 4..7): none in front any more
  const Eigen::Isometry3d T(Eigen::Translation3d(0, 0, 1.0));
  const FreeSpace g = free_space(*view, pts, T, 0.01);
  CHECK(g.violations == 0);
  CHECK(g.seen == 19);  // the points behind the camera stay behind it (z = 0 and -1)
}

// A depth edge: columns u < 32 measured at 1 m, the others at 3 m. A point at
// 1 m (in front of the far wall by 2 m) that projects within kFreeSpaceWindow (4)
// pixels of the edge may be the near wall's, its edge moved by lateral noise: not
// counted. Five and more pixels away it is a violation.
TEST_CASE("free space: a point beside a depth edge is tested against the nearest depth within 4 pixels") {
  Cloud::Ptr c = wall_view(3.0);
  for (int v = 0; v < 48; ++v)
    for (int u = 0; u < 32; ++u) {
      Point& p = (*c)[static_cast<size_t>(v) * 64 + static_cast<size_t>(u)];
      p.x = static_cast<float>((u - 31.5) * 1.0 / 100.0);
      p.y = static_cast<float>((v - 23.5) * 1.0 / 100.0);
      p.z = 1.0f;
    }
  const auto view = depth_view(*c);
  REQUIRE(view);
  REQUIRE(kFreeSpaceWindow == 4);
  const auto at_column = [&](int u) {  // a point at 1 m on pixel (u, 24)
    return points_at({Eigen::Vector3f(static_cast<float>((u - 31.5) / 100.0), static_cast<float>(0.5 / 100.0), 1.0f)});
  };
  for (int u = 32; u <= 35; ++u) {  // 1 to 4 pixels past the edge (the last near pixel is 31)
    INFO("column " << u);
    const FreeSpace f = free_space(*view, at_column(u), Eigen::Isometry3d::Identity(), 0.01);
    CHECK(f.seen == 1);
    CHECK(f.violations == 0);
  }
  for (int u : {36, 40, 63}) {
    INFO("column " << u);
    const FreeSpace f = free_space(*view, at_column(u), Eigen::Isometry3d::Identity(), 0.01);
    CHECK(f.seen == 1);
    CHECK(f.violations == 1);
  }
  // near[] is the 9 x 9 minimum of z: 1 m up to column 35, 3 m from 36 on
  CHECK((*view->near)[24 * 64 + 35] == Approx(1.0f));
  CHECK((*view->near)[24 * 64 + 36] == Approx(3.0f));
}

// The near image against a brute-force minimum: on a real capture (NaN pixels,
// depth edges, the image border), each pixel's value is the least depth of the
// (2 kFreeSpaceWindow + 1)^2 pixels around it, NaN ignored, NaN where all are;
// the depths computed as depth_view computes them (its projection P, the pixel
// test). Stated tolerance: none, the same floats.
TEST_CASE("depth view: the near image is the window minimum of the depths, NaN ignored, to the bit") {
  const Frame capture = load_frame(test::data_file("pcl-pairwise/capture0001.pcd"));
  const Cloud& c = *capture.cloud;
  const auto v = depth_view(c);
  REQUIRE(v);
  const int w = v->width, h = v->height, k = kFreeSpaceWindow;
  std::vector<float> z(c.size(), std::numeric_limits<float>::quiet_NaN());
  size_t nan = 0;
  for (int r = 0; r < h; ++r)
    for (int col = 0; col < w; ++col) {
      const size_t i = static_cast<size_t>(r) * static_cast<size_t>(w) + static_cast<size_t>(col);
      if (!is_finite(c[i])) {
        ++nan;
        continue;
      }
      const Eigen::Vector3d q = v->P * (Eigen::Vector3d(c[i].x, c[i].y, c[i].z) - v->origin);
      if (q.z() > 1e-9 && std::abs(q.x() / q.z() - col) <= 0.5 && std::abs(q.y() / q.z() - r) <= 0.5)
        z[i] = static_cast<float>(q.z());
    }
  REQUIRE(nan > 10000);  // the capture's invalid pixels: NaN holes and borders to skip
  size_t differ = 0, all_nan = 0;
  for (int r = 0; r < h; ++r)
    for (int col = 0; col < w; ++col) {
      float m = std::numeric_limits<float>::infinity();
      for (int j = std::max(0, r - k); j <= std::min(h - 1, r + k); ++j)
        for (int i = std::max(0, col - k); i <= std::min(w - 1, col + k); ++i) {
          const float x = z[static_cast<size_t>(j) * static_cast<size_t>(w) + static_cast<size_t>(i)];
          if (x < m) m = x;
        }
      const float got = (*v->near)[static_cast<size_t>(r) * static_cast<size_t>(w) + static_cast<size_t>(col)];
      if (std::isinf(m)) {
        ++all_nan;
        differ += !std::isnan(got);
      } else {
        differ += std::memcmp(&m, &got, sizeof m) != 0;
      }
    }
  INFO(all_nan << " pixels with nothing measured within the window");
  CHECK(all_nan > 0);
  CHECK(differ == 0);
}
