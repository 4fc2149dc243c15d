// detector_counts: how many key points each detector finds with its defaults (or
// given parameters) on given scans, after the preprocessing of pipelines/paper/
// (voxel grid, normals at 3res). The tables of the detectors' READMEs come from
// it (issue 22: defaults that give a usable number of key points on every kind
// of scan). A measurement tool, not a test: the tests assert the floors.
//
//   detector_counts [--leaf 1cm] [--threads N] [--plugins DIR] [--set DET.KEY=VALUE]... DET[,DET...] FILE...
//
// --plugins DIR loads the plugins from DIR instead of this build tree's (e.g. another
// checkout's build, to measure before and after a change with the same tool).
//
// One line per file and detector: file, points after preprocessing, resolution
// (mm), detector, key points, seconds of detection, and the 10/50/90 % quantiles of
// the key points' scores (what a relative threshold is chosen from).
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <iostream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "reglab/cloud.hpp"
#include "reglab/errors.hpp"
#include "reglab/engine/pipeline.hpp"
#include "reglab/registry.hpp"
#include "reglab/threads.hpp"

namespace {

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::stringstream in(s);
  std::string item;
  while (std::getline(in, item, sep))
    if (!item.empty()) out.push_back(item);
  return out;
}

// The q-quantile of `v` (nearest rank below), 0 when empty.
float quantile(std::vector<float> v, double q) {
  if (v.empty()) return 0.0f;
  std::sort(v.begin(), v.end());
  return v[static_cast<size_t>(q * static_cast<double>(v.size() - 1))];
}

int usage() {
  std::cerr << "usage: detector_counts [--leaf 1cm] [--threads N] [--plugins DIR] [--set DET.KEY=VALUE]... DET[,DET...] "
               "FILE...\n";
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  std::string leaf = "1cm", plugins = REGLAB_PLUGIN_DIR;
  int threads = 0;
  std::map<std::string, std::map<std::string, std::string>> set;  // detector -> key -> value
  std::vector<std::string> positional;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if ((a == "--leaf" || a == "--threads" || a == "--set" || a == "--plugins") && i + 1 >= argc) return usage();
    if (a == "--leaf") {
      leaf = argv[++i];
    } else if (a == "--plugins") {
      plugins = argv[++i];
    } else if (a == "--threads") {
      threads = std::stoi(argv[++i]);
    } else if (a == "--set") {
      const std::string kv = argv[++i];
      const auto dot = kv.find('.'), eq = kv.find('=');
      if (dot == std::string::npos || eq == std::string::npos || eq < dot) return usage();
      set[kv.substr(0, dot)][kv.substr(dot + 1, eq - dot - 1)] = kv.substr(eq + 1);
    } else {
      positional.push_back(a);
    }
  }
  if (positional.size() < 2) return usage();
  spdlog::set_level(spdlog::level::err);
  try {
    if (threads > 0) reglab::set_process_thread_budget(threads);
    reglab::Registry registry;
    registry.add_directory(plugins);
    const std::vector<std::string> detectors = split(positional[0], ',');
    // the preprocessing of pipelines/paper/*.yaml, with the leaf given
    const std::string yaml = "reglab: 1\nname: detector-counts\npreprocess:\n  - voxel_grid: {leaf: " + leaf +
                             "}\n  - normals: {radius: 3res}\n"
                             "refiner: {icp_point_to_plane: {}}\n";  // a pipeline needs a stage; never run
    const reglab::Pipeline pre(reglab::parse_pipeline(yaml, "detector_counts", registry), registry);
    std::printf("%-40s %8s %7s %-10s %9s %8s %10s %10s %10s\n", "file", "points", "res_mm", "detector", "keypoints",
                "seconds", "score_q10", "score_q50", "score_q90");
    for (size_t f = 1; f < positional.size(); ++f) {
      const reglab::Frame frame = pre.preprocess(reglab::load_frame(positional[f]));
      for (const std::string& name : detectors) {
        const auto& entry = registry.require(reglab::Kind::Detector, name);
        const auto det = registry.create<reglab::Detector>(name, entry.info->params.with(set[name], name));
        const auto t0 = std::chrono::steady_clock::now();
        const reglab::Keypoints kp = det->detect(frame);
        const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        std::printf("%-40s %8zu %7.2f %-10s %9zu %8.2f %10.3g %10.3g %10.3g\n", positional[f].c_str(),
                    frame.cloud->size(), frame.resolution * 1000, name.c_str(), kp.size(), s, quantile(kp.scores, 0.1),
                    quantile(kp.scores, 0.5), quantile(kp.scores, 0.9));
        std::fflush(stdout);
      }
    }
  } catch (const reglab::InputError& e) {
    std::cerr << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << e.what() << "\n";
    return 1;
  }
  return 0;
}
