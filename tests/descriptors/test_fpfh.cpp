// FPFH: the plugin's own estimator (batched neighbourhoods, each SPFH once)
// against PCL's FPFHEstimation on a real capture, at the default pipeline's
// settings and at a radius where some key points have no neighbour. Stated
// tolerance: none, the values are PCL's bit for bit.
#include <pcl/features/fpfh.h>
#include <pcl/search/kdtree.h>

#include <cmath>

#include "reglab/cloud.hpp"
#include "reglab/nearest.hpp"
#include "reglab/support/support.hpp"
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

// A wide radius: the neighbour lists of the points needing an SPFH hold more
// entries than one block (fpfh.cpp's kBlockEntries, 2^22), so pairs across blocks
// are computed on both sides and pairs within one block once; still PCL's bits.
TEST_CASE("fpfh: equals PCL's FPFHEstimation when the neighbour lists span several blocks", "[fpfh]") {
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
  REQUIRE(entries > 2 * (size_t{1} << 22));  // at least three blocks
  const Descriptors ours = make<Descriptor>(Kind::Descriptor, "fpfh", {{"radius", "16res"}, {"threads", "2"}})
                               ->describe(c.frame, c.kp);
  const Comparison cmp = compare(ours, pcl_fpfh(c.frame, c.kp, radius));
  INFO(cmp.valid << " valid, " << cmp.identical << " bit-identical, max |diff| " << cmp.max_abs);
  CHECK(cmp.same_validity == c.kp.size());
  REQUIRE(cmp.valid > 200);
  CHECK(cmp.max_abs == 0);
  CHECK(cmp.identical == cmp.valid);
}
