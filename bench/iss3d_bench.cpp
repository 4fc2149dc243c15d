// ISS3D detection time, the per-point implementation (PCL k-d tree query per point
// and radius; tests/determinism/iss3d_reference.hpp, the plugin as of 8c4f971)
// against the plugin (batched reglab::NearestNeighbours searches), with 1 and 2
// threads, on what `reglab reconstruct pipelines/sequence/paper-best.yaml` detects
// on: a view of the simulated 36-view room pan, voxel grid 1 cm, normals 3res, then
// its 2 cm coarse copy, salient_radius 4res, non_max_radius 4res. The two give the
// same key points (tests/determinism checks it bit for bit).
// Run: build/bin/reglab_bench_iss3d [--benchmark_filter=...]
// Measured (speed4, 2 shared cores at load 5.1-5.3, median of 3, nice -n 10):
//   per_point/1 826 ms, per_point/2 824 ms wall (408 ms CPU on the caller);
//   batched/1   199 ms, batched/2   321 ms wall (159 ms). With the other agent on
//   both cores, 2 threads gained nothing on either side; the sequence prepares views
//   on one thread, so batched/1 is what `reconstruct` pays.
#include <benchmark/benchmark.h>

#include <filesystem>
#include <fstream>

#include "bench_support.hpp"
#include "iss3d_reference.hpp"
#include "reglab/cloud.hpp"
#include "reglab/engine/data.hpp"
#include "reglab/registry.hpp"

namespace {

using reglab::bench::registry;

template <class T>
std::shared_ptr<T> make(reglab::Kind kind, const std::string& name, const std::map<std::string, std::string>& v) {
  return registry().create<T>(name, registry().require(kind, name).info->params.with(v));
}

const std::map<std::string, std::string> kRadii = {{"salient_radius", "4res"}, {"non_max_radius", "4res"}};

const reglab::Frame& coarse_view() {
  static const reglab::Frame f = [] {
    const auto dir = std::filesystem::temp_directory_path() / "reglab_bench_iss3d";
    std::filesystem::create_directories(dir);
    const std::string yaml = (dir / "data.yaml").string();
    std::ofstream(yaml) << "reglab: 1\ndata:\n  source: {kinect2: {views: 36, seed: 3}}\n"
                           "  frames: {source: 1, target: 0}\n";
    const reglab::Frame raw = reglab::load_pair(reglab::load_data(yaml, registry()), registry()).source;
    auto fine = make<reglab::Filter>(reglab::Kind::Filter, "voxel_grid", {{"leaf", "1cm"}});
    auto normals = make<reglab::Filter>(reglab::Kind::Filter, "normals", {{"radius", "3res"}});
    auto coarse = make<reglab::Filter>(reglab::Kind::Filter, "voxel_grid", {{"leaf", "2cm"}});
    reglab::Frame out = coarse->apply(normals->apply(fine->apply(raw)));
    out.resolution = reglab::cloud_resolution(out.cloud);
    return out;
  }();
  return f;
}

void per_point(benchmark::State& state) {
  const reglab::Frame& f = coarse_view();
  const auto p = registry().require(reglab::Kind::Detector, "iss3d").info->params.with(kRadii);
  reglab::test::IssReference s;
  s.salient_radius = p.length("salient_radius").metres(f.resolution);
  s.non_max_radius = p.length("non_max_radius").metres(f.resolution);
  s.gamma_21 = p.real("gamma_21");
  s.gamma_32 = p.real("gamma_32");
  s.min_neighbors = static_cast<int>(p.integer("min_neighbors"));
  s.threads = static_cast<int>(state.range(0));
  size_t n = 0;
  for (auto _ : state) {
    const auto kp = reglab::test::iss3d_reference(f.cloud, s);
    n = kp.size();
    benchmark::DoNotOptimize(kp);
  }
  state.counters["keypoints"] = static_cast<double>(n);
  state.counters["points"] = static_cast<double>(f.cloud->size());
}

void batched(benchmark::State& state) {
  const reglab::Frame& f = coarse_view();
  auto values = kRadii;
  values["threads"] = std::to_string(state.range(0));
  auto detector = make<reglab::Detector>(reglab::Kind::Detector, "iss3d", values);
  size_t n = 0;
  for (auto _ : state) {
    const auto kp = detector->detect(f);
    n = kp.size();
    benchmark::DoNotOptimize(kp);
  }
  state.counters["keypoints"] = static_cast<double>(n);
  state.counters["points"] = static_cast<double>(f.cloud->size());
}

}  // namespace

BENCHMARK(per_point)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(batched)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_MAIN();
