// Reading a cloud file into a Cloud (reglab::load_cloud), per format the
// shipped data uses (issue 20: "reads clouds without needless copies"):
//   capture   PCL's Kinect capture, 640 x 480, binary_compressed x y z
//   learn17   the mOSD scene, 640 x 480, binary_compressed x y z rgba
//   room      a simulated Kinect V2 view, 512 x 424, binary x y z rgb
//   ascii     the capture written as an ASCII PCD (x y z), once, in a temporary folder
// Its loops read into memory the process has already touched, so they leave out
// the page faults of a fresh process, which dominate a `reglab run`'s read.
// `--once FILE...` reads each file once, in this process, and prints the
// milliseconds: one file per process measures what `reglab run` pays (run it
// under the GLIBC_TUNABLES value reglab re-runs itself with: cli/huge_pages.cpp,
// `reglab -vv run` prints it). A
// before/after comparison: alternate runs with LD_LIBRARY_PATH pointing at the
// other build's libreglab_core.
// Run: build/bin/reglab_bench_load [--benchmark_filter=...] | --once FILE...
// Data: the repository's data/ folder; the room view is simulated on first use.
#include <benchmark/benchmark.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>

#include <unistd.h>

#include "bench_support.hpp"
#include "reglab/cloud.hpp"
#include "reglab/cloud_io.hpp"
#include "reglab/registry.hpp"

namespace {

namespace fs = std::filesystem;

std::string data_dir() { return std::string(REGLAB_BENCH_SOURCE_DIR) + "/data"; }

fs::path scratch() {
  static const fs::path dir = [] {
    fs::path d = fs::temp_directory_path() / ("reglab_bench_load_" + std::to_string(::getpid()));
    fs::create_directories(d);
    return d;
  }();
  return dir;
}

// the capture as an ASCII PCD, x y z with 9 digits
std::string ascii_capture() {
  static const std::string path = [] {
    const auto cloud = reglab::load_cloud(data_dir() + "/pcl-pairwise/capture0001.pcd");
    const std::string p = (scratch() / "capture_ascii.pcd").string();
    std::ofstream out(p);
    out << "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH " << cloud->width << "\nHEIGHT "
        << cloud->height << "\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " << cloud->size() << "\nDATA ascii\n"
        << std::setprecision(9);
    for (const auto& q : *cloud) out << q.x << ' ' << q.y << ' ' << q.z << '\n';
    return p;
  }();
  return path;
}

// one simulated room view, as reglab simulate writes it
std::string room_view() {
  static const std::string path = [] {
    const auto& entry = reglab::bench::registry().require(reglab::Kind::Source, "kinect2");
    const auto source = reglab::bench::registry().create<reglab::Source>("kinect2", entry.info->params.with({}));
    const std::string p = (scratch() / "room.pcd").string();
    reglab::save_cloud(p, *source->next()->cloud);
    return p;
  }();
  return path;
}

void load(benchmark::State& state, const std::string& path) {
  size_t points = 0;
  for (auto _ : state) {
    const auto cloud = reglab::load_cloud(path);
    points = cloud->size();
    benchmark::DoNotOptimize(cloud->points.data());
  }
  state.counters["points"] = static_cast<double>(points);
}

void BM_load_capture(benchmark::State& s) { load(s, data_dir() + "/pcl-pairwise/capture0001.pcd"); }
void BM_load_learn17(benchmark::State& s) { load(s, data_dir() + "/mosd/learn17.pcd"); }
void BM_load_room(benchmark::State& s) { load(s, room_view()); }
void BM_load_ascii(benchmark::State& s) { load(s, ascii_capture()); }

BENCHMARK(BM_load_capture)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_load_learn17)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_load_room)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_load_ascii)->Unit(benchmark::kMillisecond);

}  // namespace

int main(int argc, char** argv) {
  if (argc > 1 && std::string(argv[1]) == "--once") {
    for (int i = 2; i < argc; ++i) {
      const auto t0 = std::chrono::steady_clock::now();
      const auto cloud = reglab::load_cloud(argv[i]);
      const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      std::printf("%s %zu points %.2f ms\n", argv[i], cloud->size(), ms);
    }
    return 0;
  }
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  std::error_code ec;
  fs::remove_all(scratch(), ec);
  return 0;
}
