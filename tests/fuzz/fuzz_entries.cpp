#include "fuzz_entries.hpp"

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <stdexcept>
#include <fstream>

#include "reglab/cloud.hpp"
#include "reglab/engine/data.hpp"
#include "reglab/errors.hpp"
#include "reglab/engine/pipeline.hpp"
#include "reglab/registry.hpp"
#include "trajectory_io.hpp"

namespace fs = std::filesystem;

namespace reglab::fuzz {

namespace {

// The readers take paths: one scratch file per process and extension.
std::string scratch(const std::string& ext, const std::uint8_t* data, std::size_t size) {
  const fs::path dir = fs::temp_directory_path() / ("reglab-fuzz-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const std::string path = (dir / ("input" + ext)).string();
  std::ofstream(path, std::ios::binary | std::ios::trunc).write(reinterpret_cast<const char*>(data),
                                                                static_cast<std::streamsize>(size));
  return path;
}

template <class F>
void expect_input_error(F&& f) {
  try {
    f();
  } catch (const InputError&) {
    // the documented outcome for bad input
  }
}

// A reader that returned must have returned what it documents; anything else is
// a silent wrong answer, reported like a crash (an exception that is not an
// InputError escapes the entry: libFuzzer aborts, the corpus test fails).
void require(bool ok, const char* what) {
  if (!ok) throw std::logic_error(std::string("reader returned a bad result: ") + what);
}

bool rigid(const Eigen::Isometry3d& T) {
  const Eigen::Matrix3d R = T.linear();
  return T.matrix().allFinite() && (R.transpose() * R - Eigen::Matrix3d::Identity()).norm() < 1e-6 &&
         std::abs(R.determinant() - 1.0) < 1e-6;
}

// load_cloud's contract (reglab/cloud.hpp): a non-empty cloud with a finite point
// and a layout (width x height) that matches its size.
void check_cloud(const Cloud::Ptr& c) {
  require(c != nullptr, "null cloud");
  require(!c->empty(), "empty cloud");
  require(count_finite(*c) >= 1, "no finite point");
  require(static_cast<size_t>(c->width) * c->height == c->size(), "width x height != size");
}

Registry& registry() {
  // the pipeline reader needs plugin tables; the build tree's plugins. It is
  // not const because a pipeline's plugin_paths may add directories (only when
  // allowed, and the fuzz entry never allows it).
  static Registry r = [] {
    Registry reg;
    reg.add_directory(REGLAB_FUZZ_PLUGIN_DIR);
    return reg;
  }();
  return r;
}

}  // namespace

int fuzz_pcd(const std::uint8_t* data, std::size_t size) {
  const std::string path = scratch(".pcd", data, size);
  expect_input_error([&] { check_cloud(load_cloud(path)); });
  return 0;
}

int fuzz_ply(const std::uint8_t* data, std::size_t size) {
  const std::string path = scratch(".ply", data, size);
  expect_input_error([&] { check_cloud(load_cloud(path)); });
  return 0;
}

int fuzz_yaml(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  expect_input_error([&] { parse_pipeline(text, "fuzz.yaml", registry(), {}); });
  expect_input_error([&] { parse_data(text, "fuzz.yaml", registry()); });
  return 0;
}

int fuzz_transform(const std::uint8_t* data, std::size_t size) {
  const std::string path = scratch(".txt", data, size);
  expect_input_error([&] { require(rigid(load_transform(path)), "not a rigid transform"); });
  return 0;
}

int fuzz_trajectory(const std::uint8_t* data, std::size_t size) {
  const std::string txt = scratch(".txt", data, size);
  const std::string log = scratch(".log", data, size);
  auto poses = [](const std::vector<Eigen::Isometry3d>& v) {
    for (const auto& T : v) require(rigid(T), "trajectory pose not rigid");
  };
  expect_input_error([&] { poses(kinect2::read_trajectory(txt)); });
  expect_input_error([&] { poses(kinect2::read_trajectory(log)); });
  expect_input_error([&] {
    for (const auto& s : kinect2::read_list(txt)) require(std::isfinite(s.t) && !s.value.empty(), "list entry");
  });
  expect_input_error([&] {
    const auto g = kinect2::read_groundtruth(txt);
    for (size_t i = 0; i < g.size(); ++i) {
      require(std::isfinite(g[i].t) && rigid(g[i].T), "groundtruth pose");
      require(i == 0 || g[i - 1].t <= g[i].t, "groundtruth not sorted by time");
    }
  });
  return 0;
}

Entry entry(const std::string& target) {
  if (target == "pcd") return fuzz_pcd;
  if (target == "ply") return fuzz_ply;
  if (target == "yaml") return fuzz_yaml;
  if (target == "transform") return fuzz_transform;
  if (target == "trajectory") return fuzz_trajectory;
  return nullptr;
}

}  // namespace reglab::fuzz
