// kinect2 source: simulator geometry and noise, determinism, simulate -> record
// -> replay round trip, replay of each supported layout on fixtures written
// here, and bad inputs (file and line, exit code 2 through the CLI).
#include <png.h>
// libjpeg needs FILE and size_t declared first
#include <cstdio>
#include <jpeglib.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>

#include "reglab/cloud.hpp"
#include "reglab/engine/data.hpp"
#include "test_support.hpp"

namespace fs = std::filesystem;
using reglab::Cloud;
using reglab::Frame;
using reglab::Source;

namespace {

constexpr double kFx = 365.456, kCx = 254.878, kCy = 205.395;

std::shared_ptr<Source> make_source(std::map<std::string, std::string> params) {
  const auto& reg = reglab::test::registry();
  const auto& entry = reg.require(reglab::Kind::Source, "kinect2");
  params.emplace("threads", "2");
  return reg.create<Source>("kinect2", entry.info->params.with(params));
}

Frame first_frame(const std::map<std::string, std::string>& params) {
  auto s = make_source(params);
  auto f = s->next();
  REQUIRE(f);
  return *f;
}

// A scene file: planes perpendicular to the world z axis at the given depths
// (the camera at the origin looks along +z with an identity pose).
std::string write_scene(const std::string& dir, const std::string& body) {
  const std::string obj = dir + "/scene.obj";
  reglab::test::write_file(obj, body);
  reglab::test::write_file(dir + "/identity.txt", "0 0 0 0 0 0 1\n");
  return obj;
}

std::string wall_at(double z, double half = 20) {
  std::ostringstream s;
  s << "v " << -half << " " << -half << " " << z << "\nv " << half << " " << -half << " " << z << "\nv " << half << " "
    << half << " " << z << "\nv " << -half << " " << half << " " << z << "\n";
  return s.str();
}

std::map<std::string, std::string> wall_params(const std::string& dir) {
  return {{"scene", dir + "/scene.obj"}, {"trajectory", "poses"}, {"poses", dir + "/identity.txt"}};
}

double sigma_z_mm(double z, double theta) {
  const double a = theta / (M_PI / 2 - theta);
  return 1.5 - 0.5 * z + 0.3 * z * z + 0.1 * std::pow(z, 1.5) * a * a;
}

bool same_point(const reglab::Point& a, const reglab::Point& b) {
  const bool fa = std::isfinite(a.z), fb = std::isfinite(b.z);
  if (fa != fb) return false;
  if (!fa) return true;
  return a.x == b.x && a.y == b.y && a.z == b.z && a.r == b.r && a.g == b.g && a.b == b.b;
}

void write_png16(const std::string& path, int w, int h, const std::vector<uint16_t>& data) {
  png_image img{};
  img.version = PNG_IMAGE_VERSION;
  img.width = static_cast<png_uint_32>(w);
  img.height = static_cast<png_uint_32>(h);
  img.format = PNG_FORMAT_LINEAR_Y;  // 16-bit grey, samples in host order
  fs::create_directories(fs::path(path).parent_path());
  REQUIRE(png_image_write_to_file(&img, path.c_str(), 0, data.data(), 0, nullptr) != 0);
}

void write_png8(const std::string& path, int w, int h, int channels, const std::vector<uint8_t>& data) {
  png_image img{};
  img.version = PNG_IMAGE_VERSION;
  img.width = static_cast<png_uint_32>(w);
  img.height = static_cast<png_uint_32>(h);
  img.format = channels == 3 ? PNG_FORMAT_RGB : PNG_FORMAT_GRAY;
  fs::create_directories(fs::path(path).parent_path());
  REQUIRE(png_image_write_to_file(&img, path.c_str(), 0, data.data(), 0, nullptr) != 0);
}

void write_jpeg(const std::string& path, int w, int h, const std::vector<uint8_t>& rgb) {
  fs::create_directories(fs::path(path).parent_path());
  FILE* f = std::fopen(path.c_str(), "wb");
  REQUIRE(f != nullptr);
  jpeg_compress_struct info{};
  jpeg_error_mgr err{};
  info.err = jpeg_std_error(&err);
  jpeg_create_compress(&info);
  jpeg_stdio_dest(&info, f);
  info.image_width = static_cast<JDIMENSION>(w);
  info.image_height = static_cast<JDIMENSION>(h);
  info.input_components = 3;
  info.in_color_space = JCS_RGB;
  jpeg_set_defaults(&info);
  jpeg_set_quality(&info, 95, TRUE);
  jpeg_start_compress(&info, TRUE);
  while (info.next_scanline < info.image_height) {
    JSAMPROW row = const_cast<uint8_t*>(rgb.data()) + static_cast<size_t>(info.next_scanline) * w * 3;
    jpeg_write_scanlines(&info, &row, 1);
  }
  jpeg_finish_compress(&info);
  jpeg_destroy_compress(&info);
  std::fclose(f);
}

// A small 64x48 depth/colour pair: a plane at `z` metres with a gradient colour.
constexpr int kW = 64, kH = 48;
const char* kIntrinsics = "fx: 60\nfy: 60\ncx: 31.5\ncy: 23.5\nwidth: 64\nheight: 48\n";
std::vector<uint16_t> plane_depth(double z, double scale) {
  return std::vector<uint16_t>(kW * kH, static_cast<uint16_t>(std::lround(z * scale)));
}
std::vector<uint8_t> gradient_rgb() {
  std::vector<uint8_t> c(kW * kH * 3);
  for (int i = 0; i < kW * kH; ++i) c[3 * i] = static_cast<uint8_t>(i % 256), c[3 * i + 1] = 100, c[3 * i + 2] = 200;
  return c;
}

std::string tum_fixture(const std::string& dir) {
  reglab::test::write_file(dir + "/intrinsics.yaml", kIntrinsics);
  std::string depth = "# depth\n", rgb = "# rgb\n", gt = "# ground truth\n";
  for (int i = 0; i < 3; ++i) {
    const std::string n = std::to_string(i);
    write_png16(dir + "/depth/" + n + ".png", kW, kH, plane_depth(1.0 + 0.5 * i, 5000));
    write_png8(dir + "/rgb/" + n + ".png", kW, kH, 3, gradient_rgb());
    const double t = 100.0 + i * 0.1;
    depth += std::to_string(t) + " depth/" + n + ".png\n";
    rgb += std::to_string(t + 0.004) + " rgb/" + n + ".png\n";  // colour a few ms off, as recorded
  }
  for (int k = 0; k < 40; ++k)  // ground truth at 100 Hz, moving along x
    gt += std::to_string(99.9 + k * 0.01) + " " + std::to_string(0.01 * k) + " 0 0 0 0 0 1\n";
  reglab::test::write_file(dir + "/depth.txt", depth);
  reglab::test::write_file(dir + "/rgb.txt", rgb);
  reglab::test::write_file(dir + "/groundtruth.txt", gt);
  return dir;
}

std::string pipeline_file(const std::string& dir) {
  const std::string p = dir + "/refine.yaml";
  reglab::test::write_file(p, "reglab: 1\nname: refine\nrefiner: {icp_point_to_plane: {}}\n");
  return p;
}

std::string data_file(const std::string& dir, const std::string& params) {
  const std::string p = dir + "/data.yaml";
  reglab::test::write_file(p, "reglab: 1\ndata:\n  source: {kinect2: {" + params + "}}\n  frames: {source: 1, target: 0}\n");
  return p;
}

}  // namespace

TEST_CASE("geometry: pixels back-project through the Kinect V2 intrinsics", "[kinect2][geometry]") {
  const std::string dir = reglab::test::temp_dir("k2_geometry");
  write_scene(dir, wall_at(2.0) + "f 1 2 3 4\n");
  auto p = wall_params(dir);
  p["noise"] = "false";
  const Frame f = first_frame(p);
  REQUIRE(f.cloud->width == 512);
  REQUIRE(f.cloud->height == 424);
  REQUIRE(f.cloud->isOrganized());
  REQUIRE(f.intrinsics);
  CHECK(f.intrinsics->fx == Approx(kFx));
  CHECK(f.intrinsics->fy == Approx(kFx));
  CHECK(f.intrinsics->cx == Approx(kCx));
  CHECK(f.intrinsics->cy == Approx(kCy));
  CHECK(f.intrinsics->min_depth == Approx(0.5));
  CHECK(f.intrinsics->max_depth == Approx(4.5));
  REQUIRE(f.T_world_frame);
  CHECK(f.T_world_frame->matrix().isApprox(Eigen::Matrix4d::Identity()));
  CHECK(f.cloud->sensor_origin_.norm() == 0.0f);
  // a known pixel at a known depth (tolerance 0.01 mm)
  for (auto [u, v] : {std::pair{100, 300}, std::pair{0, 0}, std::pair{511, 423}, std::pair{255, 205}}) {
    const auto& pt = f.cloud->at(u, v);
    INFO("pixel " << u << "," << v);
    CHECK(pt.z == Approx(2.0).margin(1e-5));
    CHECK(pt.x == Approx((u - kCx) * 2.0 / kFx).margin(1e-5));
    CHECK(pt.y == Approx((v - kCy) * 2.0 / kFx).margin(1e-5));
  }
  CHECK(reglab::count_finite(*f.cloud) == 512u * 424u);
}

TEST_CASE("geometry: nothing valid outside 0.5-4.5 m", "[kinect2][geometry]") {
  SECTION("the room with every noise term on") {
    const Frame f = first_frame({{"views", "4"}});
    size_t valid = 0;
    for (const auto& p : *f.cloud)
      if (std::isfinite(p.z)) {
        ++valid;
        REQUIRE(p.z >= 0.5f);
        REQUIRE(p.z <= 4.5f);
      }
    CHECK(valid > 100000u);  // most of the 217088 pixels see the room
  }
  SECTION("walls too near or too far are invisible") {
    for (double z : {0.3, 0.45, 4.6, 6.0}) {
      const std::string dir = reglab::test::temp_dir("k2_range");
      write_scene(dir, wall_at(z) + "f 1 2 3 4\n");
      const Frame f = first_frame(wall_params(dir));
      INFO("wall at " << z << " m");
      CHECK(reglab::count_finite(*f.cloud) == 0u);
    }
  }
}

TEST_CASE("noise: a fronto-parallel wall has the axial std of Fankhauser et al. (within 20%)", "[kinect2][noise]") {
  for (double z : {1.0, 3.0}) {
    const std::string dir = reglab::test::temp_dir("k2_noise");
    write_scene(dir, wall_at(z) + "f 1 2 3 4\n");
    const Frame f = first_frame(wall_params(dir));  // every noise term on, defaults
    double sum = 0, sum2 = 0, expected2 = 0;
    size_t n = 0;
    for (int v = 162; v < 262; ++v)
      for (int u = 205; u < 305; ++u) {
        const auto& p = f.cloud->at(u, v);
        if (!std::isfinite(p.z)) continue;
        const double e = p.z - z;
        const double theta = std::atan(std::hypot((u - kCx) / kFx, (v - kCy) / kFx));
        sum += e, sum2 += e * e, ++n;
        expected2 += std::pow(1e-3 * sigma_z_mm(z, theta), 2);
      }
    REQUIRE(n > 9000u);
    const double mean = sum / n, sd = std::sqrt(sum2 / n - mean * mean), expected = std::sqrt(expected2 / n);
    INFO("wall at " << z << " m: std " << sd * 1e3 << " mm, sigma_z " << expected * 1e3 << " mm");
    CHECK(std::abs(sd - expected) < 0.2 * expected);
    CHECK(std::abs(mean) < 0.2 * expected);
  }
}

TEST_CASE("noise: off gives exact depth and flying pixels only near depth edges", "[kinect2][noise]") {
  const std::string dir = reglab::test::temp_dir("k2_edges");
  // a wall at 3 m and a 1 x 1 m board at 1.5 m in front of it
  write_scene(dir, wall_at(3.0) + "v -0.5 -0.5 1.5\nv 0.5 -0.5 1.5\nv 0.5 0.5 1.5\nv -0.5 0.5 1.5\nf 1 2 3 4\nf 5 6 7 8\n");
  auto p = wall_params(dir);
  p["noise"] = "false";
  const Frame exact = first_frame(p);
  size_t board = 0;
  for (int v = 0; v < 424; ++v)
    for (int u = 0; u < 512; ++u) {
      const auto& pt = exact.cloud->at(u, v);
      REQUIRE(std::isfinite(pt.z));
      // the board covers |x|, |y| < 0.5 at 1.5 m
      const bool on_board = std::abs(pt.x) < 0.5f && std::abs(pt.y) < 0.5f && pt.z < 2;
      REQUIRE(pt.z == Approx(on_board ? 1.5 : 3.0).margin(1e-5));
      board += on_board;
    }
  CHECK(board > 10000u);

  auto q = wall_params(dir);
  q["axial_noise"] = "0";
  q["lateral_noise"] = "0";
  q["dropout"] = "0";
  q["colour_noise"] = "0";
  q["flying_pixels"] = "1";
  const Frame flying = first_frame(q);
  size_t mixed = 0;
  for (int v = 0; v < 424; ++v)
    for (int u = 0; u < 512; ++u) {
      const auto& a = flying.cloud->at(u, v);
      const auto& b = exact.cloud->at(u, v);
      if (!std::isfinite(a.z) || std::abs(a.z - b.z) < 1e-4f) continue;
      ++mixed;
      // the exact depth map has a jump of more than 5 cm within one pixel
      float jump = 0;
      for (int dv = -1; dv <= 1; ++dv)
        for (int du = -1; du <= 1; ++du) {
          const int uu = std::clamp(u + du, 0, 511), vv = std::clamp(v + dv, 0, 423);
          jump = std::max(jump, std::abs(exact.cloud->at(uu, vv).z - b.z));
        }
      INFO("mixed pixel at " << u << "," << v);
      REQUIRE(jump > 0.05f);
      REQUIRE(a.z > 1.5f - 1e-4f);  // between the two surfaces
      REQUIRE(a.z < 3.0f + 1e-4f);
    }
  CHECK(mixed > 100u);  // the board's outline is ~1100 edge pixels
}

TEST_CASE("determinism: the same seed gives the same frames, another seed other noise", "[kinect2][determinism]") {
  auto a = make_source({{"views", "6"}, {"seed", "7"}});
  auto b = make_source({{"views", "6"}, {"seed", "7"}, {"threads", "1"}});
  auto c = make_source({{"views", "6"}, {"seed", "8"}});
  REQUIRE(a->size() == std::optional<size_t>(6));
  for (int i = 0; i < 2; ++i) {
    const Frame fa = *a->next(), fb = *b->next(), fc = *c->next();
    REQUIRE(fa.cloud->size() == fb.cloud->size());
    size_t same_ab = 0, same_ac = 0;
    for (size_t k = 0; k < fa.cloud->size(); ++k) {
      same_ab += same_point((*fa.cloud)[k], (*fb.cloud)[k]);
      same_ac += same_point((*fa.cloud)[k], (*fc.cloud)[k]);
    }
    CHECK(same_ab == fa.cloud->size());      // identical, whatever the thread count
    CHECK(same_ac < fa.cloud->size() / 2);   // another seed: other noise
    CHECK(fa.T_world_frame->isApprox(*fc.T_world_frame));  // but the same poses
  }
}

TEST_CASE("round trip: simulate -> record -> replay returns the points and poses", "[kinect2][roundtrip]") {
  const std::string dir = reglab::test::temp_dir("k2_roundtrip") + "/rec";
  std::vector<Frame> original;
  {
    auto sim = make_source({{"views", "3"}, {"record", dir}, {"jitter_translation", "2cm"}, {"jitter_rotation", "2deg"}});
    while (auto f = sim->next()) original.push_back(*f);
  }
  REQUIRE(original.size() == 3);
  for (const std::string format : {"auto", "redwood", "pcd"}) {
    std::map<std::string, std::string> p = {{"mode", "replay"}, {"format", format}, {"path", dir}};
    if (format == "pcd") p["path"] = dir + "/cloud", p["poses"] = dir + "/groundtruth.txt";
    auto replay = make_source(p);
    REQUIRE(replay->size() == std::optional<size_t>(3));
    for (const auto& o : original) {
      const Frame r = *replay->next();
      INFO("format " << format << ", frame " << o.id);
      REQUIRE(r.cloud->width == 512);
      REQUIRE(r.cloud->height == 424);
      REQUIRE(r.T_world_frame);
      CHECK((r.T_world_frame->matrix() - o.T_world_frame->matrix()).cwiseAbs().maxCoeff() < 1e-6);
      size_t bad = 0;
      for (size_t k = 0; k < o.cloud->size(); ++k) {
        const auto &a = (*o.cloud)[k], &b = (*r.cloud)[k];
        if (std::isfinite(a.z) != std::isfinite(b.z)) {
          ++bad;
          continue;
        }
        if (!std::isfinite(a.z)) continue;
        // PNG depth steps are 0.2 mm (x 5000): at most 0.1 mm off, x and y scale with z
        const float tol = format == "pcd" ? 0.0f : 1.0e-4f + 1e-6f;
        if (std::abs(a.z - b.z) > tol || std::abs(a.x - b.x) > 1.5f * tol + 1e-6f || std::abs(a.y - b.y) > 1.5f * tol + 1e-6f ||
            a.r != b.r || a.g != b.g || a.b != b.b)
          ++bad;
      }
      CHECK(bad == 0u);
    }
    CHECK_FALSE(replay->next());
  }
}

TEST_CASE("replay: TUM, Redwood, iai_kinect2 and PCD folders", "[kinect2][replay]") {
  SECTION("TUM RGB-D: depth / 5000, nearest-timestamp associations, groundtruth poses") {
    const std::string dir = tum_fixture(reglab::test::temp_dir("k2_tum"));
    auto s = make_source({{"mode", "replay"}, {"path", dir}});
    REQUIRE(s->size() == std::optional<size_t>(3));
    for (int i = 0; i < 3; ++i) {
      const Frame f = *s->next();
      REQUIRE(f.cloud->width == kW);
      REQUIRE(f.cloud->height == kH);
      const double z = 1.0 + 0.5 * i;
      CHECK(f.cloud->at(10, 20).z == Approx(z).margin(1e-4));
      CHECK(f.cloud->at(10, 20).x == Approx((10 - 31.5) * z / 60).margin(1e-4));
      CHECK(static_cast<int>(f.cloud->at(10, 20).r) == (20 * kW + 10) % 256);
      CHECK(f.timestamp == Approx(100.0 + 0.1 * i));
      REQUIRE(f.T_world_frame);  // gt at 99.9 + 0.01 k: the nearest is x = 0.01 (10 + 10 i)
      CHECK(f.T_world_frame->translation().x() == Approx(0.1 + 0.1 * i).margin(1e-9));
    }
  }
  SECTION("Redwood / Open3D: depth in mm, colour, .log trajectory") {
    const std::string dir = reglab::test::temp_dir("k2_redwood");
    reglab::test::write_file(dir + "/intrinsics.yaml", kIntrinsics);
    std::string log;
    for (int i = 0; i < 2; ++i) {
      char name[16];
      std::snprintf(name, sizeof name, "%06d.png", i);
      write_png16(dir + "/depth/" + name, kW, kH, plane_depth(2.0, 1000));
      write_png8(dir + "/color/" + name, kW, kH, 3, gradient_rgb());
      log += std::to_string(i) + " " + std::to_string(i) + " " + std::to_string(i + 1) + "\n1 0 0 " +
             std::to_string(0.5 * i) + "\n0 1 0 0\n0 0 1 0\n0 0 0 1\n";
    }
    reglab::test::write_file(dir + "/trajectory.log", log);
    auto s = make_source({{"mode", "replay"}, {"path", dir}});
    REQUIRE(s->size() == std::optional<size_t>(2));
    (void)s->next();
    const Frame f = *s->next();
    CHECK(f.cloud->at(5, 5).z == Approx(2.0).margin(1e-6));
    CHECK(f.cloud->at(5, 5).g == 100);
    REQUIRE(f.T_world_frame);
    CHECK(f.T_world_frame->translation().x() == Approx(0.5));
  }
  SECTION("Redwood with JPEG colour (as Open3D's datasets ship it)") {
    const std::string dir = reglab::test::temp_dir("k2_redwood_jpg");
    reglab::test::write_file(dir + "/intrinsics.yaml", kIntrinsics);
    write_png16(dir + "/depth/000000.png", kW, kH, plane_depth(2.0, 1000));
    write_jpeg(dir + "/color/000000.jpg", kW, kH, gradient_rgb());
    reglab::test::write_file(dir + "/trajectory.log", "0 0 1\n1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n");
    const Frame f = *make_source({{"mode", "replay"}, {"path", dir}})->next();
    CHECK(std::abs(static_cast<int>(f.cloud->at(5, 5).g) - 100) <= 4);  // lossy at quality 95
    CHECK(std::abs(static_cast<int>(f.cloud->at(5, 5).b) - 200) <= 4);
    // a JPEG cut short is an input error naming the file, not a crash or an exit()
    reglab::test::write_file(dir + "/color/000000.jpg", "\xff\xd8\xff\xe0 not really a jpeg");
    try {
      (void)make_source({{"mode", "replay"}, {"path", dir}})->next();
      FAIL("no error");
    } catch (const reglab::InputError& e) {
      CHECK_THAT(e.what(), Catch::Matchers::Contains("000000.jpg"));
    }
  }
  SECTION("iai_kinect2: NNNN_cloud.pcd, or NNNN_depth.png in mm at 512x424") {
    const std::string dir = reglab::test::temp_dir("k2_iai");
    auto cloud = std::make_shared<Cloud>(4u, 3u);
    for (auto& p : *cloud) p.x = 0.1f, p.y = 0.2f, p.z = 1.0f, p.r = 10, p.g = 20, p.b = 30;
    reglab::save_cloud(dir + "/0000_cloud.pcd", *cloud);
    write_png16(dir + "/0001_depth.png", 512, 424, std::vector<uint16_t>(512 * 424, 1500));
    auto s = make_source({{"mode", "replay"}, {"path", dir}});
    REQUIRE(s->size() == std::optional<size_t>(2));
    const Frame a = *s->next();
    CHECK(a.cloud->width == 4);
    CHECK(a.cloud->height == 3);
    CHECK(a.cloud->at(1, 1).z == Approx(1.0));
    const Frame b = *s->next();
    REQUIRE(b.intrinsics);
    CHECK(b.intrinsics->fx == Approx(kFx));  // Kinect V2 defaults for a 512x424 depth image
    CHECK(b.cloud->at(100, 300).z == Approx(1.5));
    CHECK(b.cloud->at(100, 300).x == Approx((100 - kCx) * 1.5 / kFx).margin(1e-5));
  }
  SECTION("a folder of organized PCD files with a poses file") {
    const std::string dir = reglab::test::temp_dir("k2_pcd");
    for (int i = 0; i < 3; ++i) {
      auto cloud = std::make_shared<Cloud>(8u, 6u);
      for (auto& p : *cloud) p.x = 0, p.y = 0, p.z = 1.0f + i, p.r = 50;
      reglab::save_cloud(dir + "/frame" + std::to_string(i) + ".pcd", *cloud);
    }
    reglab::test::write_file(dir + "/groundtruth.txt", "0 0 0 0 0 0 1\n1 0 0 0 0 0 1\n2 0 0 0 0 0 1\n");
    auto s = make_source({{"mode", "replay"}, {"path", dir}, {"format", "pcd"}});
    REQUIRE(s->size() == std::optional<size_t>(3));
    (void)s->next();
    (void)s->next();
    const Frame f = *s->next();
    CHECK(f.cloud->isOrganized());
    CHECK(f.cloud->at(3, 3).z == Approx(3.0));
    CHECK(f.T_world_frame->translation().x() == Approx(2.0));
  }
}

TEST_CASE("data block: frames by index with ground truth from their poses", "[kinect2][data]") {
  const std::string dir = reglab::test::temp_dir("k2_data");
  const std::string file = data_file(dir, "views: 24, seed: 3");
  const auto spec = reglab::load_data(file, reglab::test::registry());
  CHECK(spec.source.plugin == "kinect2");
  CHECK(spec.source_frame == 1);
  CHECK(spec.target_frame == 0);
  const auto pair = reglab::load_pair(spec, reglab::test::registry());
  REQUIRE(pair.T_target_source);
  // neighbouring views of a 24-view pan: 15 degrees apart, same position
  const Eigen::AngleAxisd aa(pair.T_target_source->linear());
  CHECK(aa.angle() * 180 / M_PI == Approx(15.0).margin(1e-6));
  CHECK(pair.T_target_source->translation().norm() < 1e-9);

  reglab::test::write_file(dir + "/bad.yaml", "data:\n  source: {kinect2: {mode: simulate, viewz: 3}}\n");
  try {
    reglab::load_data(dir + "/bad.yaml", reglab::test::registry());
    FAIL("no error for an unknown key");
  } catch (const reglab::InputError& e) {
    CHECK_THAT(e.what(), Catch::Contains("bad.yaml:2:") && Catch::Contains("views"));
  }
}

TEST_CASE("bad inputs: a clear error with file and line, exit code 2 through the CLI", "[kinect2][errors]") {
  const std::string dir = reglab::test::temp_dir("k2_bad");
  const std::string pipeline = pipeline_file(dir);
  auto run = [&](const std::string& data_params) {
    return reglab::test::run_cli({"run", pipeline, "--data", data_file(dir, data_params)});
  };
  SECTION("missing folder") {
    const auto r = run("mode: replay, path: " + dir + "/no_such_folder");
    CHECK(r.exit_code == 2);
    CHECK_THAT(r.err, Catch::Contains("no_such_folder") && Catch::Contains("no such folder"));
  }
  SECTION("malformed trajectory line (TUM groundtruth.txt)") {
    const std::string seq = tum_fixture(dir + "/tum");
    std::ofstream(seq + "/groundtruth.txt", std::ios::app) << "100.5 1 2 3 0 0\n";
    const auto r = run("mode: replay, path: " + seq);
    CHECK(r.exit_code == 2);
    CHECK_THAT(r.err, Catch::Contains("groundtruth.txt:42") && Catch::Contains("malformed trajectory line"));
  }
  SECTION("malformed trajectory line (Redwood .log)") {
    const std::string seq = dir + "/redwood";
    reglab::test::write_file(seq + "/intrinsics.yaml", kIntrinsics);
    write_png16(seq + "/depth/000000.png", kW, kH, plane_depth(2.0, 1000));
    reglab::test::write_file(seq + "/trajectory.log", "0 0 1\n1 0 0 0\n0 1 0\n0 0 1 0\n0 0 0 1\n");
    const auto r = run("mode: replay, path: " + seq);
    CHECK(r.exit_code == 2);
    CHECK_THAT(r.err, Catch::Contains("trajectory.log:3") && Catch::Contains("malformed trajectory line"));
  }
  SECTION("depth PNG with the wrong bit depth") {
    const std::string seq = tum_fixture(dir + "/tum8");
    write_png8(seq + "/depth/0.png", kW, kH, 1, std::vector<uint8_t>(kW * kH, 9));
    const auto r = run("mode: replay, path: " + seq);
    CHECK(r.exit_code == 2);
    CHECK_THAT(r.err, Catch::Contains("depth/0.png") && Catch::Contains("not 16-bit"));
  }
  SECTION("unmatched timestamps") {
    const std::string seq = tum_fixture(dir + "/tum_unmatched");
    reglab::test::write_file(seq + "/rgb.txt", "# rgb\n100.0 rgb/0.png\n105.0 rgb/1.png\n106.0 rgb/2.png\n");
    const auto r = run("mode: replay, path: " + seq);
    CHECK(r.exit_code == 2);
    CHECK_THAT(r.err, Catch::Contains("depth.txt:3") && Catch::Contains("unmatched timestamp"));
  }
  SECTION("a bad mesh and a bad simulate argument") {
    reglab::test::write_file(dir + "/bad.obj", "v 0 0 1\nv 1 0 1\nv 0 1\nf 1 2 3\n");
    const auto r = reglab::test::run_cli({"simulate", "--scene", dir + "/bad.obj", "-o", dir + "/out"});
    CHECK(r.exit_code == 2);
    CHECK_THAT(r.err, Catch::Contains("bad.obj:3"));
    const auto r2 = reglab::test::run_cli({"simulate", "--set", "viewz=3", "-o", dir + "/out"});
    CHECK(r2.exit_code == 2);
    CHECK_THAT(r2.err, Catch::Contains("views"));
  }
  SECTION("live without libfreenect2 says how to build it") {
    const auto r = run("mode: live");
    CHECK(r.exit_code == 2);  // built without it, or built with it and no sensor plugged in
    CHECK_THAT(r.err, Catch::Contains("REGLAB_WITH_FREENECT2") || Catch::Contains("no Kinect V2 is connected"));
  }
}

TEST_CASE("reglab simulate writes frames that replay reads back", "[kinect2][cli]") {
  const std::string dir = reglab::test::temp_dir("k2_cli") + "/sim";
  const auto r = reglab::test::run_cli({"simulate", "--views", "2", "--seed", "5", "-o", dir});
  REQUIRE(r.exit_code == 0);
  for (const char* f : {"rgb.txt", "depth.txt", "groundtruth.txt", "trajectory.log", "intrinsics.yaml",
                        "depth/000001.png", "rgb/000001.png", "cloud/000001.pcd"})
    CHECK(fs::exists(fs::path(dir) / f));
  auto s = make_source({{"mode", "replay"}, {"path", dir}});
  CHECK(s->size() == std::optional<size_t>(2));
  const Frame f = *s->next();
  CHECK(reglab::count_finite(*f.cloud) > 100000u);
  CHECK(reglab::has_colour(*f.cloud));
}
