// Time per ICP iteration, point-to-point vs point-to-plane (issue 8.3: point-to-
// point must be within 1.5x of point-to-plane), on a real pair: PCL's
// capture0001.pcd -> capture0002.pcd, 1 cm voxel grid, normals at 3res, from
// identity. Both run exactly `iterations` iterations (criteria off), so the time
// per iteration is the time over the iterations the counter reports. The net_*
// benchmarks give the time of one more iteration, the per-registration setup
// taken out (issue 19: gicp against point-to-plane).
// Run: build/bin/reglab_bench_icp [--benchmark_filter=...]
// Data: the repository's data/ folder.
#include <benchmark/benchmark.h>

#include <chrono>
#include <cstdlib>
#include <fstream>
#include <map>

#include "reglab/cloud.hpp"
#include "bench_support.hpp"
#include "reglab/registry.hpp"

namespace {

using reglab::bench::registry;

std::string data_dir() { return std::string(REGLAB_BENCH_SOURCE_DIR) + "/data"; }

template <class T>
std::shared_ptr<T> make(reglab::Kind kind, const std::string& name, const std::map<std::string, std::string>& v) {
  return registry().create<T>(name, registry().require(kind, name).info->params.with(v));
}

struct Pair {
  reglab::Frame source, target;
  bool ok = false;
};

const Pair& pair() {
  static const Pair p = [] {
    Pair out;
    const std::string a = data_dir() + "/pcl-pairwise/capture0001.pcd", b = data_dir() + "/pcl-pairwise/capture0002.pcd";
    if (!std::ifstream(a) || !std::ifstream(b)) return out;
    auto voxel = make<reglab::Filter>(reglab::Kind::Filter, "voxel_grid", {{"leaf", "1cm"}});
    auto normals = make<reglab::Filter>(reglab::Kind::Filter, "normals", {{"radius", "3res"}});
    auto prep = [&](const std::string& path) {
      reglab::Frame f;
      f.id = path;
      f.cloud = reglab::load_cloud(path);
      f = normals->apply(voxel->apply(f));
      f.resolution = reglab::cloud_resolution(f.cloud);
      return f;
    };
    out.source = prep(a);
    out.target = prep(b);
    const double res = reglab::pair_resolution(out.source.resolution, out.target.resolution);
    out.source.resolution = out.target.resolution = res;
    out.ok = true;
    return out;
  }();
  return p;
}

// `name` running exactly `iterations` iterations (criteria off) on state.range(0) threads.
std::shared_ptr<reglab::Refiner> capped(const std::string& name, long iterations, const benchmark::State& state,
                                        std::map<std::string, std::string> values = {}) {
  values.insert({{"max_iterations", std::to_string(iterations)},
                 {"transformation_epsilon", "0"},
                 {"relative_rmse", "0"},
                 {"threads", std::to_string(state.range(0))}});
  return make<reglab::Refiner>(reglab::Kind::Refiner, name, values);
}

void icp(benchmark::State& state, const std::string& name) {
  const Pair& p = pair();
  if (!p.ok) {
    state.SkipWithError("data/pcl-pairwise/capture0001.pcd or capture0002.pcd absent");
    return;
  }
  const long iterations = 20;
  auto refiner = capped(name, iterations, state);
  int done = 0;
  for (auto _ : state) {
    const auto r = refiner->refine(p.source, p.target, Eigen::Isometry3d::Identity());
    done = r.iterations;
    benchmark::DoNotOptimize(r);
  }
  state.counters["iterations"] = done;
  // seconds per ICP iteration (the whole refine call, setup included, over its iterations)
  state.counters["per_iteration"] =
      benchmark::Counter(static_cast<double>(done), benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
  state.counters["source_points"] = static_cast<double>(p.source.cloud->size());
}

// Seconds per iteration without the per-registration work (target tree, GICP's
// covariances, symmetric ICP's source normals): each round times a refine of
// 1 + kNet iterations and one of 1 iteration, and the difference over kNet is
// the cost of one more iteration (correspondence search, sums, 6x6 solve).
// Issue 19's "gicp at most 1.5x point-to-plane's time per iteration" is this
// counter's ratio.
void icp_net(benchmark::State& state, const std::string& name, const std::map<std::string, std::string>& extra = {}) {
  const Pair& p = pair();
  if (!p.ok) {
    state.SkipWithError("data/pcl-pairwise/capture0001.pcd or capture0002.pcd absent");
    return;
  }
  const long kNet = 20;
  const auto one = capped(name, 1, state, extra), more = capped(name, 1 + kNet, state, extra);
  using clock = std::chrono::steady_clock;
  double net = 0, setup = 0;
  int done = 0;
  for (auto _ : state) {
    const auto t0 = clock::now();
    const auto a = one->refine(p.source, p.target, Eigen::Isometry3d::Identity());
    const auto t1 = clock::now();
    const auto b = more->refine(p.source, p.target, Eigen::Isometry3d::Identity());
    const auto t2 = clock::now();
    done = b.iterations - a.iterations;
    const double first = std::chrono::duration<double>(t1 - t0).count();
    net += std::chrono::duration<double>(t2 - t1).count() - first;
    setup += first;
    benchmark::DoNotOptimize(a);
    benchmark::DoNotOptimize(b);
  }
  if (done != kNet) {
    state.SkipWithError("the refiner stopped before its iteration cap: the difference is not kNet iterations");
    return;
  }
  const auto rounds = static_cast<double>(state.iterations());
  state.counters["net_per_iteration_ms"] = 1e3 * net / (rounds * kNet);
  state.counters["one_iteration_refine_ms"] = 1e3 * setup / rounds;  // setup plus one iteration
}

void point_to_point(benchmark::State& s) { icp(s, "icp_point_to_point"); }
void point_to_plane(benchmark::State& s) { icp(s, "icp_point_to_plane"); }
void net_point_to_plane(benchmark::State& s) { icp_net(s, "icp_point_to_plane"); }
void net_gicp(benchmark::State& s) { icp_net(s, "gicp"); }
void net_gicp_neighbours(benchmark::State& s) { icp_net(s, "gicp", {{"covariance_from", "neighbours"}}); }
void net_symmetric_icp(benchmark::State& s) { icp_net(s, "symmetric_icp"); }

}  // namespace

BENCHMARK(point_to_point)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(point_to_plane)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(net_point_to_plane)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(net_gicp)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(net_gicp_neighbours)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(net_symmetric_icp)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_MAIN();
