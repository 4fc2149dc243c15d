// Each stage against its floor (issue 20): for every stage of the given pipelines
// (default: pipelines/default.yaml and pipelines/paper-best.yaml) on real pairs,
// the stage's time beside a floor measured on the same machine in the same
// command (definitions and arithmetic in stage_floor.hpp, tested in
// tests/aligners/test_stage_floor.cpp):
//   preprocess  per side: one read of the input frame (every point's finite
//               test and coordinates summed: a camera frame's 307 thousand
//               pixels, which any preprocessing reads, for a cloud of a few
//               thousand points), plus a k-d tree over the preprocessed cloud and
//               one radius query per point at the normals radius (no normals
//               filter: 1-NN); the table also prints the ratio without the read
//   detect      per side: a tree over the coarse cloud and one query per point
//               (at the detector's salient_radius or radius; 1-NN without one)
//   describe    per side: a tree over the coarse cloud and one radius query per
//               key point at the descriptor radius, plus, for fpfh, one per point
//               within that radius of a key point (the points needing an SPFH)
//   align       one hypothesis verification (move the correspondences' source key
//               points, count those within inlier_threshold of their candidate)
//               times the iterations needed at the measured inlier ratio
//               (inliers / correspondences, sample_size, confidence), over the
//               thread budget (verifications are independent)
//   refine      a tree over the target, then per iteration run one bounded
//               nearest-neighbour search of every source point and one 6x6 solve
// Stages run one after the other (source, then target), each on the whole thread
// budget, as do the floors. Each measurement is the median of --repeat runs.
//
// Pairs: PCL's consecutive captures 2 -> 1, the mOSD scene learn17 moved by 40
// degrees about z and 1.5 m along x, and neighbouring simulated Kinect V2 views
// of the built-in room 15 degrees apart (kinect2 source, ground truth from its poses).
//
// Run: build/bin/reglab_bench_stage_floor [--repeat N] [--plugins DIR] [--threads N] [PIPELINE.yaml ...]
// (--plugins: another build's plugin folder, for a before/after comparison in one command;
// --threads: the thread budget of stages and floors, e.g. 1 while the other core is busy)
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <limits>
#include <map>
#include <optional>
#include <random>
#include <variant>

#include <spdlog/spdlog.h>

#include "reglab/cloud.hpp"
#include "reglab/engine/data.hpp"
#include "reglab/metrics.hpp"
#include "reglab/nearest.hpp"
#include "reglab/engine/pipeline.hpp"
#include "reglab/registry.hpp"
#include "reglab/threads.hpp"
#include "huge_pages.hpp"
#include "ransac_score.hpp"
#include "stage_floor.hpp"

namespace {

using namespace reglab;
using Clock = std::chrono::steady_clock;

template <class F>
double seconds(F&& f) {
  const auto t0 = Clock::now();
  f();
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

struct Pair {
  std::string name;
  Frame source, target;
  std::optional<Eigen::Isometry3d> truth;
};

std::vector<Pair> pairs(const Registry& reg) {
  const std::string data = std::string(REGLAB_BENCH_SOURCE_DIR) + "/data/";
  std::vector<Pair> out;
  {
    Pair p;
    p.name = "capture 2->1";
    p.source = load_frame(data + "pcl-pairwise/capture0002.pcd");
    p.target = load_frame(data + "pcl-pairwise/capture0001.pcd");
    out.push_back(p);
  }
  {
    Pair p;
    p.name = "mosd learn17 moved 40deg 1.5m";
    p.source = load_frame(data + "mosd/learn17.pcd");
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();  // 40 degrees about z, then 1.5 m along x
    T.linear() = Eigen::AngleAxisd(40 * EIGEN_PI / 180, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    T.translation() = Eigen::Vector3d(1.5, 0, 0);
    p.target = p.source;
    p.target.id = "learn17 moved";
    p.target.cloud = transformed(*p.source.cloud, T);
    p.truth = T;
    out.push_back(p);
  }
  {
    const std::string file = "/tmp/reglab_stage_floor_" + std::to_string(::getpid()) + ".yaml";
    std::ofstream(file) << "reglab: 1\ndata:\n  source: {kinect2: {views: 24, seed: 3}}\n  frames: {source: 1, target: 0}\n";
    const FramePair raw = load_pair(load_data(file, reg), reg);
    std::remove(file.c_str());
    out.push_back({"room views 1->0 (15 deg)", raw.source, raw.target, raw.T_target_source});
  }
  return out;
}

std::vector<Eigen::Vector3f> points_of(const Cloud& c) {
  std::vector<Eigen::Vector3f> v;
  v.reserve(c.size());
  for (const auto& p : c)
    if (is_finite(p)) v.push_back(p.getVector3fMap());
  return v;
}

// A length parameter of a stage in metres, or 0 when the stage has none of these names.
double stage_length(const StageSpec& stage, const std::vector<std::string>& names, double resolution) {
  for (const auto& n : names)
    if (stage.params.has(n)) {
      const auto& v = stage.params.values().at(n);
      if (const auto* l = std::get_if<Length>(&v)) return l->metres(resolution);
    }
  return 0;
}

// Tree build plus one query per query point (radius, or the nearest neighbour when radius is 0).
double neighbour_floor(const Cloud& cloud, const std::vector<Eigen::Vector3f>& queries, double radius) {
  std::optional<NearestNeighbours> tree;
  const double build = seconds([&] { tree.emplace(cloud); });
  const double query = seconds([&] {
    if (radius > 0) {
      const auto nn = tree->neighbours(queries, radius);
      (void)nn;
    } else {
      std::vector<int> i;
      std::vector<float> d2;
      tree->nearest(queries, i, d2);
    }
  });
  return bench::neighbour_floor(build, query);
}

// Surface points within `radius` of a key point: the points an SPFH-once FPFH needs.
std::vector<Eigen::Vector3f> spfh_points(const Cloud& cloud, const Keypoints& kp, double radius) {
  const NearestNeighbours tree(cloud);
  std::vector<char> in(cloud.size(), 0);
  for (const auto& list : tree.neighbours(kp.positions, radius))
    for (const int i : list) in[static_cast<size_t>(i)] = 1;
  std::vector<Eigen::Vector3f> v;
  for (size_t i = 0; i < cloud.size(); ++i)
    if (in[i]) v.push_back(cloud[i].getVector3fMap());
  return v;
}

// One read of a cloud: the finite test and the coordinates summed, point by
// point (the least of 5 trials).
double read_seconds(const Cloud& cloud) {
  double best = std::numeric_limits<double>::infinity();
  volatile float sink = 0;
  for (int trial = 0; trial < 5; ++trial)
    best = std::min(best, seconds([&] {
      float sum = 0;
      for (const auto& p : cloud)
        if (std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z)) sum += p.x + p.y + p.z;
      sink = sum;
    }));
  (void)sink;
  return best;
}

// One RANSAC hypothesis verification, as the plugin scores one.
double verify_seconds(const AlignResult& a, const Keypoints& skp, const Keypoints& tkp, double threshold) {
  const size_t n = a.correspondences.size();
  Eigen::Matrix3Xf src(3, static_cast<long>(n)), dst(3, static_cast<long>(n));
  for (size_t c = 0; c < n; ++c) {
    src.col(static_cast<long>(c)) = skp.positions[static_cast<size_t>(a.correspondences[c].source)];
    dst.col(static_cast<long>(c)) = tkp.positions[static_cast<size_t>(a.correspondences[c].target)];
  }
  const ransac::Residuals residuals(src, dst);  // the aligner's own scoring loop
  const Eigen::Matrix3f R = a.T_target_source.linear().cast<float>();
  const Eigen::Vector3f t = a.T_target_source.translation().cast<float>();
  const float thr2 = static_cast<float>(threshold * threshold);
  // the least of 5 trials of at least ~2 million correspondence checks each: a
  // floor, and robust to the preemptions of a loaded machine
  const int reps = static_cast<int>(std::max<size_t>(200, 2000000 / std::max<size_t>(1, n)));
  long sink = 0;
  double best = std::numeric_limits<double>::infinity();
  for (int trial = 0; trial < 5; ++trial) {
    const double s = seconds([&] {
      for (int r = 0; r < reps; ++r) {
        long count = 0;
        double err = 0;
        residuals.score(R, t, a.correspondences, thr2, count, err);
        sink += count;
      }
    });
    best = std::min(best, s / reps);
  }
  if (sink < 0) std::printf("impossible\n");
  return best;
}

double solve6_seconds() {
  std::mt19937 rng(1);
  std::normal_distribution<double> g;
  Eigen::Matrix<double, 6, 6> A;
  for (int i = 0; i < 36; ++i) A.data()[i] = g(rng);
  const Eigen::Matrix<double, 6, 6> H = A * A.transpose() + Eigen::Matrix<double, 6, 6>::Identity();
  Eigen::Matrix<double, 6, 1> b = Eigen::Matrix<double, 6, 1>::Ones(), x;
  const int reps = 10000;
  const double s = seconds([&] {
    for (int r = 0; r < reps; ++r) {
      x = H.ldlt().solve(b);
      b[r % 6] += 1e-12 * x[0];
    }
  });
  return s / reps;
}

double refine_floor(const RefineResult& r, const Frame& source, const Frame& target, double max_distance) {
  std::optional<NearestNeighbours> tree;
  const double build = seconds([&] { tree.emplace(*target.cloud); });
  const auto pts = points_of(*source.cloud);
  std::vector<Eigen::Vector3f> moved(pts.size());
  std::vector<int> idx;
  std::vector<float> d2;
  const Eigen::Isometry3d& T = r.T_target_source;
  const double search = seconds([&] {
    for (size_t i = 0; i < pts.size(); ++i) moved[i] = (T * pts[i].cast<double>()).cast<float>();
    tree->nearest(moved, idx, d2, 0, static_cast<float>(max_distance));
  });
  return bench::refine_floor(build, search, solve6_seconds(), r.iterations);
}

struct Row {
  std::vector<double> time, floor;
};

struct Measured {
  std::map<std::string, Row> rows;  // stage -> times and floors, one per repeat
  std::vector<std::string> order;
  std::string notes;
  void add(const std::string& stage, double t, double f) {
    if (!rows.count(stage)) order.push_back(stage);
    rows[stage].time.push_back(t);
    rows[stage].floor.push_back(f);
  }
};

Measured measure(const Pipeline& pipe, const Pair& pair, int repeat) {
  const PipelineSpec& spec = pipe.spec();
  Measured m;
  for (int rep = 0; rep < repeat; ++rep) {
    Frame s, t;
    const double pre_s = seconds([&] { s = pipe.preprocess(pair.source); });
    const double pre_t = seconds([&] { t = pipe.preprocess(pair.target); });
    // preprocess floor, per side at the side's own measured resolution (what the normals filter sees)
    double pre_floor = 0, read = 0;
    for (const Frame* f : {&s, &t}) {
      double radius = 0;
      for (const auto& st : spec.preprocess)
        if (st.plugin == "normals") radius = stage_length(st, {"radius"}, f->resolution);
      pre_floor += neighbour_floor(*f->cloud, points_of(*f->cloud), radius);
    }
    for (const Frame* f : {&pair.source, &pair.target}) read += read_seconds(*f->cloud);
    const double res = pair_resolution(s.resolution, t.resolution);
    s.resolution = t.resolution = res;
    const Frame cs = pipe.coarsen(s), ct = pipe.coarsen(t);
    const double coarse_res = spec.coarse_preprocess.empty() ? res : pair_resolution(cs.resolution, ct.resolution);
    PreparedFrame ps, pt;
    ps = pipe.features(s, res, coarse_res);
    pt = pipe.features(t, res, coarse_res);
    const double pre_time = pre_s + pre_t + ps.preprocess_s + pt.preprocess_s;
    m.add("preprocess", pre_time, read + pre_floor);
    m.add("  (floor without the read)", pre_time, pre_floor);
    if (spec.detector && spec.descriptor && spec.aligner) {
      double det_floor = 0, desc_floor = 0;
      for (const PreparedFrame* p : {&ps, &pt}) {
        const Cloud& c = *p->coarse.cloud;
        const double dr = stage_length(*spec.detector, {"salient_radius", "radius"}, p->coarse.resolution);
        det_floor += neighbour_floor(c, points_of(c), dr);
        const double r = stage_length(*spec.descriptor, {"radius"}, p->coarse.resolution);
        std::vector<Eigen::Vector3f> q = p->keypoints.positions;
        if (spec.descriptor->plugin == "fpfh") {
          const auto extra = spfh_points(c, p->keypoints, r);
          q.insert(q.end(), extra.begin(), extra.end());
        }
        desc_floor += neighbour_floor(c, q, r);
      }
      m.add("detect", ps.detect_s + pt.detect_s, det_floor);
      m.add("describe", ps.describe_s + pt.describe_s, desc_floor);
    }
    const PairResult r = pipe.register_prepared(ps, pt);
    auto stage_time = [&](const std::string& name) {
      for (const auto& [n, v] : r.timings_s)
        if (n == name) return v;
      return 0.0;
    };
    char note[400] = "";
    if (r.align && spec.aligner) {
      const double thr = stage_length(*spec.aligner, {"inlier_threshold"}, coarse_res);
      const auto& ap = spec.aligner->params;
      const long iters = bench::align_iterations(static_cast<long>(r.align->inliers.size()),
                                                 static_cast<long>(r.align->correspondences.size()),
                                                 static_cast<int>(ap.integer("sample_size")), ap.real("confidence"),
                                                 static_cast<long>(ap.integer("max_iterations")));
      const double v = verify_seconds(*r.align, ps.keypoints, pt.keypoints, thr);
      m.add("align", stage_time("align"), bench::align_floor(v, iters, thread_budget()));
      std::snprintf(note, sizeof note,
                    "key points %zu / %zu, correspondences %zu, inliers %zu, iterations run %d, needed %ld",
                    ps.keypoints.size(), pt.keypoints.size(), r.align->correspondences.size(), r.align->inliers.size(),
                    r.align->iterations, iters);
    }
    if (r.refine && spec.refiner) {
      const double maxd = stage_length(*spec.refiner, {"max_correspondence_distance"}, res);
      m.add("refine", stage_time("refine"), refine_floor(*r.refine, r.source, r.target, maxd));
      std::snprintf(note + std::strlen(note), sizeof note - std::strlen(note), "; ICP iterations %d, points %zu / %zu",
                    r.refine->iterations, r.source.cloud->size(), r.target.cloud->size());
    }
    std::string acc = std::string("verdict ") + to_string(r.verdict);
    if (pair.truth) {
      char b[120];
      std::snprintf(b, sizeof b, ", RRE %.3f deg, RTE %.4f m", rotation_error_deg(r.T_target_source, *pair.truth),
                    translation_error_m(r.T_target_source, *pair.truth));
      acc += b;
    }
    char fit[80];
    std::snprintf(fit, sizeof fit, ", fitness %.4f, inlier RMSE %.5f m", r.fitness, r.inlier_rmse);
    m.notes = std::string(note) + "\n    " + acc + fit;
  }
  return m;
}

}  // namespace

int main(int argc, char** argv) {
  spdlog::set_level(spdlog::level::warn);
  int repeat = 3;
  std::vector<std::string> files;
  std::string plugins = REGLAB_BENCH_PLUGIN_DIR;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--repeat" && i + 1 < argc)
      repeat = std::max(1, std::atoi(argv[++i]));
    else if (a == "--plugins" && i + 1 < argc)
      plugins = argv[++i];
    else if (a == "--threads" && i + 1 < argc)
      set_process_thread_budget(std::atoi(argv[++i]));  // stages and floors alike
    else
      files.push_back(a);
  }
  if (files.empty())
    files = {std::string(REGLAB_BENCH_SOURCE_DIR) + "/pipelines/default.yaml",
             std::string(REGLAB_BENCH_SOURCE_DIR) + "/pipelines/paper-best.yaml"};
  try {
    Registry reg;
    reg.add_directory(plugins);
    const std::vector<Pair> all = pairs(reg);
    std::printf("stage vs floor (issue 20): plugins %s, median of %d runs; seconds, both sides summed where per side\n"
                "heap on huge pages (as reglab run starts): %s\n",
                plugins.c_str(), repeat, cli::huge_pages_state().c_str());
    std::map<std::string, std::map<std::string, double>> worst;  // pipeline -> stage -> largest ratio
    for (const auto& file : files) {
      const PipelineSpec spec = load_pipeline(file, reg);
      const Pipeline pipe(spec, reg);
      for (const Pair& pair : all) {
        const Measured m = measure(pipe, pair, repeat);
        std::printf("\n%s on %s\n    %s\n", spec.name.c_str(), pair.name.c_str(), m.notes.c_str());
        std::printf("%-44s %9s %9s %7s\n", "stage", "time", "floor", "ratio");
        double total = 0, total_floor = 0;
        for (const auto& stage : m.order) {
          const Row& row = m.rows.at(stage);
          const double t = bench::median(row.time), f = bench::median(row.floor);
          std::printf("%s\n", bench::format_row(stage, t, f).c_str());
          if (stage[0] == ' ') continue;  // a second view of the row above, not a stage
          total += t;
          total_floor += f;
          double& w = worst[spec.name][stage];
          w = std::max(w, bench::ratio(t, f));
        }
        std::printf("%s\n", bench::format_row("total", total, total_floor).c_str());
      }
    }
    std::printf("\nlargest ratio per stage over the pairs\n");
    for (const auto& [pipeline, stages] : worst)
      for (const auto& [stage, r] : stages) std::printf("  %-12s %-12s %6.2fx\n", pipeline.c_str(), stage.c_str(), r);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "reglab_bench_stage_floor: %s\n", e.what());
    return 2;
  }
  return 0;
}
