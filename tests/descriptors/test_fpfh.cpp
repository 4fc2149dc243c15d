// FPFH: the plugin's own estimator (batched neighbourhoods, each SPFH once)
// against PCL's FPFHEstimation on a real capture, at the default pipeline's
// settings and at a radius where some key points have no neighbour. Stated
// tolerance: none, the values are PCL's bit for bit.
#include <pcl/features/fpfh.h>
#include <pcl/search/kdtree.h>

#include <cmath>
#include <cstring>

#include "reglab/cloud.hpp"
#include "reglab/nearest.hpp"
#include "reglab/support/support.hpp"
#include "pair_features.hpp"
#include "test_support.hpp"

using namespace reglab;

namespace {

template <class T>
std::shared_ptr<T> make(Kind kind, const std::string& name, const std::map<std::string, std::string>& values) {
  return test::registry().create<T>(name, test::registry().require(kind, name).info->params.with(values));
}

// PCL's capture0001 as the default pipeline's coarse stages see it: 1 cm voxel
// grid, normals at 3res, 2 cm copy, uniform key points on a 5 cm grid.
struct Coarse {
  Frame frame;
  Keypoints kp;
};

const Coarse& capture() {
  static const Coarse c = [] {
    Frame f = test::frame_of(load_cloud(test::data_file("pcl-pairwise/capture0001.pcd")), "capture0001");
    f = make<Filter>(Kind::Filter, "voxel_grid", {{"leaf", "1cm"}})->apply(f);
    f = make<Filter>(Kind::Filter, "normals", {{"radius", "3res"}})->apply(f);
    f = make<Filter>(Kind::Filter, "voxel_grid", {{"leaf", "2cm"}})->apply(f);
    f.resolution = cloud_resolution(f.cloud);
    Coarse out;
    out.kp = make<Detector>(Kind::Detector, "uniform", {{"leaf", "5cm"}})->detect(f);
    out.frame = f;
    return out;
  }();
  return c;
}

// PCL's FPFHEstimation (one thread) on the same surface (the frame's points with
// normals) and key points.
pcl::PointCloud<pcl::FPFHSignature33> pcl_fpfh(const Frame& f, const Keypoints& kp, double radius) {
  const auto surface = support::surface_with_normals(f, "test");
  pcl::FPFHEstimation<Point, Point, pcl::FPFHSignature33> est;
  est.setInputCloud(support::keypoint_cloud(kp));
  est.setSearchSurface(surface);
  est.setInputNormals(surface);
  est.setSearchMethod(std::make_shared<pcl::search::KdTree<Point>>());
  est.setRadiusSearch(radius);
  pcl::PointCloud<pcl::FPFHSignature33> out;
  est.compute(out);
  return out;
}

struct Comparison {
  size_t valid = 0, same_validity = 0, identical = 0;
  double max_abs = 0;
};

Comparison compare(const Descriptors& ours, const pcl::PointCloud<pcl::FPFHSignature33>& ref) {
  Comparison c;
  REQUIRE(static_cast<size_t>(ours.size()) == ref.size());
  for (size_t i = 0; i < ref.size(); ++i) {
    const Eigen::Map<const Eigen::VectorXf> h(ref[i].histogram, 33);
    const bool pcl_valid = h.allFinite() && h.squaredNorm() > 0;
    c.same_validity += pcl_valid == ours.valid[i];
    if (!pcl_valid || !ours.valid[i]) continue;
    ++c.valid;
    const Eigen::VectorXf diff = ours.data.col(static_cast<long>(i)) - h;
    c.identical += diff.isZero(0);
    c.max_abs = std::max(c.max_abs, static_cast<double>(diff.cwiseAbs().maxCoeff()));
  }
  return c;
}

}  // namespace

TEST_CASE("fpfh: equals PCL's FPFHEstimation on a real capture at the default pipeline's settings", "[fpfh]") {
  const Coarse& c = capture();
  REQUIRE(c.kp.size() > 200);
  const double radius = 5 * c.frame.resolution;
  const Descriptors ours = make<Descriptor>(Kind::Descriptor, "fpfh", {{"radius", "5res"}, {"threads", "2"}})
                               ->describe(c.frame, c.kp);
  const Comparison cmp = compare(ours, pcl_fpfh(c.frame, c.kp, radius));
  INFO(c.kp.size() << " key points, " << cmp.valid << " valid, " << cmp.identical << " bit-identical, max |diff| "
                   << cmp.max_abs);
  CHECK(cmp.same_validity == c.kp.size());
  REQUIRE(cmp.valid > 200);
  // The same neighbourhoods (the same FLANN tree, nearest first), the same
  // arithmetic in the same order: bit for bit (measured: all 5267 valid columns).
  CHECK(cmp.max_abs == 0);
  CHECK(cmp.identical == cmp.valid);
}

TEST_CASE("fpfh: key points without neighbours are invalid, as PCL's NaN histograms", "[fpfh]") {
  const Coarse& c = capture();
  // a radius below the 2 cm grid: many key points find only themselves
  const Descriptors ours = make<Descriptor>(Kind::Descriptor, "fpfh", {{"radius", "1.2cm"}, {"threads", "1"}})
                               ->describe(c.frame, c.kp);
  const Comparison cmp = compare(ours, pcl_fpfh(c.frame, c.kp, 0.012));
  INFO(cmp.valid << " valid of " << c.kp.size() << ", max |diff| " << cmp.max_abs);
  CHECK(cmp.same_validity == c.kp.size());
  CHECK(cmp.valid < c.kp.size());
  CHECK(cmp.valid > 0);
  CHECK(cmp.max_abs == 0);
  REQUIRE(ours.data.allFinite());
  for (long i = 0; i < ours.size(); ++i)
    if (!ours.valid[static_cast<size_t>(i)]) CHECK(ours.data.col(i).isZero(0));
}

// A wide radius at two threads: millions of pairs among the points needing an
// SPFH, each computed once by its lower point's visit, which counts it for the
// other point too while that point may be visited by the other thread (the
// neighbour lists were once held in blocks of 2^22 entries; this case spanned
// three); still PCL's bits.
TEST_CASE("fpfh: equals PCL's FPFHEstimation at a wide radius, pairs counted for both points by two threads",
          "[fpfh]") {
  const Coarse& c = capture();
  const double radius = 16 * c.frame.resolution;
  const auto surface = support::surface_with_normals(c.frame, "test");
  const NearestNeighbours index(*surface);
  std::vector<char> needed(surface->size(), 0);
  for (const auto& list : index.neighbours(c.kp.positions, radius))
    for (const int q : list) needed[static_cast<size_t>(q)] = 1;
  std::vector<Eigen::Vector3f> queries;
  for (size_t q = 0; q < surface->size(); ++q)
    if (needed[q]) queries.push_back((*surface)[q].getVector3fMap());
  size_t entries = 0;
  for (const auto& list : index.neighbours(queries, radius)) entries += list.size();
  INFO(queries.size() << " points need an SPFH, " << entries << " neighbour entries");
  REQUIRE(entries > 2 * (size_t{1} << 22));  // more than 8 million neighbour entries
  const Descriptors ours = make<Descriptor>(Kind::Descriptor, "fpfh", {{"radius", "16res"}, {"threads", "2"}})
                               ->describe(c.frame, c.kp);
  const Comparison cmp = compare(ours, pcl_fpfh(c.frame, c.kp, radius));
  INFO(cmp.valid << " valid, " << cmp.identical << " bit-identical, max |diff| " << cmp.max_abs);
  CHECK(cmp.same_validity == c.kp.size());
  REQUIRE(cmp.valid > 200);
  CHECK(cmp.max_abs == 0);
  CHECK(cmp.identical == cmp.valid);
}

// The batch of pair features (pair_features.hpp, eight pairs of one point in
// vector lanes) against one pair at a time, on every pair within 5res of 3000
// points of the capture's 2 cm copy and on constructed pairs: a duplicate point
// (no features), the offset along the normal (no Darboux frame), exact ties of
// the two angles (the acosf path, not symmetric), angles 1e-3 apart, normals
// opposite. Batches of 1 to 8 pairs, with and without AVX2. Stated tolerance:
// none, the same features (their bits), bins and symmetry flag.
TEST_CASE("fpfh: pair features eight lanes at a time equal one pair at a time, at both widths", "[fpfh]") {
  const Coarse& c = capture();
  const auto surface = support::surface_with_normals(c.frame, "test");
  std::vector<std::pair<Point, Point>> pairs;
  const NearestNeighbours index(*surface);
  std::vector<Eigen::Vector3f> queries;
  for (size_t i = 0; i < surface->size() && queries.size() < 3000; i += 3) queries.push_back((*surface)[i].getVector3fMap());
  const auto nn = index.neighbours(queries, 5 * c.frame.resolution);
  for (size_t i = 0; i < nn.size(); ++i)
    for (const int q : nn[i]) pairs.emplace_back((*surface)[3 * i], (*surface)[static_cast<size_t>(q)]);
  const auto point = [](float x, float y, float z, float nx, float ny, float nz) {
    Point p;
    p.x = x, p.y = y, p.z = z;
    const Eigen::Vector3f n = Eigen::Vector3f(nx, ny, nz).normalized();
    p.normal_x = n.x(), p.normal_y = n.y(), p.normal_z = n.z();
    return p;
  };
  const Point o = point(0.1f, 0.2f, 0.3f, 0, 0, 1);
  pairs.emplace_back(o, o);                                          // f4 = 0
  pairs.emplace_back(o, point(0.1f, 0.2f, 0.35f, 0, 0.3f, 1));       // dp along n1: v = 0
  pairs.emplace_back(o, point(0.15f, 0.2f, 0.3f, 0, 0, 1));          // both angles 0: a tie
  pairs.emplace_back(point(0, 0, 0, 0, 0.6f, 0.8f), point(0, 0.04f, 0, 0, -0.6f, 0.8f));  // |angle1| = |angle2|
  pairs.emplace_back(point(0, 0, 0, 0, 0.6f, 0.8f), point(0, 0.04f, 0, 0, 0.601f, 0.7992f));  // about 1e-3 apart
  pairs.emplace_back(o, point(0.12f, 0.21f, 0.29f, 0, 0, -1));       // opposite normals
  size_t asymmetric = 0, none = 0, ties = 0;
  for (const bool wide : {true, false}) {
    size_t mismatches = 0;
    for (size_t start = 0, n = 1; start < pairs.size(); start += n, n = n % 8 + 1) {
      const size_t len = std::min(n, pairs.size() - start);
      // one first point per batch: the batch's pairs take its first pair's
      const Point& a = pairs[start].first;
      const Point* b[8];
      for (size_t l = 0; l < len; ++l) b[l] = &pairs[start + l].second;
      fpfh::PairBatch::Result r;
      if (wide)
        fpfh::PairBatch::pairs(a, b, static_cast<int>(len), r);
      else
        fpfh::PairBatch::pairs_baseline(a, b, static_cast<int>(len), r);
      for (size_t l = 0; l < len; ++l) {
        const fpfh::PairBins one = fpfh::pair_bins(a, *b[l]);
        const fpfh::PairBins& lane = r.bins[l];
        mismatches += one.f1 != lane.f1 || one.f2 != lane.f2 || one.f3 != lane.f3 || one.symmetric != lane.symmetric;
        float f1 = 0, f2 = 0, f3 = 0;
        bool symmetric = true;
        // the features themselves, to the bit: a bin hides most one-ulp differences
        if (fpfh::pair_features(a.getVector4fMap(), a.getNormalVector4fMap(), b[l]->getVector4fMap(),
                                b[l]->getNormalVector4fMap(), f1, f2, f3, symmetric))
          mismatches += std::memcmp(&f1, &r.f1[l], sizeof f1) != 0 || std::memcmp(&f2, &r.f2[l], sizeof f2) != 0 ||
                        std::memcmp(&f3, &r.f3[l], sizeof f3) != 0;
        if (!wide) asymmetric += !one.symmetric, none += one.f1 == fpfh::PairBins::kNone;
      }
    }
    INFO((wide ? "AVX2 where the CPU has it" : "baseline") << ": " << pairs.size() << " pairs");
    CHECK(mismatches == 0);
  }
  for (const auto& [a, b] : pairs) {
    const Eigen::Vector4f d = b.getVector4fMap() - a.getVector4fMap();
    const float f4 = Eigen::Vector3f(d.head<3>()).norm();
    ties += f4 > 0 && std::fabs(std::fabs(a.getNormalVector3fMap().dot(d.head<3>()) / f4) -
                                std::fabs(b.getNormalVector3fMap().dot(d.head<3>()) / f4)) <= 1e-3f;
  }
  INFO(pairs.size() << " pairs, " << ties << " near ties, " << asymmetric << " not symmetric, " << none << " without features");
  CHECK(pairs.size() > 100000);
  CHECK(ties > 100);      // the acosf path is exercised
  CHECK(asymmetric >= 2);  // and exact ties within it
  CHECK(none >= 2);        // and both early returns (duplicates include each point with itself)
}
