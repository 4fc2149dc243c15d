#pragma once
// Partial-overlap test data for the refiner and determinism suites: neighbouring
// simulated Kinect V2 views of the built-in room (ground truth from the
// simulator's poses) and consecutive real captures, preprocessed as the shipped
// pipelines do (voxel grid, normals at 3res), with one resolution per pair. The
// simulated views use a 2 cm voxel grid for test speed (146k points per view at
// 1 cm, 40k at 2 cm); the real captures the pipelines' 1 cm.
#include <unistd.h>

#include <map>
#include <mutex>
#include <random>

#include "reglab/cloud.hpp"
#include "reglab/engine/data.hpp"
#include "reglab/metrics.hpp"
#include "reglab/nearest.hpp"
#include "reglab/synthetic.hpp"
#include "test_support.hpp"

namespace reglab::test {

inline Frame preprocess(const Frame& raw, const std::string& leaf) {
  const Registry& reg = registry();
  auto voxel = reg.create<Filter>("voxel_grid", reg.require(Kind::Filter, "voxel_grid").info->params.with({{"leaf", leaf}}));
  auto normals = reg.create<Filter>("normals", reg.require(Kind::Filter, "normals").info->params.with({{"radius", "3res"}}));
  Frame f = normals->apply(voxel->apply(raw));
  f.resolution = cloud_resolution(f.cloud);
  return f;
}

struct ViewPair {
  Frame source, target;
  Eigen::Isometry3d T_target_source = Eigen::Isometry3d::Identity();  // the truth
};

// Views `source` and `target` of a `views`-view pan of the room (360 / views
// degrees apart per step), preprocessed; cached per process.
inline const ViewPair& kinect2_pair(int views, int source = 1, int target = 0, int seed = 3) {
  static std::mutex mutex;
  static std::map<std::tuple<int, int, int, int>, ViewPair> cache;
  std::lock_guard<std::mutex> lock(mutex);
  const auto key = std::make_tuple(views, source, target, seed);
  auto it = cache.find(key);
  if (it != cache.end()) return it->second;
  // one folder per process: ctest runs test cases in parallel processes, and two
  // that asked for the same views at once removed each other's folder
  const std::string dir = temp_dir("views_" + std::to_string(::getpid()) + "_" + std::to_string(views) + "_" +
                                   std::to_string(source) + "_" + std::to_string(target) + "_" + std::to_string(seed));
  write_file(dir + "/data.yaml", "reglab: 1\ndata:\n  source: {kinect2: {views: " + std::to_string(views) +
                                     ", seed: " + std::to_string(seed) + "}}\n  frames: {source: " +
                                     std::to_string(source) + ", target: " + std::to_string(target) + "}\n");
  const FramePair raw = load_pair(load_data(dir + "/data.yaml", registry()), registry());
  REQUIRE(raw.T_target_source);
  ViewPair p;
  p.source = preprocess(raw.source, "2cm");
  p.target = preprocess(raw.target, "2cm");
  const double res = pair_resolution(p.source.resolution, p.target.resolution);
  p.source.resolution = p.target.resolution = res;
  p.T_target_source = *raw.T_target_source;
  return cache.emplace(key, p).first->second;
}

// data/pcl-pairwise/captureNNNN.pcd preprocessed.
inline Frame capture(int k) {
  char name[64];
  std::snprintf(name, sizeof name, "pcl-pairwise/capture%04d.pcd", k);
  return preprocess(frame_of(load_cloud(data_file(name)), name), "1cm");
}

// The truth moved by a small error: what a coarse aligner hands over (`deg`
// about (0.3, 1, 0.2), then `t`).
inline Eigen::Isometry3d near(const Eigen::Isometry3d& T, double deg, const Eigen::Vector3d& t) {
  return make_transform(deg, Eigen::Vector3d(0.3, 1.0, 0.2), t) * T;
}

// What "recovers the motion between neighbouring views" asserts of every
// refiner: converged, within `rre_deg` / `rte_m` of the truth (the `_30` bounds at
// 30 % overlap, the 8-view pan), and, with `rmse_falls`, the RMSE of the last
// iteration below the first's. The defaults are the paper refiners' stated
// tolerances (test_icp.cpp): 0.1 degrees (0.3 at 30 % overlap) and 5 mm, a
// quarter of the 2 cm voxel.
struct ViewTolerance {
  double rre_deg = 0.1, rre_deg_30 = 0.3;
  double rte_m = 0.005, rte_m_30 = 0.005;
  bool rmse_falls = true;
  ViewTolerance& rte_at_30(double m) {
    rte_m_30 = m;
    return *this;
  }
  ViewTolerance& rmse_not_compared() {
    rmse_falls = false;
    return *this;
  }
};
// r: a refinement of `pair` (views `views` of the pan apart); `what` names it in
// the failure message (refiner, views, anything else worth printing).
inline void check_recovers(const RefineResult& r, const ViewPair& pair, int views, const std::string& what,
                           const ViewTolerance& tol = {}) {
  const double rre = rotation_error_deg(r.T_target_source, pair.T_target_source);
  const double rte = translation_error_m(r.T_target_source, pair.T_target_source);
  INFO(what << ", " << views << " views: rre " << rre << " deg, rte " << rte << " m, fitness " << r.fitness
            << ", iterations " << r.iterations << ", reason '" << r.reason << "'");
  CHECK(r.converged);
  CHECK(rre < (views == 8 ? tol.rre_deg_30 : tol.rre_deg));
  CHECK(rte < (views == 8 ? tol.rte_m_30 : tol.rte_m));
  if (tol.rmse_falls) {
    REQUIRE_FALSE(r.rmse_per_iteration.empty());
    CHECK(r.rmse_per_iteration.back() < r.rmse_per_iteration.front());
  }
}

inline std::shared_ptr<Refiner> refiner(const std::string& name, const std::map<std::string, std::string>& values = {}) {
  const auto& info = *registry().require(Kind::Refiner, name).info;
  return registry().create<Refiner>(name, info.params.with(values));
}

// A square plane z = `z` on a regular grid, normals +z, shifted `shift_x` along x.
inline Cloud::Ptr grid_plane(double size, double step, double z, double shift_x = 0) {
  auto c = std::make_shared<Cloud>();
  const int n = static_cast<int>(size / step);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      Point p;
      p.x = static_cast<float>(i * step + shift_x);
      p.y = static_cast<float>(j * step);
      p.z = static_cast<float>(z);
      p.normal_x = 0, p.normal_y = 0, p.normal_z = 1;
      c->push_back(p);
    }
  c->width = static_cast<uint32_t>(c->size());
  c->height = 1;
  return c;
}

// A floor and a wall with a ridge on the floor (test_support.hpp, floor_and_wall):
// only the ridge constrains a slide along y.
inline Cloud::Ptr corner_with_ridge(double shift_y, unsigned seed) { return floor_and_wall(shift_y, seed, true); }

}  // namespace reglab::test
