// NearestNeighbours' radius search (a uniform grid since issue 20) promises
// pcl::search::KdTree's radiusSearch: the same neighbours, the same squared
// distances, in the same order. Checked on real scans at the radii the shipped
// pipelines use and beyond, for queries on, off and far from the data.
#include <pcl/filters/voxel_grid.h>
#include <pcl/search/kdtree.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <numeric>
#include <random>

#include <Eigen/Geometry>

#include "reglab/cloud.hpp"
#include "reglab/engine/data.hpp"
#include "reglab/nearest.hpp"
#include "test_support.hpp"

using namespace reglab;

namespace {

bool same_bits(float a, float b) { return std::memcmp(&a, &b, sizeof a) == 0; }

// Lists that differ from PCL's (indices, order or squared distance bits).
size_t differing_from_pcl(const Cloud& cloud, const std::vector<Eigen::Vector3f>& queries, double radius,
                          const std::vector<std::vector<int>>& lists, const std::vector<std::vector<float>>& d2) {
  pcl::search::KdTree<Point> tree;  // sorted results
  tree.setInputCloud(cloud.makeShared());
  size_t differ = 0;
  std::vector<int> ref;
  std::vector<float> ref_d2;
  for (size_t i = 0; i < queries.size(); ++i) {
    Point q;
    q.getVector3fMap() = queries[i];
    tree.radiusSearch(q, radius, ref, ref_d2);
    bool same = ref.size() == lists[i].size() && ref == lists[i] && d2[i].size() == ref_d2.size();
    for (size_t m = 0; same && m < ref_d2.size(); ++m) same = same_bits(ref_d2[m], d2[i][m]);
    differ += !same;
  }
  return differ;
}

size_t differing(const Cloud& cloud, const std::vector<Eigen::Vector3f>& queries, double radius, int threads) {
  const NearestNeighbours nn(cloud);
  std::vector<std::vector<float>> d2;
  const auto lists = nn.neighbours(queries, radius, 0, threads, &d2);
  return differing_from_pcl(cloud, queries, radius, lists, d2);
}

// The same search through visit_neighbours() (each list handed over once, from
// any thread): lists that differ from PCL's, plus the queries visited other than
// once when they have a neighbour (never when they have none).
size_t differing_visited(const Cloud& cloud, const std::vector<Eigen::Vector3f>& queries, double radius,
                         int threads) {
  const NearestNeighbours nn(cloud);
  std::vector<std::vector<int>> visited(queries.size());
  std::vector<std::vector<float>> visited_d2(queries.size());
  std::vector<int> visits(queries.size(), 0);
  nn.visit_neighbours(queries, radius, threads, true, [&](size_t i, const Neighbourhood& n) {
    __atomic_fetch_add(&visits[i], 1, __ATOMIC_RELAXED);
    visited[i].assign(n.begin(), n.end());
    visited_d2[i].assign(n.sq_distance, n.sq_distance + n.size());
  });
  const auto lists = nn.neighbours(queries, radius, 0, threads);
  size_t wrong_visits = 0;
  for (size_t i = 0; i < queries.size(); ++i) wrong_visits += visits[i] != (lists[i].empty() ? 0 : 1);
  return differing_from_pcl(cloud, queries, radius, visited, visited_d2) + wrong_visits;
}

// Lists in the search's own order (`sorted` false) that are not the sorted
// lists' neighbours (as sets, each once).
size_t unsorted_differing(const Cloud& cloud, const std::vector<Eigen::Vector3f>& queries, double radius) {
  const NearestNeighbours nn(cloud);
  const auto sorted = nn.neighbours(queries, radius, 0, 2);
  auto scan = nn.neighbours(queries, radius, 0, 2, nullptr, false);
  size_t differ = 0;
  for (size_t i = 0; i < queries.size(); ++i) {
    std::sort(scan[i].begin(), scan[i].end());
    std::vector<int> ref = sorted[i];
    std::sort(ref.begin(), ref.end());
    differ += scan[i] != ref;
  }
  return differ;
}

}  // namespace

TEST_CASE("radius neighbours equal pcl::search::KdTree's on real scans, bit for bit", "[nearest]") {
  const Frame capture = load_frame(test::data_file("pcl-pairwise/capture0001.pcd"));
  const Cloud::Ptr raw = remove_non_finite(*capture.cloud);
  Cloud::Ptr voxel(new Cloud);
  pcl::VoxelGrid<Point> grid;
  grid.setInputCloud(raw);
  grid.setLeafSize(0.01f, 0.01f, 0.01f);
  grid.filter(*voxel);
  for (const Cloud* cloud : {voxel.get(), raw.get()}) {
    // every 7th point as a query, each also moved off the data by a third of the radius
    for (const double radius : {0.004, 0.025, 0.0751, 0.15}) {
      std::vector<Eigen::Vector3f> queries;
      for (size_t i = 0; i < cloud->size(); i += cloud == raw.get() ? 97 : 7) {
        const Eigen::Vector3f p = (*cloud)[i].getVector3fMap();
        queries.push_back(p);
        queries.push_back(p + Eigen::Vector3f(1, -1, 1).normalized() * static_cast<float>(radius / 3));
      }
      queries.push_back(Eigen::Vector3f(50, 50, 50));  // far from everything: no neighbours
      INFO("points " << cloud->size() << ", radius " << radius << ", queries " << queries.size());
      CHECK(differing(*cloud, queries, radius, 2) == 0);
      CHECK(unsorted_differing(*cloud, queries, radius) == 0);
      // 1 and 2 threads, alternately by radius
      CHECK(differing_visited(*cloud, queries, radius, radius < 0.05 ? 2 : 1) == 0);
    }
  }
}

TEST_CASE("radius neighbours: non-finite queries find nothing, tiny radii over a wide extent still work",
          "[nearest]") {
  Cloud cloud;
  for (int i = 0; i < 200; ++i) {
    Point p;
    p.x = static_cast<float>(i) * 1e3f;  // 200 km wide: a 1 mm grid would not fit its cell keys
    p.y = static_cast<float>(i % 7) * 1e-4f;
    p.z = 0;
    cloud.push_back(p);
  }
  std::vector<Eigen::Vector3f> queries = {cloud[5].getVector3fMap(), cloud[77].getVector3fMap(),
                                          Eigen::Vector3f(std::numeric_limits<float>::quiet_NaN(), 0, 0)};
  const NearestNeighbours nn(cloud);
  const auto lists = nn.neighbours(queries, 0.001, 0, 1);
  REQUIRE(lists.size() == 3);
  CHECK(lists[0] == std::vector<int>{5});
  CHECK(lists[1] == std::vector<int>{77});
  CHECK(lists[2].empty());
  CHECK(differing(cloud, {queries[0], queries[1]}, 0.001, 1) == 0);
  CHECK(differing(cloud, {queries[0], queries[1]}, 2500.0, 1) == 0);  // a radius spanning the cloud
  // the visits, on FLANN's tree where the grid does not fit
  for (const int threads : {1, 2}) {
    CHECK(differing_visited(cloud, {queries[0], queries[1]}, 0.001, threads) == 0);
    CHECK(differing_visited(cloud, {queries[0], queries[1]}, 2500.0, threads) == 0);
    int nan_visits = 0;
    nn.visit_neighbours(queries, 0.001, threads, false, [&](size_t i, const Neighbourhood&) {
      if (i == 2) __atomic_fetch_add(&nan_visits, 1, __ATOMIC_RELAXED);
    });
    CHECK(nan_visits == 0);  // the NaN query
  }
}

// The grid sorts its cells by radix, a digit of at most 2048 cells at a time:
// clusters of points 30 m apart along x and 12 m along y at a 5 mm radius span
// thousands of cells on those axes (two digits), few on z (one).
TEST_CASE("radius neighbours over thousands of cells per axis equal PCL's", "[nearest]") {
  std::mt19937 g(5);
  std::uniform_real_distribution<float> jitter(-0.004f, 0.004f), along(0.0f, 1.0f);
  Cloud cloud;
  for (int c = 0; c < 400; ++c) {
    const Eigen::Vector3f centre(30.0f * along(g), 12.0f * along(g), 0.05f * along(g));
    for (int k = 0; k < 12; ++k) {
      Point p;
      p.getVector3fMap() = centre + Eigen::Vector3f(jitter(g), jitter(g), jitter(g));
      cloud.push_back(p);
    }
  }
  std::vector<Eigen::Vector3f> queries;
  for (size_t i = 0; i < cloud.size(); i += 3) queries.push_back(cloud[i].getVector3fMap());
  for (const int threads : {1, 2}) {
    CHECK(differing(cloud, queries, 0.005, threads) == 0);
    CHECK(differing_visited(cloud, queries, 0.005, threads) == 0);
  }
  CHECK(unsorted_differing(cloud, queries, 0.005) == 0);
  size_t found = 0;  // the clusters give the queries neighbours to find
  for (const auto& list : NearestNeighbours(cloud).neighbours(queries, 0.005, 0, 1)) found += list.size() > 1;
  CHECK(found > queries.size() / 2);
}

TEST_CASE("bounded nearest neighbour equals pcl::search::KdTree's nearest on a real scan", "[nearest]") {
  const Frame capture = load_frame(test::data_file("pcl-pairwise/capture0002.pcd"));
  const Cloud::Ptr cloud = remove_non_finite(*capture.cloud);
  pcl::search::KdTree<Point> tree;
  tree.setInputCloud(cloud);
  const NearestNeighbours nn(*cloud);
  // ICP's queries: the points moved off the surface, some farther than the bound
  std::vector<Eigen::Vector3f> queries;
  for (size_t i = 0; i < cloud->size(); i += 5)
    queries.push_back((*cloud)[i].getVector3fMap() + Eigen::Vector3f(0.004f, -0.011f, 0.007f) * static_cast<float>(i % 7));
  for (const float bound : {0.02f, 0.05f}) {
    std::vector<int> index;
    std::vector<float> d2;
    nn.nearest(queries, index, d2, 2, bound);
    size_t differ = 0, found = 0, ties = 0;
    std::vector<int> ref(1);
    std::vector<float> ref_d2(1);
    for (size_t i = 0; i < queries.size(); ++i) {
      Point q;
      q.getVector3fMap() = queries[i];
      tree.nearestKSearch(q, 1, ref, ref_d2);
      const bool within = ref_d2[0] < bound * bound;
      found += within;
      // the same distance to the bit (so an equally near point when not the same one)
      if (within) {
        differ += !(index[i] >= 0 && same_bits(d2[i], ref_d2[0]));
        ties += index[i] >= 0 && index[i] != ref[0];
      } else {
        differ += index[i] != -1 || !std::isinf(d2[i]);
      }
    }
    INFO("bound " << bound << ": " << found << " of " << queries.size() << " queries have a point within it, " << ties
                   << " an equally near other one");
    CHECK(found > queries.size() / 2);
    CHECK(differ == 0);
  }
}

// The resolution measure's search, a walk of the tree per leaf: each listed
// point's nearest other point must be the second of FLANN's k = 2 neighbours'
// squared distances (the point itself is the first), bit for bit, on real scans
// (the camera frame with its invalid pixels, listed and not, and every 3rd point
// of a 1 cm voxel grid), on a lattice stored twice (a twin at distance 0), 100
// points at one position (a leaf holding more than a leaf's share), a lone point,
// and with 1 and 2 threads.
TEST_CASE("nearest_other_sq_distance equals the second nearest's squared distance, bit for bit", "[nearest]") {
  const auto check = [](const Cloud& cloud, const std::vector<int>& points) {
    const NearestNeighbours nn(cloud);
    std::vector<Eigen::Vector3f> queries;
    for (const int i : points) queries.push_back(cloud[static_cast<size_t>(i)].getVector3fMap());
    std::vector<std::vector<float>> flann_d2;
    nn.neighbours(queries, 0.0, 2, 1, &flann_d2);
    std::vector<float> ref(queries.size(), std::numeric_limits<float>::infinity());  // NaN query, lone point
    for (size_t i = 0; i < queries.size(); ++i)
      if (flann_d2[i].size() == 2) ref[i] = flann_d2[i][1];
    size_t differ = 0;
    for (const int threads : {1, 2}) {
      const std::vector<float> d2 = nn.nearest_other_sq_distance(points, threads);
      REQUIRE(d2.size() == points.size());
      for (size_t i = 0; i < points.size(); ++i) differ += !same_bits(d2[i], ref[i]);
    }
    return differ;
  };
  const Frame capture = load_frame(test::data_file("pcl-pairwise/capture0002.pcd"));
  std::vector<int> every(capture.cloud->size());
  std::iota(every.begin(), every.end(), 0);  // NaN pixels included: infinity, as a NaN query's
  CHECK(check(*capture.cloud, every) == 0);
  Cloud::Ptr voxel(new Cloud);
  pcl::VoxelGrid<Point> grid;
  grid.setInputCloud(remove_non_finite(*capture.cloud));
  grid.setLeafSize(0.01f, 0.01f, 0.01f);
  grid.filter(*voxel);
  std::vector<int> third;
  for (int i = 0; i < static_cast<int>(voxel->size()); i += 3) third.push_back(i);
  CHECK(check(*voxel, third) == 0);
  Cloud twice, heap;
  for (int copy = 0; copy < 2; ++copy)
    for (int x = 0; x < 10; ++x)
      for (int y = 0; y < 10; ++y) {
        Point p;
        p.x = 0.03f * static_cast<float>(x), p.y = 0.03f * static_cast<float>(y), p.z = 1.0f;
        twice.push_back(p);
        if (copy == 0) heap.push_back(twice[0]);
      }
  heap.push_back(twice[11]);
  std::vector<int> all_twice(twice.size()), all_heap(heap.size());
  std::iota(all_twice.begin(), all_twice.end(), 0);
  std::iota(all_heap.begin(), all_heap.end(), 0);
  CHECK(check(twice, all_twice) == 0);
  CHECK(NearestNeighbours(twice).nearest_other_sq_distance({0, 57})[1] == 0.0f);  // its twin
  CHECK(check(heap, all_heap) == 0);
  CHECK(same_bits(NearestNeighbours(heap).nearest_other_sq_distance({100})[0], 0.03f * 0.03f + 0.03f * 0.03f));
  Cloud one;
  one.push_back(twice[0]);
  CHECK(std::isinf(NearestNeighbours(one).nearest_other_sq_distance({0})[0]));
  CHECK(NearestNeighbours(twice).nearest_other_sq_distance({}).empty());
}

// RANSAC's dense fitness counts the queries with a point strictly within the
// threshold: count_within must count what nearest_from finds, for queries on,
// near and far from a real scan (and NaN), at thresholds from below the point
// spacing to beyond the scan, with 1 and 2 threads, and on points exactly at
// the threshold (strictly within: not counted).
TEST_CASE("count_within counts nearest_from's answers within the bound", "[nearest]") {
  const Frame capture = load_frame(test::data_file("pcl-pairwise/capture0002.pcd"));
  const NearestNeighbours nn(*capture.cloud);
  std::vector<Eigen::Vector3f> queries;
  for (size_t i = 0; i < capture.cloud->size(); i += 37)
    if (is_finite((*capture.cloud)[i]))
      queries.push_back((*capture.cloud)[i].getVector3fMap() + Eigen::Vector3f(0.01f, -0.02f, 0.015f) * float(i % 7));
  queries.push_back(Eigen::Vector3f(std::nanf(""), 0, 0));
  queries.push_back(Eigen::Vector3f(40, 40, 40));
  for (const float threshold : {0.001f, 0.01f, 0.03f, 0.1f, 100.0f, std::numeric_limits<float>::infinity()})
    for (const int threads : {1, 2}) {
      std::vector<int> index;
      std::vector<float> d2;
      nn.nearest_from({}, queries, index, d2, threads, threshold);
      const auto found = static_cast<size_t>(std::count_if(index.begin(), index.end(), [](int j) { return j >= 0; }));
      INFO("threshold " << threshold << ", threads " << threads << ", found " << found << " of " << queries.size());
      CHECK(nn.count_within(queries, threshold, threads) == found);
    }
  Cloud line;
  for (int i = 0; i < 3; ++i) {
    Point p;
    p.x = 0.5f * static_cast<float>(i), p.y = p.z = 0;
    line.push_back(p);
  }
  const NearestNeighbours on_line(line);
  const std::vector<Eigen::Vector3f> between = {Eigen::Vector3f(0.25f, 0, 0)};
  CHECK(on_line.count_within(between, 0.25f, 1) == 0);  // exactly at the threshold
  CHECK(on_line.count_within(between, 0.2501f, 1) == 1);
  CHECK(NearestNeighbours(Cloud()).count_within(between, 1.0f, 1) == 0);
}

TEST_CASE("nearest_from: the lowest index of equally near points, the same answer with any hint, brute force's bits",
          "[nearest]") {
  // A 3 cm lattice with every point stored twice (a merged cloud: ties at every
  // query) and a non-finite point among them; the queries sit on and between the
  // lattice points, some beyond the bound, one NaN.
  Cloud cloud;
  for (int copy = 0; copy < 2; ++copy)
    for (int x = 0; x < 20; ++x)
      for (int y = 0; y < 15; ++y)
        for (int z = 0; z < 4; ++z) {
          Point p;
          p.x = 0.03f * static_cast<float>(x), p.y = 0.03f * static_cast<float>(y);
          p.z = 1.0f + 0.03f * static_cast<float>(z);
          cloud.push_back(p);
        }
  const size_t half = cloud.size() / 2;  // indices below: the first copies
  Point bad;
  bad.x = bad.y = bad.z = std::numeric_limits<float>::quiet_NaN();
  cloud.push_back(bad);
  const NearestNeighbours nn(cloud);
  std::vector<Eigen::Vector3f> queries;
  for (int i = 0; i < 3000; ++i) {
    const float u = static_cast<float>(i % 47) / 47.0f, v = static_cast<float>(i % 31) / 31.0f,
                w = static_cast<float>(i % 13) / 13.0f;
    queries.emplace_back(0.7f * u - 0.05f, 0.5f * v - 0.05f, 0.95f + 0.2f * w);
    if (i % 5 == 0) queries.back() = cloud[static_cast<size_t>(i) % half].getVector3fMap();  // exactly on a point
  }
  queries.emplace_back(std::numeric_limits<float>::quiet_NaN(), 0.0f, 1.0f);
  const float bound = 0.02f;
  // brute force: the least (squared distance, index) strictly within the bound
  std::vector<int> want(queries.size(), -1);
  std::vector<float> want_d2(queries.size(), std::numeric_limits<float>::infinity());
  for (size_t i = 0; i < queries.size(); ++i) {
    float best = bound * bound;
    for (size_t j = 0; j < cloud.size(); ++j) {
      if (!is_finite(cloud[j])) continue;
      const float ex = queries[i].x() - cloud[j].x, ey = queries[i].y() - cloud[j].y, ez = queries[i].z() - cloud[j].z;
      const float d2 = (ex * ex + ey * ey) + ez * ez;
      if (d2 < best) best = d2, want[i] = static_cast<int>(j), want_d2[i] = d2;
    }
  }
  // hints: none, the answer, its copy (the tie's higher index), a far point, and mixed
  std::vector<std::vector<int>> hints(4, std::vector<int>(queries.size(), -1));
  for (size_t i = 0; i < queries.size(); ++i) {
    if (want[i] >= 0) hints[0][i] = want[i], hints[1][i] = want[i] + static_cast<int>(half);
    hints[2][i] = static_cast<int>(cloud.size()) - 2;  // the last lattice point
    hints[3][i] = i % 3 == 0 ? -1 : static_cast<int>((i * 7919) % cloud.size());
  }
  hints[3][7] = static_cast<int>(cloud.size()) - 1;  // the NaN point
  size_t found = 0;
  for (size_t i = 0; i < queries.size(); ++i) found += want[i] >= 0;
  CHECK(found > queries.size() / 4);
  for (const int threads : {1, 2}) {
    for (int h = -1; h < 4; ++h) {
      std::vector<int> index;
      std::vector<float> d2;
      nn.nearest_from(h < 0 ? std::vector<int>() : hints[static_cast<size_t>(h)], queries, index, d2, threads, bound);
      size_t differ = 0;
      for (size_t i = 0; i < queries.size(); ++i)
        differ += index[i] != want[i] || !(want[i] < 0 ? std::isinf(d2[i]) : same_bits(d2[i], want_d2[i]));
      INFO("hint set " << h << ", " << threads << " threads: " << found << " queries with a point within "
                       << bound << " m, every one a tie of two copies");
      CHECK(differ == 0);
      // the first copy: every answer is below half
      CHECK(std::all_of(index.begin(), index.end(), [&](int j) { return j < static_cast<int>(half); }));
    }
  }
}

// ICP's searches (nearest_tracked) skip the search while a query's kept
// candidates prove the nearest has not changed. The answers must be
// nearest_from's, bit for bit, after every motion: on a real capture at 1 cm
// (with a copy of a fifth of it: exact ties), queries from the next capture
// moved by a sequence of small steps (0.05-3 mm, most queries then reuse their
// candidates), steps of about the bound (2 cm) and large jumps, with some NaN
// queries and points far from the cloud, bounded and unbounded, at 1 and 2
// threads. Stated tolerance: none.
TEST_CASE("nearest_tracked: nearest_from's answers after every motion, with most queries not searched again",
          "[nearest]") {
  const Cloud target = [] {
    Cloud c = *load_frame(test::data_file("pcl-pairwise/capture0001.pcd")).cloud;
    pcl::VoxelGrid<Point> vg;
    vg.setInputCloud(remove_non_finite(c));
    vg.setLeafSize(0.01f, 0.01f, 0.01f);
    Cloud out;
    vg.filter(out);
    for (size_t i = 0; i < out.size(); i += 5) out.push_back(out[i]);  // exact duplicates: ties
    return out;
  }();
  std::vector<Eigen::Vector3f> base;
  {
    const Cloud src = *remove_non_finite(*load_frame(test::data_file("pcl-pairwise/capture0002.pcd")).cloud);
    for (size_t i = 0; i < src.size(); i += 7) base.push_back(src[i].getVector3fMap());
    for (size_t i = 0; i < 50; ++i) base.push_back(base[i] + Eigen::Vector3f(0.5f, 0, 0));  // far from the cloud
  }
  const NearestNeighbours nn(target);
  std::mt19937 g(31);
  std::normal_distribution<double> normal(0.0, 1.0);
  for (const float bound : {0.02f, std::numeric_limits<float>::infinity()})
    for (const int threads : {1, 2}) {
      NearestTrack track;
      Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
      size_t differ = 0, reused = 0, total = 0;
      for (int step = 0; step < 40; ++step) {
        // mostly small steps, every 10th about the bound, every 13th a jump
        const double size = step % 13 == 12 ? 0.2 : step % 10 == 9 ? 0.02 : 0.0005 * (1 + step % 6);
        Eigen::Vector3d w(normal(g), normal(g), normal(g)), t(normal(g), normal(g), normal(g));
        T = Eigen::Translation3d(size * t.normalized()) * Eigen::AngleAxisd(size * 0.5, w.normalized()) * T;
        std::vector<Eigen::Vector3f> queries(base.size());
        for (size_t i = 0; i < base.size(); ++i) queries[i] = (T * base[i].cast<double>()).cast<float>();
        if (step % 7 == 3) queries[5] = Eigen::Vector3f::Constant(std::numeric_limits<float>::quiet_NaN());
        std::vector<int> got;
        std::vector<float> got_d2;
        nn.nearest_tracked(queries, track, got, got_d2, threads, bound);
        std::vector<int> want;
        std::vector<float> want_d2;
        nn.nearest_from({}, queries, want, want_d2, threads, bound);
        for (size_t i = 0; i < queries.size(); ++i) {
          differ += got[i] != want[i] || !(want[i] < 0 ? std::isinf(got_d2[i]) : same_bits(got_d2[i], want_d2[i]));
          reused += step > 0 && track.at[i] != queries[i];  // not searched at this call
        }
        total += step > 0 ? queries.size() : 0;
      }
      INFO("bound " << bound << ", " << threads << " threads: " << reused << " of " << total
                    << " answers without a search");
      CHECK(differ == 0);
      CHECK(reused > total / 2);
    }
}
