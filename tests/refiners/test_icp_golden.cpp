// Bit-identity of the two paper refiners across the ICP strategy refactor
// (issue 19, section 1): every field of RefineResult, floating-point values as
// exact hex floats (%a), for fixed pairs — neighbouring simulated views (75 % and
// 30 % overlap), consecutive real captures, each rejector and kernel the
// refactor kept, two threads, and the credibility paths (degenerate plane,
// degeneracy probe).
//
// icp_golden.txt was written by this test with REGLAB_WRITE_ICP_GOLDEN=1 on the
// build of the code before the refactor (commit 081b4bb plus this test, 12b5854);
// the test compares the text of each result with it, character for character,
// and passed unchanged on the refactored loop (fdfd322). The issue 16 fix after
// it (only source points with a normal when only target points with one take
// part) changed, by design, the 11 entries whose source has points without a
// normal and whose target is restricted to points with one: point-to-plane on
// the simulated views and captures, point-to-point with max_normal_angle (T by
// 5e-17 to 4.6e-4, fitness up 0.3-0.9 points); those were rewritten by the
// build of that fix (git log -p icp_golden.txt shows them).
//
// The 18 entries on simulated views were rewritten once more when the
// simulator's Embree kernels were pinned to SSE4.2 (before, Embree chose by the
// CPU, and on a machine with AVX-512 the views, and so these 18 results,
// differed in the last bits from the record: the old code failed here exactly
// as the new one). They are now the record of the code of that change
// (sequence: git log -p icp_golden.txt). The capture, plane and ridge entries
// are still the pre-refactor record and pass unchanged. The three-state
// verdict (issue 19, section 3) appended one clause to the reason of the two
// "plane slid" entries (how many motions are below the degeneracy threshold);
// their numbers are unchanged.
//
// reglab's own k-d tree for nearest neighbours (core/src/nearest.cpp) took the
// lowest index of equally near target points where FLANN's took whichever its
// traversal met first: three entries whose pairs meet such ties (the captures'
// quantised depth, and a normal-angle case) were rewritten by that build:
// point-to-point captures 1-2 (162 iterations instead of 160, T by 1.7e-5,
// fitness 0.920657 -> 0.920693: 3 more pairs), point-to-plane captures 1-2 (T by
// 1e-11) and views24 normal angle (T by 1.9e-10); the other 21 are unchanged.
//
// The six colored_icp entries (1 and 3 scales, 1 and 2 threads, the stored
// views) were appended by the build before coloured ICP computed its gradients
// for the paired target points only (e9ecfd1, which computed them for every
// point), through the test's case list with the other entries kept; the build
// after gives them to the bit. The four 3-scale entries were rewritten when the
// coarse copies took the mean of the frames' own normals instead of estimating
// them again (the 1-scale entries and the flat hash of the intensities kept
// their bits): views24 RRE 0.0417 deg and RTE 1.569 -> 1.570 mm, 30 iterations;
// views8 0.2219 -> 0.2222 deg, 5.422 -> 5.401 mm, 33 -> 31 iterations.
//
// The voxel grid's own pass (issue 20: each voxel's points summed in input
// order, where PCL's VoxelGrid summed them in its sort's order) moved the
// captures' centroids by float rounding, and rewrote the two capture entries:
// point-to-point 162 -> 161 iterations, fitness 0.920693 -> 0.920681, T by
// 1.1e-5; point-to-plane 32 -> 34 iterations, fitness 0.925249 -> 0.925213, T by
// 3.5e-5. The other 28 are unchanged.
//
// The simulated pairs are now stored (golden_views/: the 2 cm voxel grid of the
// views, xyz and colour, and the truth as hex floats), and the record is of those
// inputs: the simulator gave other last bits again on another machine (an AMD
// EPYC after the Intel one the record was written on, with Embree pinned to
// SSE4.2 on both), so a record of simulated views tested the machine as much as
// the refiners. The capture and plane entries never needed this: their inputs
// are files and formulas. REGLAB_WRITE_ICP_GOLDEN=1 rewrites the views from the
// simulator first, then the record.
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <sstream>

#include "reglab/synthetic.hpp"
#include "views.hpp"

using namespace reglab;

namespace {

std::string hex(double x) {
  char b[64];
  std::snprintf(b, sizeof b, "%a", x);
  return b;
}

template <class M>
std::string hex_all(const M& m) {
  std::string s;
  for (Eigen::Index i = 0; i < m.size(); ++i) s += " " + hex(m.data()[i]);
  return s;
}

std::string text_of(const RefineResult& r) {
  std::ostringstream s;
  s << "converged " << r.converged << " iterations " << r.iterations << " correspondences " << r.correspondences
    << " degenerate " << r.degenerate << "\n";
  s << "fitness " << hex(r.fitness) << " inlier_rmse " << hex(r.inlier_rmse) << " degeneracy_ratio "
    << hex(r.degeneracy_ratio) << " moved_along_weakest_m " << hex(r.moved_along_weakest_m) << " degeneracy_probe_m "
    << hex(r.degeneracy_probe_m) << "\n";
  s << "T" << hex_all(r.T_target_source.matrix()) << "\n";
  s << "information" << hex_all(r.information) << "\n";
  s << "weakest_motion" << hex_all(r.weakest_motion) << "\n";
  s << "rmse_per_iteration";
  for (const double e : r.rmse_per_iteration) s << " " << hex(e);
  s << "\nreason " << r.reason << "\n";
  return s.str();
}

// ---- the stored simulated pairs ----------------------------------------------

std::string views_base(int n) { return std::string(REGLAB_ICP_GOLDEN_VIEWS) + "/room" + std::to_string(n); }

void write_stored_pair(int n) {
  const test::ViewPair& p = test::kinect2_pair(n);
  for (const auto& [side, frame] : {std::pair<const char*, const Frame*>{"source", &p.source}, {"target", &p.target}}) {
    Cloud points = *frame->cloud;  // the voxel grid's points; normals are recomputed from them when read
    for (auto& q : points) q.normal_x = q.normal_y = q.normal_z = q.curvature = std::numeric_limits<float>::quiet_NaN();
    save_cloud(views_base(n) + "." + side + ".ply", points);
  }
  std::string truth;
  for (Eigen::Index i = 0; i < 16; ++i) truth += hex(p.T_target_source.matrix().data()[i]) + "\n";
  test::write_file(views_base(n) + ".truth.txt", truth);
}

// What test::kinect2_pair(n) gives, from the stored voxel grids: normals at
// 3res and one resolution per pair, as views.hpp prepares them.
const test::ViewPair& stored_pair(int n) {
  static std::map<int, test::ViewPair> cache;
  auto it = cache.find(n);
  if (it != cache.end()) return it->second;
  const Registry& reg = test::registry();
  auto normals = reg.create<Filter>("normals", reg.require(Kind::Filter, "normals").info->params.with({{"radius", "3res"}}));
  auto side = [&](const char* name) {
    Frame f = normals->apply(test::frame_of(load_cloud(views_base(n) + "." + name + ".ply"), name));
    f.resolution = cloud_resolution(f.cloud);
    return f;
  };
  test::ViewPair p;
  p.source = side("source");
  p.target = side("target");
  p.source.resolution = p.target.resolution = pair_resolution(p.source.resolution, p.target.resolution);
  std::ifstream in(views_base(n) + ".truth.txt");
  Eigen::Matrix4d m;
  for (Eigen::Index i = 0; i < 16; ++i) {
    std::string v;
    REQUIRE(in >> v);
    m.data()[i] = std::strtod(v.c_str(), nullptr);  // hex floats: the exact bits
  }
  p.T_target_source.matrix() = m;
  return cache.emplace(n, p).first->second;
}

struct Case {
  std::string name;
  std::function<RefineResult()> run;
};

Eigen::Isometry3d perturbed(const Eigen::Isometry3d& T, double deg, const Eigen::Vector3d& t) {
  return make_transform(deg, Eigen::Vector3d(0.3, 1.0, 0.2), t) * T;
}

std::vector<Case> cases() {
  using Values = std::map<std::string, std::string>;
  std::vector<Case> out;
  for (const std::string refiner : {"icp_point_to_point", "icp_point_to_plane"}) {
    auto views = [=](int n, double deg, const Eigen::Vector3d& t, const Values& v) {
      return [=] {
        const test::ViewPair& p = stored_pair(n);
        return test::refiner(refiner, v)->refine(p.source, p.target, perturbed(p.T_target_source, deg, t));
      };
    };
    const Eigen::Vector3d small(0.01, -0.01, 0.005), large(0.03, -0.02, 0.01);
    out.push_back({refiner + " views24", views(24, 0.5, small, {})});
    out.push_back({refiner + " views8", views(8, 0.5, small, {})});
    out.push_back({refiner + " views24 3deg", views(24, 3, large, {})});
    out.push_back({refiner + " views24 huber", views(24, 3, large, {{"robust_kernel", "huber"}})});
    out.push_back({refiner + " views24 tukey", views(24, 3, large, {{"robust_kernel", "tukey"}, {"kernel_scale", "2res"}})});
    out.push_back({refiner + " views24 reciprocal", views(24, 0.5, small, {{"use_reciprocal_correspondences", "true"}})});
    out.push_back({refiner + " views24 normal angle", views(24, 0.5, small, {{"max_normal_angle", "30deg"}})});
    out.push_back({refiner + " views24 2 threads", views(24, 3, large, {{"threads", "2"}})});
    out.push_back({refiner + " views24 max iterations",
                   views(24, 3, large, {{"max_iterations", "5"}, {"fail_after_max_iterations", "true"}})});
    out.push_back({refiner + " captures 1-2", [=] {
                     Frame src = test::capture(1), tgt = test::capture(2);
                     src.resolution = tgt.resolution = pair_resolution(src.resolution, tgt.resolution);
                     return test::refiner(refiner, {{"max_iterations", "300"}})
                         ->refine(src, tgt, Eigen::Isometry3d::Identity());
                   }});
    out.push_back({refiner + " plane slid", [=] {
                     return test::refiner(refiner, {{"max_correspondence_distance", "0.03"}})
                         ->refine(test::frame_of(test::grid_plane(1.0, 0.01, 1.0), "plane"),
                                  test::frame_of(test::grid_plane(1.0, 0.01, 1.0, 0.04), "slid"),
                                  Eigen::Isometry3d::Identity());
                   }});
    out.push_back({refiner + " ridge probe", [=] {
                     return test::refiner(refiner, {{"max_correspondence_distance", "0.03"},
                                                    {"transformation_epsilon", "1e-12"},
                                                    {"relative_rmse", "0"},
                                                    {"max_iterations", "200"},
                                                    {"degeneracy_probe", "0.015"}})
                         ->refine(test::frame_of(test::corner_with_ridge(-0.01, 1), "corner"),
                                  test::frame_of(test::corner_with_ridge(0, 2), "target"), Eigen::Isometry3d::Identity());
                   }});
  }
  // coloured ICP (the stored views carry colour): its gradients are computed for
  // the paired target points only (IcpEstimator::prepare_targets); these entries
  // were recorded by the build before, which computed them for every point
  for (const auto& [label, values] :
       std::vector<std::pair<std::string, Values>>{{"1 scale", {{"scales", "1"}}},
                                                   {"3 scales", {{"scales", "3"}}},
                                                   {"3 scales 2 threads", {{"scales", "3"}, {"threads", "2"}}}}) {
    for (const int n : {24, 8})
      out.push_back({"colored_icp views" + std::to_string(n) + " " + label, [n, values = values] {
                       const test::ViewPair& p = stored_pair(n);
                       return test::refiner("colored_icp", values)
                           ->refine(p.source, p.target, perturbed(p.T_target_source, 3, Eigen::Vector3d(0.03, -0.02, 0.01)));
                     }});
  }
  return out;
}

// The golden file: "== name" then the result's text, per case.
std::map<std::string, std::string> read_golden(const std::string& path) {
  std::ifstream in(path);
  REQUIRE(in.good());
  std::map<std::string, std::string> golden;
  std::string line, name;
  while (std::getline(in, line)) {
    if (line.rfind("== ", 0) == 0) {
      name = line.substr(3);
      golden[name];
    } else {
      golden[name] += line + "\n";
    }
  }
  return golden;
}

}  // namespace

TEST_CASE("ICP golden record: the paper refiners and colored_icp give the recorded bits", "[icp][golden]") {
  const std::string path = REGLAB_ICP_GOLDEN;
  const std::vector<Case> all = cases();
  if (std::getenv("REGLAB_WRITE_ICP_GOLDEN")) {
    for (const int n : {24, 8}) write_stored_pair(n);
    std::ofstream out(path);
    for (const Case& c : all) out << "== " << c.name << "\n" << text_of(c.run());
    WARN("wrote " << path);
    return;
  }
  const auto golden = read_golden(path);
  REQUIRE(golden.size() == all.size());
  for (const Case& c : all) {
    INFO("case " << c.name);
    REQUIRE(golden.count(c.name) == 1);
    CHECK(text_of(c.run()) == golden.at(c.name));
  }
}
