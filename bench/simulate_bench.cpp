// Speed of the kinect2 simulator: one 512x424 frame of the built-in room.
// Run: build/bin/reglab_bench_simulate [--benchmark_filter=...]
#include <benchmark/benchmark.h>

#include "bench_support.hpp"
#include "reglab/registry.hpp"

namespace {

using reglab::bench::registry;

void simulate(benchmark::State& state, std::map<std::string, std::string> params) {
  const auto& entry = registry().require(reglab::Kind::Source, "kinect2");
  params["views"] = "360";
  params["threads"] = std::to_string(state.range(0));
  auto source = registry().create<reglab::Source>("kinect2", entry.info->params.with(params));
  size_t points = 0;
  for (auto _ : state) {
    auto f = source->next();
    if (!f) {
      state.PauseTiming();
      source = registry().create<reglab::Source>("kinect2", entry.info->params.with(params));
      f = source->next();
      state.ResumeTiming();
    }
    points = f->cloud->size();
    benchmark::DoNotOptimize(f);
  }
  state.counters["pixels"] = static_cast<double>(points);
}

void all_noise(benchmark::State& s) { simulate(s, {}); }
void no_noise(benchmark::State& s) { simulate(s, {{"noise", "false"}}); }

}  // namespace

BENCHMARK(all_noise)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(no_noise)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_MAIN();
