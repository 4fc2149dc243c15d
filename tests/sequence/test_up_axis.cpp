// The up axis of a reconstruction from the data (issue 17.8): the cameras' mean
// up, refined by the model's horizontal surfaces; and the caption that says it.
#include <cmath>

#include "../../core/src/sequence/caption.hpp"
#include "reglab/engine/sequence/up_axis.hpp"
#include "test_support.hpp"

using namespace reglab;
using Catch::Matchers::Contains;

namespace {

double angle_deg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)) * 180 / M_PI;
}

// A room corner: a floor (normal `up`) of 2 x 2 m and a wall of 2 x 1 m, 2 cm apart.
Cloud corner(const Eigen::Vector3d& up, const Eigen::Vector3d& origin) {
  const Eigen::Vector3d a = up.unitOrthogonal(), b = up.cross(a);
  Cloud c;
  auto add = [&](const Eigen::Vector3d& x) {
    Point p;
    p.getVector3fMap() = x.cast<float>();
    c.push_back(p);
  };
  for (int i = 0; i < 100; ++i)
    for (int j = 0; j < 100; ++j) add(origin + 0.02 * i * a + 0.02 * j * b);
  for (int i = 0; i < 100; ++i)
    for (int k = 1; k < 50; ++k) add(origin + 0.02 * i * a + 0.02 * k * up);
  return c;
}

// A camera at `at` looking along `forward` with its image y along `down`.
Eigen::Isometry3d camera(const Eigen::Vector3d& at, const Eigen::Vector3d& forward, const Eigen::Vector3d& down) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  const Eigen::Vector3d z = forward.normalized(), y = (down - down.dot(z) * z).normalized();
  T.linear().col(0) = y.cross(z);
  T.linear().col(1) = y;
  T.linear().col(2) = z;
  T.translation() = at;
  return T;
}

}  // namespace

TEST_CASE("up: a z-up world seen by cameras pitched 20 degrees down is +z, from the floor") {
  const Eigen::Vector3d z = Eigen::Vector3d::UnitZ();
  std::vector<Eigen::Isometry3d> cams;
  for (int k = 0; k < 4; ++k) {  // a quarter turn, each looking 20 degrees below the horizon
    const double yaw = 0.4 * k, pitch = 20 * M_PI / 180;
    const Eigen::Vector3d f(std::cos(yaw) * std::cos(pitch), std::sin(yaw) * std::cos(pitch), -std::sin(pitch));
    cams.push_back(camera({1, 1, 1.5}, f, -z));
  }
  const Cloud room = corner(z, Eigen::Vector3d::Zero());
  const UpAxis cameras_only = estimate_up(cams, nullptr);
  CHECK(angle_deg(cameras_only.up, z) > 5);  // the cameras alone are tilted
  CHECK_THAT(cameras_only.source, Contains("cameras' mean -y"));
  const UpAxis u = estimate_up(cams, &room);
  INFO(u.source);
  CHECK(angle_deg(u.up, z) < 0.5);
  CHECK_THAT(u.source, Contains("horizontal surfaces"));
}

TEST_CASE("up: ground truth in camera coordinates (Redwood, TUM: y down) gives -y, not +z") {
  const Eigen::Vector3d y = Eigen::Vector3d::UnitY();
  // camera 0 is the world: the floor 1.2 m below it, along +y
  std::vector<Eigen::Isometry3d> cams = {Eigen::Isometry3d::Identity(),
                                          camera({0.3, 0, 0.1}, {0.2, 0.05, 1}, y)};
  const Cloud room = corner(-y, Eigen::Vector3d(-1, 1.2, 0.5));
  const UpAxis u = estimate_up(cams, &room);
  CHECK(angle_deg(u.up, -y) < 0.5);
}

TEST_CASE("up: cameras that disagree and no model give +z, said so") {
  std::vector<Eigen::Isometry3d> cams;
  for (int k = 0; k < 8; ++k)  // rolled all the way round the optical axis
    cams.push_back(Eigen::Isometry3d(Eigen::AngleAxisd(k * M_PI / 4, Eigen::Vector3d::UnitZ())));
  const UpAxis u = estimate_up(cams, nullptr);
  CHECK(u.up == Eigen::Vector3d::UnitZ());
  CHECK_THAT(u.source, Contains("disagree"));
}

TEST_CASE("captions: a band above the picture with the text in black") {
  std::vector<std::uint8_t> img(200 * 10 * 3, 255);
  const int h = add_caption(img, 200, 10, "UP (0.00, -1.00, 0.00)");
  // 22 characters at 2x take 264 px: more than 200, so drawn at 1x
  CHECK(h == 10 + 7 + 8);
  REQUIRE(img.size() == 200u * h * 3);
  size_t dark = 0;
  for (int row = 0; row < 15; ++row)
    for (int x = 0; x < 200; ++x) dark += img[(static_cast<size_t>(row) * 200 + x) * 3] == 0;
  CHECK(dark > 50);
  // the picture itself moved down unchanged (white here)
  for (size_t k = static_cast<size_t>(15) * 200 * 3; k < img.size(); ++k) REQUIRE(img[k] == 255);
}
