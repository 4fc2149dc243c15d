// The one trajectory parser (reglab/trajectory_io.hpp): every accepted form gives
// the same poses, errors name file:line, and what `reglab reconstruct` writes
// (trajectory.tum, trajectory.log) reads back as the poses it wrote.
#include <filesystem>

#include "reglab/errors.hpp"
#include "reglab/metrics.hpp"
#include "reglab/engine/sequence.hpp"
#include "reglab/synthetic.hpp"
#include "reglab/trajectory_io.hpp"
#include "test_support.hpp"

using namespace reglab;
using Catch::Matchers::Contains;
namespace fs = std::filesystem;

namespace {
std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "no InputError";
}

// two poses: identity, and 90 degrees about z then (1, 2, 3)
const char* kTumStamped = "# timestamp tx ty tz qx qy qz qw\n1.5 0 0 0 0 0 0 1\n2.5 1 2 3 0 0 0.70710678118 0.70710678118\n";
const char* kTum = "0 0 0 0 0 0 1\n1 2 3 0 0 0.70710678118 0.70710678118\n";
const char* kMatrices = "1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1\n0 -1 0 1 1 0 0 2 0 0 1 3 0 0 0 1\n";
const char* kLog = "0 0 1\n1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n1 1 2\n0 -1 0 1\n1 0 0 2\n0 0 1 3\n0 0 0 1\n";

void check_two_poses(const std::vector<Eigen::Isometry3d>& poses) {
  REQUIRE(poses.size() == 2);
  CHECK(poses[0].isApprox(Eigen::Isometry3d::Identity(), 1e-9));
  const Eigen::Isometry3d expected = make_transform(90, Eigen::Vector3d::UnitZ(), {1, 2, 3});
  CHECK(rotation_error_deg(poses[1], expected) < 1e-6);
  CHECK(translation_error_m(poses[1], expected) < 1e-9);
}
}  // namespace

TEST_CASE("read_trajectory reads TUM with and without timestamps, 4x4 rows and Redwood .log alike") {
  const std::string dir = test::temp_dir("trajectory_io_forms");
  test::write_file(dir + "/stamped.txt", kTumStamped);
  test::write_file(dir + "/tum.txt", kTum);
  test::write_file(dir + "/rows.txt", kMatrices);
  test::write_file(dir + "/poses.log", kLog);
  for (const char* f : {"stamped.txt", "tum.txt", "rows.txt", "poses.log"}) {
    INFO(f);
    check_two_poses(read_trajectory(dir + "/" + f));
  }
  const auto stamped = read_tum_trajectory(dir + "/stamped.txt");
  REQUIRE(stamped.size() == 2);
  CHECK(stamped[0].t == 1.5);
  CHECK(stamped[1].t == 2.5);
  const auto log = read_redwood_log(dir + "/poses.log");
  REQUIRE(log.size() == 2);
  CHECK(log[1].first == 1);
}

TEST_CASE("read_trajectory names the file and line of a bad pose") {
  const std::string dir = test::temp_dir("trajectory_io_errors");
  test::write_file(dir + "/word.txt", "0 0 0 0 0 0 1\n0 0 zero 0 0 0 1\n");
  CHECK_THAT(error_of([&] { read_trajectory(dir + "/word.txt"); }),
             Contains("word.txt:2") && Contains("'zero' is not a number"));
  test::write_file(dir + "/five.txt", "0 0 0 0 0 0 1\n\n# a comment\n1 2 3 4 5\n");
  CHECK_THAT(error_of([&] { read_trajectory(dir + "/five.txt"); }), Contains("five.txt:4") && Contains("5 numbers"));
  test::write_file(dir + "/quat.txt", "0 0 0 0 0 0 2\n");
  CHECK_THAT(error_of([&] { read_trajectory(dir + "/quat.txt"); }), Contains("quat.txt:1") && Contains("unit length"));
  test::write_file(dir + "/short.log", "0 0 1\n1 0 0 0\n0 1 0 0\n");
  CHECK_THAT(error_of([&] { read_trajectory(dir + "/short.log"); }), Contains("ends inside an entry"));
  CHECK_THAT(error_of([&] { read_trajectory(dir + "/missing.txt"); }), Contains("no such trajectory file"));
}

TEST_CASE("the trajectories reconstruct writes read back as its poses") {
  SequenceResult r;
  for (int k = 0; k < 5; ++k) {
    ViewRecord v;
    v.index = static_cast<size_t>(k);
    v.timestamp = 10 + 0.5 * k;
    v.pose = make_transform(37.0 * k, Eigen::Vector3d(0.2, 1, 0.1).normalized(), {0.1 * k, -0.3 * k, 1.5});
    v.odometry = v.pose;
    r.views.push_back(v);
  }
  const std::string dir = test::temp_dir("trajectory_io_roundtrip");
  write_sequence_outputs(r, dir);
  for (const char* f : {"trajectory.tum", "trajectory.log"}) {
    INFO(f);
    const auto poses = read_trajectory((fs::path(dir) / f).string());
    REQUIRE(poses.size() == r.views.size());
    for (size_t k = 0; k < poses.size(); ++k) {
      CHECK(rotation_error_deg(poses[k], r.views[k].pose) < 1e-5);  // 9 significant digits written
      CHECK(translation_error_m(poses[k], r.views[k].pose) < 1e-7);
    }
  }
  const auto stamped = read_tum_trajectory((fs::path(dir) / "trajectory.tum").string());
  REQUIRE(stamped.size() == 5);
  CHECK(stamped[3].t == Approx(11.5));
}
