#include <pcl/kdtree/kdtree_flann.h>

#include <cmath>
#include <filesystem>

#include "reglab/cloud.hpp"
#include "reglab/metrics.hpp"
#include "reglab/synthetic.hpp"
#include "test_support.hpp"

using namespace reglab;
using Catch::Matchers::Contains;

namespace {
// 50 x 50 points at 1 cm spacing on the plane z = 1
Cloud::Ptr grid_50x50() {
  auto c = std::make_shared<Cloud>();
  for (int i = 0; i < 50; ++i)
    for (int j = 0; j < 50; ++j) {
      Point p;
      p.x = i * 0.01f, p.y = j * 0.01f, p.z = 1;
      c->push_back(p);
    }
  return c;
}
}  // namespace

TEST_CASE("cloud resolution is the mean nearest-neighbour spacing") {
  auto c = grid_50x50();
  CHECK(cloud_resolution(c) == Approx(0.01).epsilon(1e-3));
  // a frame's stored resolution wins over measuring (the pipeline's one value per pair)
  Frame f;
  f.cloud = c;
  CHECK(cloud_resolution(f) == Approx(0.01).epsilon(1e-3));
  f.resolution = 0.05;
  CHECK(cloud_resolution(f) == 0.05);
  CHECK(pair_resolution(0.01, 0.03) == Approx(0.02));
  CHECK(pair_resolution(0, 0.03) == Approx(0.03));
  CHECK(pair_resolution(0, 0) == 0);
  auto scene = make_synthetic_scene({0.02});
  CHECK(cloud_resolution(scene) == Approx(0.02).epsilon(0.15));
}

TEST_CASE("far_points finds a stray point kilometres from a tabletop, and nothing in a plain scene") {
  // a 50 x 50 grid at 1 cm spacing on z = 1 (0.49 m x 0.49 m): quartiles 0.12 and 0.37 m
  // on x and y, so the scale is 0.25 m and "far" is beyond 20 x 0.25 = 5 m of the median
  auto c = grid_50x50();
  CHECK(far_points(*c).count == 0);
  CHECK(far_points(*c).finite == 2500);
  Point stray;
  stray.x = stray.y = stray.z = 1000;  // 1.7 km away
  c->push_back(stray);
  Point nan;
  nan.x = nan.y = nan.z = std::numeric_limits<float>::quiet_NaN();
  c->push_back(nan);
  const FarPoints far = far_points(*c);
  CHECK(far.count == 1);
  CHECK(far.finite == 2501);
  // the others span exactly the grid
  CHECK(far.rest_extent.x() == Approx(0.49).margin(1e-6));
  CHECK(far.rest_extent.y() == Approx(0.49).margin(1e-6));
  CHECK(far.rest_extent.z() == Approx(0.0).margin(1e-9));
  // from the median point (0.25, 0.25, 1): sqrt(2 x 999.75^2 + 999^2) = 1731.3 m
  CHECK(far.farthest == Approx(std::sqrt(2 * 999.75 * 999.75 + 999.0 * 999.0)).epsilon(1e-6));
  // 4 m from the grid's centre is within 5 m: not a stray
  c->back() = stray;
  c->back().x = 0.25f + 4.0f, c->back().y = 0.25f, c->back().z = 1;
  CHECK(far_points(*c).count == 1);  // still only the point at 1.7 km
  // a group of more than 1 % of the points is part of the scene, not strays
  for (int k = 0; k < 30; ++k) c->push_back(stray);
  CHECK(far_points(*c).count == 0);
}

// What per-point pcl::KdTreeFLANN 2-nearest queries give: the mean distance to the
// second nearest (the first is the point itself) over 5000 samples at a fixed
// stride over the finite points, a zero distance (a duplicate) left out.
double pcl_resolution(const Cloud& c, size_t* counted) {
  auto finite = remove_non_finite(c);
  pcl::KdTreeFLANN<Point> tree;
  tree.setInputCloud(finite);
  const size_t n = finite->size(), samples = std::min<size_t>(n, 5000);
  const double stride = static_cast<double>(n) / samples;
  std::vector<int> idx(2);
  std::vector<float> d2(2);
  double sum = 0;
  size_t count = 0;
  for (size_t s = 0; s < samples; ++s)
    if (tree.nearestKSearch((*finite)[static_cast<size_t>(s * stride)], 2, idx, d2) == 2 && d2[1] > 0) {
      sum += std::sqrt(d2[1]);
      ++count;
    }
  *counted = count;
  return count ? sum / count : 0;
}

TEST_CASE("cloud_resolution: the per-point PCL k-d tree value exactly, on real and hostile clouds") {
  // cloud_resolution finds its 5000 sampled second-nearest distances without a
  // tree (cells around the samples, widened until each is found); the value must
  // stay what per-point pcl::KdTreeFLANN queries give (every Nres length resolves
  // against it), to the bit: a cloud with noise, NaNs and a duplicated point; a
  // real capture (NaN pixels: the sampling stride is not 1); a flat grid (no
  // volume: the cells start from its area); a line; a tabletop with one point
  // 10 km away (the extent the cells start from ignores it) and a second cluster;
  // a cloud of one position repeated (every distance 0: no value).
  const int which = GENERATE(0, 1, 2, 3, 4, 5);
  Cloud::Ptr c = std::make_shared<Cloud>();
  Point p;
  size_t minimum = 1000;
  switch (which) {
    case 0:
      c = std::make_shared<Cloud>(*make_synthetic_scene({0.01}));
      p.x = p.y = p.z = std::numeric_limits<float>::quiet_NaN();
      c->push_back(p);
      c->push_back((*c)[0]);  // a duplicate: distance 0 to its second nearest
      break;
    case 1:
      c = load_cloud(test::data_file("pcl-pairwise/capture0001.pcd"));
      break;
    case 2:
      c = grid_50x50();
      break;
    case 3:
      for (int i = 0; i < 3000; ++i) {
        p.x = 0.5f + static_cast<float>(i) * 0.003f * (1 + 0.3f * static_cast<float>(i % 7)), p.y = 2, p.z = -1;
        c->push_back(p);
      }
      break;
    case 4:
      c = grid_50x50();
      for (int i = 0; i < 40; ++i) {  // a second, sparser cluster 3 m away
        p.x = 3 + static_cast<float>(i) * 0.05f, p.y = 0.2f, p.z = 1;
        c->push_back(p);
      }
      p.x = 1e4f, p.y = -2e3f, p.z = 7;  // and one point 10 km away
      c->push_back(p);
      break;
    default:
      p.x = 1, p.y = 2, p.z = 3;
      for (int i = 0; i < 100; ++i) c->push_back(p);
      minimum = 0;
      break;
  }
  size_t count = 0;
  const double expected = pcl_resolution(*c, &count);
  INFO("case " << which << ": per-point " << expected << " m over " << count << " samples");
  REQUIRE(count >= minimum);
  CHECK(cloud_resolution(c) == expected);
}

TEST_CASE("rotation and translation errors") {
  const auto A = make_transform(10, Eigen::Vector3d::UnitZ(), {1, 2, 3});
  const auto B = make_transform(13, Eigen::Vector3d::UnitZ(), {1, 2, 3.5});
  CHECK(rotation_error_deg(A, B) == Approx(3.0).epsilon(1e-6));
  CHECK(translation_error_m(A, B) == Approx(0.5));
  CHECK(rotation_error_deg(A, A) == Approx(0.0).margin(1e-6));
  // small angles stay exact (acos of the trace would be off by ~0.01 deg here)
  const auto tiny = make_transform(10.001, Eigen::Vector3d::UnitZ(), {1, 2, 3});
  CHECK(rotation_error_deg(A, tiny) == Approx(0.001).epsilon(1e-4));
  CHECK(rotation_error_deg(A, make_transform(190, Eigen::Vector3d::UnitZ(), {1, 2, 3})) == Approx(180.0));
  CHECK_FALSE(registration_success(A, B));  // RTE 0.5 m > 0.3 m
  CHECK(registration_success(A, make_transform(12, Eigen::Vector3d::UnitZ(), {1, 2.2, 3})));
  CHECK_FALSE(registration_success(A, make_transform(30, Eigen::Vector3d::UnitX(), {1, 2, 3})));
}

TEST_CASE("evaluate_fit measures fitness and inlier RMSE") {
  auto src = make_synthetic_scene({0.03});
  const auto T = make_transform(0, Eigen::Vector3d::UnitZ(), {0.004, 0, 0});
  const Fit exact = evaluate_fit(*src, *transformed(*src, T), T, 0.01);
  CHECK(exact.fitness == Approx(1.0));
  CHECK(exact.inlier_rmse == Approx(0).margin(1e-6));
  const Fit off = evaluate_fit(*src, *transformed(*src, T), Eigen::Isometry3d::Identity(), 0.01);
  CHECK(off.fitness == Approx(1.0));
  CHECK(off.inlier_rmse == Approx(0.004).epsilon(0.05));
}

TEST_CASE("load_cloud rejects bad files with one clear error") {
  const std::string dir = test::temp_dir("cloud_io");
  auto expect = [](const std::string& path, const std::string& text) {
    try {
      load_cloud(path);
      FAIL("no error for " << path);
    } catch (const InputError& e) {
      CHECK_THAT(e.what(), Contains(path));
      CHECK_THAT(e.what(), Contains(text));
    }
  };
  expect(dir + "/missing.pcd", "no such file");
  expect(dir, "is a directory");
  test::write_file(dir + "/notes.txt", "hello");
  expect(dir + "/notes.txt", "unknown cloud format");
  test::write_file(dir + "/empty.pcd", "");
  expect(dir + "/empty.pcd", "empty");
  test::write_file(dir + "/garbage.pcd", "this is not a point cloud\n\x01\x02\x03");
  expect(dir + "/garbage.pcd", "not a PCD file");
  test::write_file(dir + "/garbage.ply", "ply\nformat ascii 1.0\nelement vertex 3\nend_header\n1 2\n");
  expect(dir + "/garbage.ply", "");
  // a binary PCD cut in the middle of its data
  auto scene = make_synthetic_scene({0.05});
  save_cloud(dir + "/full.pcd", *scene);
  const auto size = std::filesystem::file_size(dir + "/full.pcd");
  std::filesystem::copy_file(dir + "/full.pcd", dir + "/cut.pcd");
  std::filesystem::resize_file(dir + "/cut.pcd", size / 2);
  expect(dir + "/cut.pcd", "");
  // all NaN
  auto nan = std::make_shared<Cloud>();
  nan->resize(10);
  for (auto& p : *nan) p.x = p.y = p.z = std::numeric_limits<float>::quiet_NaN();
  nan->is_dense = false;
  save_cloud(dir + "/nan.pcd", *nan);
  expect(dir + "/nan.pcd", "no finite point");
  // empty cloud with a valid header
  test::write_file(dir + "/zero.pcd",
                   "VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 0\nHEIGHT 1\nPOINTS 0\nDATA ascii\n");
  expect(dir + "/zero.pcd", "");
}

TEST_CASE("save and load keep points, colour and normals") {
  const std::string dir = test::temp_dir("cloud_roundtrip");
  auto scene = make_synthetic_scene({0.05});
  for (const char* ext : {".pcd", ".ply"}) {
    save_cloud(dir + "/scene" + ext, *scene);
    auto back = load_cloud(dir + "/scene" + ext);
    REQUIRE(back->size() == scene->size());
    CHECK((*back)[7].x == Approx((*scene)[7].x));
    CHECK((*back)[7].normal_z == Approx((*scene)[7].normal_z));
    CHECK((*back)[7].r == (*scene)[7].r);
    CHECK(has_normals(*back));
    CHECK(has_colour(*back));
  }
}

TEST_CASE("load_transform reads a 4x4 matrix and rejects non-rigid ones") {
  const std::string dir = test::temp_dir("transform_io");
  test::write_file(dir + "/T.txt", "0 -1 0 1\n1 0 0 2\n0 0 1 3\n0 0 0 1\n");
  const auto T = load_transform(dir + "/T.txt");
  CHECK(T.translation().y() == Approx(2));
  CHECK(rotation_error_deg(T, make_transform(90, Eigen::Vector3d::UnitZ(), {1, 2, 3})) == Approx(0).margin(1e-6));
  test::write_file(dir + "/bad.txt", "2 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n");
  CHECK_THROWS_AS(load_transform(dir + "/bad.txt"), InputError);
  test::write_file(dir + "/short.txt", "1 0 0\n");
  CHECK_THROWS_AS(load_transform(dir + "/short.txt"), InputError);
  test::write_file(dir + "/word.txt", "1 0 0 x\n");
  CHECK_THROWS_WITH(load_transform(dir + "/word.txt"), Contains("word.txt:1"));
}

TEST_CASE("transformed moves the sensor pose with the cloud") {
  // hand-computed: origin (1, 0, 0), no rotation; T = 90 degrees about z, then
  // (0, 0, 2): origin (0, 1, 2), orientation the 90-degree turn
  auto c = grid_50x50();
  c->sensor_origin_ = Eigen::Vector4f(1, 0, 0, 0);
  c->sensor_orientation_ = Eigen::Quaternionf::Identity();
  const Eigen::Isometry3d T = make_transform(90, Eigen::Vector3d::UnitZ(), {0, 0, 2});
  const Cloud::Ptr m = transformed(*c, T);
  CHECK((m->sensor_origin_.head<3>() - Eigen::Vector3f(0, 1, 2)).norm() < 1e-6f);
  CHECK(m->sensor_origin_[3] == 0);
  CHECK((m->sensor_orientation_.toRotationMatrix() - T.linear().cast<float>()).cwiseAbs().maxCoeff() < 1e-6f);
  // a similarity (the study's scaled copies): the origin scaled, the orientation the rotation alone
  Cloud s = *c;
  move_sensor(s, Eigen::Affine3d(Eigen::Scaling(2.0)));
  CHECK((s.sensor_origin_.head<3>() - Eigen::Vector3f(2, 0, 0)).norm() < 1e-6f);
  CHECK(s.sensor_orientation_.angularDistance(Eigen::Quaternionf::Identity()) < 1e-6f);
}

TEST_CASE("normals estimated on a moved copy are the original's turned, none flipped") {
  // mOSD learn17 on a 1 cm voxel grid moved by 40 degrees about z and 1.5 m along x (the moved copies
  // of the studies and benchmarks), normals estimated after the move and oriented
  // towards the sensor: with the sensor moved along (transformed), every normal is
  // the original's rotated; with the original's sensor pose kept (the old copies),
  // some surfaces' normals come out flipped (SHOT reads their signs: issue 22)
  const Registry& reg = test::registry();
  auto normals = reg.create<Filter>("normals", reg.require(Kind::Filter, "normals").info->params.with({{"radius", "3cm"}}));
  auto voxel = reg.create<Filter>("voxel_grid", reg.require(Kind::Filter, "voxel_grid").info->params.with({{"leaf", "1cm"}}));
  const Frame raw = voxel->apply(test::frame_of(load_cloud(test::data_file("mosd/learn17.pcd")), "learn17"));
  const Eigen::Isometry3d T = make_transform(40, Eigen::Vector3d::UnitZ(), {1.5, 0, 0});
  auto flipped = [&](const Cloud::Ptr& moved) {
    const Frame a = normals->apply(raw), b = normals->apply(test::frame_of(moved, "moved"));
    REQUIRE(a.cloud->size() == b.cloud->size());
    long n = 0, flips = 0;
    for (size_t i = 0; i < a.cloud->size(); ++i) {
      const Eigen::Vector3d na = (*a.cloud)[i].getNormalVector3fMap().cast<double>();
      const Eigen::Vector3d nb = (*b.cloud)[i].getNormalVector3fMap().cast<double>();
      if (!na.allFinite() || !nb.allFinite()) continue;
      ++n;
      flips += (T.linear() * na).dot(nb) < 0;
    }
    REQUIRE(n > 5000);
    return flips;
  };
  const Cloud::Ptr moved = transformed(*raw.cloud, T);
  CHECK(flipped(moved) == 0);
  Cloud::Ptr kept = std::make_shared<Cloud>(*moved);
  kept->sensor_origin_ = raw.cloud->sensor_origin_;
  kept->sensor_orientation_ = raw.cloud->sensor_orientation_;
  CHECK(flipped(kept) > 100);
}
