// Loaders read every field type correctly or refuse the file; ASCII rows are
// strict; declared sizes are checked before allocating; outputs are atomic;
// YAML duplicate keys and out-of-range "res" lengths are errors (issue 10).
#include <sys/stat.h>
#include <unistd.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <pcl/io/pcd_io.h>

#include "reglab/cloud.hpp"
#include "reglab/input_output.hpp"
#include "reglab/yaml_util.hpp"
#include "test_support.hpp"

using namespace reglab;
using Catch::Matchers::Contains;
namespace fs = std::filesystem;

namespace {

// 24 points on a tilted grid, with coordinates that survive every integer type
// once scaled (integers are written as x*1000, i.e. millimetres). All positive:
// a negative value cast to an unsigned type is undefined (UBSan found it here).
std::vector<Eigen::Vector3d> grid_points() {
  std::vector<Eigen::Vector3d> v;
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j < 4; ++j) v.emplace_back(0.125 * i + 0.25, 0.0625 * j + 0.5, 1.5 + 0.25 * i - 0.125 * j);
  return v;
}

template <class T>
void put(std::string& bytes, T v) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  bytes.append(b, sizeof(T));
}

// A binary PCD whose x y z are TYPE/SIZE as given; `scale` maps metres to the stored value.
template <class T>
std::string binary_pcd(const char* type, double scale) {
  const auto pts = grid_points();
  std::ostringstream h;
  h << "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE " << sizeof(T) << " " << sizeof(T) << " " << sizeof(T)
    << "\nTYPE " << type << " " << type << " " << type << "\nCOUNT 1 1 1\nWIDTH " << pts.size()
    << "\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " << pts.size() << "\nDATA binary\n";
  std::string s = h.str();
  for (const auto& p : pts)
    for (int k = 0; k < 3; ++k) put(s, static_cast<T>(std::llround(p[k] * scale * 1e6) / 1e6));
  return s;
}

std::string ascii_pcd_header(size_t points, const std::string& fields = "x y z", const std::string& size = "4 4 4",
                             const std::string& type = "F F F", const std::string& count = "1 1 1") {
  std::ostringstream h;
  h << "VERSION 0.7\nFIELDS " << fields << "\nSIZE " << size << "\nTYPE " << type << "\nCOUNT " << count
    << "\nWIDTH " << points << "\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " << points << "\nDATA ascii\n";
  return h.str();
}

void check_grid(const Cloud& c, double tol) {
  const auto pts = grid_points();
  REQUIRE(c.size() == pts.size());
  for (size_t i = 0; i < pts.size(); ++i) {
    CHECK(c[i].x == Approx(pts[i].x()).margin(tol));
    CHECK(c[i].y == Approx(pts[i].y()).margin(tol));
    CHECK(c[i].z == Approx(pts[i].z()).margin(tol));
  }
}

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no InputError)";
}

}  // namespace

TEST_CASE("PCD doubles and every integer type load converted, never as (0,0,0)") {
  const std::string dir = test::temp_dir("loaders_types");
  struct Case {
    std::string name, bytes;
    double scale;
  };
  const std::vector<Case> cases = {
      {"f8", binary_pcd<double>("F", 1.0), 1.0},         {"f4", binary_pcd<float>("F", 1.0), 1.0},
      {"i2", binary_pcd<std::int16_t>("I", 1000), 1000},   {"u2", binary_pcd<std::uint16_t>("U", 1000), 1000},
      {"i4", binary_pcd<std::int32_t>("I", 1000), 1000},   {"u4", binary_pcd<std::uint32_t>("U", 1000), 1000},
      {"i8", binary_pcd<std::int64_t>("I", 1000), 1000},   {"u8", binary_pcd<std::uint64_t>("U", 1000), 1000}};
  for (const auto& c : cases) {
    INFO(c.name);
    const std::string path = dir + "/" + c.name + ".pcd";
    test::write_file(path, c.bytes);
    const auto cloud = load_cloud(path);
    if (c.scale == 1.0) {
      check_grid(*cloud, 1e-6);
    } else {
      // integer millimetres: the loader returns the stored integers as floats
      const auto pts = grid_points();
      REQUIRE(cloud->size() == pts.size());
      for (size_t i = 0; i < pts.size(); ++i) CHECK((*cloud)[i].z == Approx(std::round(pts[i].z() * 1000)).margin(0.5));
    }
  }
  // 1-byte integers: small values, exact
  std::string s = ascii_pcd_header(3, "x y z", "1 1 1", "I I U");
  s += "1 -2 3\n4 5 250\n-7 8 9\n";
  test::write_file(dir + "/i1.pcd", s);
  const auto c = load_cloud(dir + "/i1.pcd");
  REQUIRE(c->size() == 3);
  CHECK((*c)[0].y == -2.0f);
  CHECK((*c)[1].z == 250.0f);
  CHECK((*c)[2].x == -7.0f);
}

namespace {

// Every field reglab keeps, compared exactly (the loaders copy bytes; NaN == NaN here).
void check_same_points(const Cloud& a, const Cloud& b) {
  REQUIRE(a.size() == b.size());
  auto same = [](float u, float v) { return (std::isnan(u) && std::isnan(v)) || u == v; };
  for (size_t i = 0; i < a.size(); ++i) {
    INFO("point " << i);
    REQUIRE(same(a[i].x, b[i].x));
    REQUIRE(same(a[i].y, b[i].y));
    REQUIRE(same(a[i].z, b[i].z));
    REQUIRE(same(a[i].normal_x, b[i].normal_x));
    REQUIRE(same(a[i].normal_z, b[i].normal_z));
    REQUIRE(same(a[i].curvature, b[i].curvature));
    REQUIRE(a[i].rgba == b[i].rgba);
  }
}

}  // namespace

TEST_CASE("binary and binary_compressed PCD bodies load exactly what PCL wrote, viewpoint included") {
  const std::string dir = test::temp_dir("loaders_pcd_bodies");
  Cloud original;
  // 70001 points of 32 bytes: the reader hands them over a megabyte (32768
  // points) at a time, so three pieces, the last one short
  for (int i = 0; i < 70001; ++i) {
    Point p;
    p.x = 0.01f * static_cast<float>(i % 300) - 1.5f;
    p.y = std::sin(0.1f * static_cast<float>(i));
    p.z = 2.0f + 0.001f * static_cast<float>(static_cast<long>(i) * i % 97);
    p.normal_x = 0.6f, p.normal_y = 0.0f, p.normal_z = 0.8f, p.curvature = 0.001f * i;
    p.r = static_cast<std::uint8_t>(i), p.g = static_cast<std::uint8_t>(255 - i % 256), p.b = 7, p.a = 255;
    original.push_back(p);
  }
  original[17].x = original[17].y = original[17].z = std::numeric_limits<float>::quiet_NaN();
  original[32768].x = original[32768].y = original[32768].z = std::numeric_limits<float>::quiet_NaN();
  original.sensor_origin_ = Eigen::Vector4f(0.5f, -0.25f, 1.0f, 0.0f);
  original.sensor_orientation_ = Eigen::Quaternionf(Eigen::AngleAxisf(0.3f, Eigen::Vector3f::UnitY()));
  for (const std::string kind : {"binary", "binary_compressed", "ascii"}) {
    INFO(kind);
    const std::string path = dir + "/" + kind + ".pcd";
    pcl::PCDWriter w;
    const int rc = kind == "binary" ? w.writeBinary(path, original)
                   : kind == "ascii" ? w.writeASCII(path, original, 9)
                                     : w.writeBinaryCompressed(path, original);
    REQUIRE(rc == 0);
    const auto loaded = load_cloud(path);
    if (kind == "ascii") {
      REQUIRE(loaded->size() == original.size());  // 9 digits: within float rounding
      CHECK((*loaded)[42].y == Approx(original[42].y).margin(1e-6));
    } else {
      check_same_points(*loaded, original);
    }
    CHECK(loaded->sensor_origin_.isApprox(original.sensor_origin_, 1e-6f));
    CHECK(loaded->sensor_orientation_.coeffs().isApprox(original.sensor_orientation_.coeffs(), 1e-6f));
  }
}

TEST_CASE("a binary PCD body that starts like a header line is point data, not header (fuzz finding)") {
  // PCL's PCDReader keeps parsing header lines after DATA: these bytes made it
  // re-define the fields and crash (tests/fuzz/corpus/pcd/pcd-segv-in-pcl-pcdreader-read.pcd).
  const std::string dir = test::temp_dir("loaders_pcd_header_like_body");
  const char first[] = "FIELDS q\nxyz";  // 12 bytes: the first point's x y z
  std::string s =
      "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 4\nHEIGHT 1\n"
      "VIEWPOINT 0 0 0 1 0 0 0\nPOINTS 4\nDATA binary\n";
  s.append(first, 12);
  float xyz[3];
  std::memcpy(xyz, first, 12);
  for (int i = 1; i < 4; ++i)
    for (int k = 0; k < 3; ++k) put(s, static_cast<float>(i + 0.5 * k));
  test::write_file(dir + "/c.pcd", s);
  const auto cloud = load_cloud(dir + "/c.pcd");
  REQUIRE(cloud->size() == 4);
  CHECK((*cloud)[0].x == xyz[0]);
  CHECK((*cloud)[0].z == xyz[2]);
  CHECK((*cloud)[3].x == 3.0f);
  CHECK((*cloud)[3].z == 4.0f);
}

TEST_CASE("the shared real PCD captures load as PCL loads them") {
  for (const char* rel : {"open3d/fragment.pcd", "mosd/learn0.pcd", "pcl-pairwise/capture0001.pcd"}) {
    const std::string path = test::data_file(rel);
    INFO(rel);
    Cloud pcl_cloud;
    REQUIRE(pcl::io::loadPCDFile(path, pcl_cloud) == 0);
    const auto ours = load_cloud(path);
    // reglab sets absent normals to NaN and absent colour to black; compare what the file has
    REQUIRE(ours->size() == pcl_cloud.size());
    for (size_t i = 0; i < ours->size(); i += 7) {
      const auto &a = (*ours)[i], &b = pcl_cloud[i];
      REQUIRE(((std::isnan(a.x) && std::isnan(b.x)) || a.x == b.x));
      REQUIRE(((std::isnan(a.z) && std::isnan(b.z)) || a.z == b.z));
    }
    CHECK(ours->sensor_origin_.isApprox(pcl_cloud.sensor_origin_));
  }
}

TEST_CASE("PCD field types that are not numbers are refused naming the cloud file") {
  const std::string dir = test::temp_dir("loaders_badtypes");
  std::string s = ascii_pcd_header(1, "x y z", "2 2 2", "F F F");
  s += "1 2 3\n";
  test::write_file(dir + "/f2.pcd", s);
  const std::string e = error_of([&] { load_cloud(dir + "/f2.pcd"); });
  CHECK_THAT(e, Contains("f2.pcd:4") && Contains("TYPE F SIZE 2") && Contains("fix:"));
  s = ascii_pcd_header(1, "x y z", "4 4 4", "F F X");
  s += "1 2 3\n";
  test::write_file(dir + "/tx.pcd", s);
  CHECK_THAT(error_of([&] { load_cloud(dir + "/tx.pcd"); }), Contains("tx.pcd") && Contains("TYPE X"));
  s = ascii_pcd_header(1, "x y z", "4 4 4", "F F F", "1 2 1");
  s += "1 2 3 4\n";
  test::write_file(dir + "/count.pcd", s);
  CHECK_THAT(error_of([&] { load_cloud(dir + "/count.pcd"); }), Contains("count.pcd") && Contains("COUNT 2"));
  s = ascii_pcd_header(1, "x y", "4 4", "F F", "1 1");
  s += "1 2\n";
  test::write_file(dir + "/noz.pcd", s);
  CHECK_THAT(error_of([&] { load_cloud(dir + "/noz.pcd"); }), Contains("noz.pcd") && Contains("no 'z' field"));
}

TEST_CASE("ASCII PCD rows are parsed strictly") {
  const std::string dir = test::temp_dir("loaders_ascii");
  test::write_file(dir + "/words.pcd", ascii_pcd_header(2) + "1 2 3\nfoo bar baz\n");
  CHECK_THAT(error_of([&] { load_cloud(dir + "/words.pcd"); }),
             Contains("words.pcd:12:1") && Contains("'foo' is not a number"));
  test::write_file(dir + "/two.pcd", ascii_pcd_header(2) + "1 2 3\n4 5\n");
  CHECK_THAT(error_of([&] { load_cloud(dir + "/two.pcd"); }), Contains("two.pcd:12") && Contains("row has 2 values"));
  test::write_file(dir + "/four.pcd", ascii_pcd_header(1) + "1 2 3 4\n");
  CHECK_THAT(error_of([&] { load_cloud(dir + "/four.pcd"); }), Contains("four.pcd:11") && Contains("row has 4 values"));
  test::write_file(dir + "/more.pcd", ascii_pcd_header(1) + "1 2 3\n4 5 6\n");
  CHECK_THAT(error_of([&] { load_cloud(dir + "/more.pcd"); }), Contains("more.pcd:12") && Contains("more rows than"));
  test::write_file(dir + "/fewer.pcd", ascii_pcd_header(3) + "1 2 3\n4 5 6\n");
  CHECK_THAT(error_of([&] { load_cloud(dir + "/fewer.pcd"); }), Contains("fewer.pcd") && Contains("has 2 rows"));
  test::write_file(dir + "/glued.pcd", ascii_pcd_header(1) + "1 2 3x\n");
  CHECK_THAT(error_of([&] { load_cloud(dir + "/glued.pcd"); }), Contains("'3x' is not a number"));
  // nan is how PCL writes invalid points: accepted; blank lines are skipped
  test::write_file(dir + "/ok.pcd", ascii_pcd_header(3) + "1 2 3\n\nnan nan nan\n0.5 -1e-2 7\n");
  const auto c = load_cloud(dir + "/ok.pcd");
  REQUIRE(c->size() == 3);
  CHECK(count_finite(*c) == 2);
  CHECK((*c)[2].y == Approx(-0.01));
}

TEST_CASE("ASCII PLY rows are parsed as strictly as ASCII PCD rows (issue 16)") {
  const std::string dir = test::temp_dir("loaders_ply_ascii");
  auto header = [](int vertices, const std::string& more = "") {
    return "ply\nformat ascii 1.0\nelement vertex " + std::to_string(vertices) +
           "\nproperty float x\nproperty float y\nproperty float z\n" + more + "end_header\n";
  };
  // PCL's reader dropped these rows without a word and the run converged
  test::write_file(dir + "/words.ply", header(3) + "1 2 3\nfoo bar baz\n4 5 6\n");
  CHECK_THAT(error_of([&] { load_cloud(dir + "/words.ply"); }),
             Contains("words.ply:9:1") && Contains("'foo' is not a number") && Contains("fix:"));
  test::write_file(dir + "/names.ply", header(2) + "1 2 3\nx y z\n");
  CHECK_THAT(error_of([&] { load_cloud(dir + "/names.ply"); }), Contains("names.ply:9:1") && Contains("'x'"));
  test::write_file(dir + "/two.ply", header(2) + "1.0 2.0 3.0\n4.0 5.0\n");
  CHECK_THAT(error_of([&] { load_cloud(dir + "/two.ply"); }), Contains("two.ply:9") && Contains("row has 2 values"));
  test::write_file(dir + "/fewer.ply", header(3) + "1.0 2.0 3.0\n4.0 5.0 6.0\n");
  CHECK_THAT(error_of([&] { load_cloud(dir + "/fewer.ply"); }), Contains("has 2 rows of element 'vertex'"));
  test::write_file(dir + "/more.ply", header(1) + "1 2 3\n4 5 6\n");
  CHECK_THAT(error_of([&] { load_cloud(dir + "/more.ply"); }), Contains("more.ply:9") && Contains("more rows than"));
  // a face list: its count, then the items; a wrong count is a wrong row
  const std::string faces = "element face 1\nproperty list uchar int vertex_indices\n";
  test::write_file(dir + "/badface.ply", header(3, faces) + "0 0 0\n1 0 0\n0 1 0\n3 0 1\n");
  CHECK_THAT(error_of([&] { load_cloud(dir + "/badface.ply"); }),
             Contains("badface.ply:13") && Contains("element 'face'"));
  // a mesh with faces: accepted as before
  test::write_file(dir + "/ok.ply", header(3, faces) + "0 0 0\n1 0 0\n0 1.5 -2e-1\n3 0 1 2\n");
  const auto c = load_cloud(dir + "/ok.ply");
  REQUIRE(c->size() == 3);
  CHECK((*c)[2].z == Approx(-0.2));
}

TEST_CASE("YAML aliases are bounded by what they expand to, not walked (issue 16)") {
  auto bomb = [](int levels) {
    std::string t = "a0: &a0 [x]\n";
    for (int i = 1; i <= levels; ++i) {
      t += "a" + std::to_string(i) + ": &a" + std::to_string(i) + " [";
      for (int k = 0; k < 10; ++k) t += (k ? ", *a" : "*a") + std::to_string(i - 1);
      t += "]\n";
    }
    return t;
  };
  // 10 levels of 10 are 10^10 values: refused at the alias that passes 100000,
  // at once (the duplicate-key check used to walk every expansion: minutes)
  CHECK_THAT(error_of([&] { parse_yaml(bomb(10), "b.yaml"); }),
             Contains("b.yaml:6:") && Contains("expand to more than 100000") && Contains("fix:"));
  CHECK_THAT(error_of([&] { parse_yaml(bomb(5), "b.yaml"); }), Contains("b.yaml:6:"));
  // 4 levels add 23550 values: an ordinary document, its aliases resolved
  const YAML::Node ok = parse_yaml(bomb(4), "ok.yaml");
  CHECK(ok["a4"][9][9][9][9][0].as<std::string>() == "x");
  CHECK_THAT(error_of([&] { parse_yaml("a: &a {b: *a}\n", "self.yaml"); }),
             Contains("self.yaml:1:") && Contains("refers to a node that contains it"));
  // a shared block of parameters is what aliases are for
  CHECK(parse_yaml("p: &p {radius: 3}\nq: *p\n", "share.yaml")["q"]["radius"].as<int>() == 3);
}

TEST_CASE("validate of a cloud or image says what the file is, not a YAML error at a byte (issue 16)") {
  const std::string dir = test::temp_dir("loaders_not_yaml");
  test::write_file(dir + "/scan.pcd", ascii_pcd_header(1) + "1 2 3\n");
  CHECK_THAT(error_of([&] { read_text_file(dir + "/scan.pcd"); }),
             Contains("scan.pcd: is a point cloud (.pcd), not a YAML file") && Contains("fix:"));
  test::write_file(dir + "/blob.yaml", std::string("reglab: 1\n\0\x01", 13));
  CHECK_THAT(error_of([&] { read_text_file(dir + "/blob.yaml"); }), Contains("is a binary file"));
}

TEST_CASE("declared sizes are checked against the limits before allocating") {
  const std::string dir = test::temp_dir("loaders_limits");
  // binary_compressed declaring 0xFFFFFFF0 bytes uncompressed (issue 10: 23 s and 8.4 GB)
  std::string s =
      "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 10\nHEIGHT 1\nPOINTS 10\n"
      "DATA binary_compressed\n";
  put<std::uint32_t>(s, 16);
  put<std::uint32_t>(s, 0xFFFFFFF0u);
  s += std::string(16, '\0');
  test::write_file(dir + "/huge.pcd", s);
  CHECK_THAT(error_of([&] { load_cloud(dir + "/huge.pcd"); }),
             Contains("huge.pcd") && Contains("4,294,967,280 bytes uncompressed"));
  // consistent with POINTS, but 4 GB from 16 bytes is more than LZF can expand
  s = "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 357913941\nHEIGHT 1\n"
      "POINTS 357913941\nDATA binary_compressed\n";
  put<std::uint32_t>(s, 16);
  put<std::uint32_t>(s, 357913941u * 12u);
  s += std::string(16, '\0');
  test::write_file(dir + "/ratio.pcd", s);
  CHECK_THAT(error_of([&] { load_cloud(dir + "/ratio.pcd"); }), Contains("ratio.pcd") && Contains("cannot hold"));
  // over the point limit: refused from the header alone, whatever the data
  test::write_file(dir + "/points.pcd",
                   "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 600000000\nHEIGHT 1\n"
                   "POINTS 600000000\nDATA ascii\n1 2 3\n");
  CHECK_THAT(error_of([&] { load_cloud(dir + "/points.pcd"); }),
             Contains("points.pcd") && Contains("600,000,000 points") && Contains("REGLAB_MAX_POINTS"));
  test::write_file(dir + "/ply.ply",
                   "ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\nproperty float x\n"
                   "property float y\nproperty float z\nend_header\n");
  CHECK_THAT(error_of([&] { load_cloud(dir + "/ply.ply"); }), Contains("ply.ply:3") && Contains("REGLAB_MAX_POINTS"));
  // the limits are configurable: a 24-point cloud is refused under a 10-point limit
  test::write_file(dir + "/grid.pcd", binary_pcd<float>("F", 1.0));
  const InputLimits saved = input_limits();
  InputLimits small = saved;
  small.max_points = 10;
  set_input_limits(small);
  const std::string e = error_of([&] { load_cloud(dir + "/grid.pcd"); });
  set_input_limits(saved);
  CHECK_THAT(e, Contains("24 points, over the limit of 10"));
  CHECK(load_cloud(dir + "/grid.pcd")->size() == 24);
  // a YAML file over the YAML limit is refused before parsing
  test::write_file(dir + "/big.yaml", std::string(5u << 20, '#'));
  CHECK_THAT(error_of([&] { read_text_file(dir + "/big.yaml"); }),
             Contains("big.yaml") && Contains("REGLAB_MAX_YAML_BYTES"));
}

TEST_CASE("PLY double and integer vertex properties load converted") {
  const std::string dir = test::temp_dir("loaders_ply");
  const auto pts = grid_points();
  for (const std::string type : {"double", "float64", "float"}) {
    INFO(type);
    std::ostringstream h;
    h << "ply\nformat binary_little_endian 1.0\nelement vertex " << pts.size() << "\nproperty " << type
      << " x\nproperty " << type << " y\nproperty " << type << " z\nend_header\n";
    std::string s = h.str();
    for (const auto& p : pts)
      for (int k = 0; k < 3; ++k) type == "float" ? put(s, static_cast<float>(p[k])) : put(s, p[k]);
    test::write_file(dir + "/" + type + ".ply", s);
    check_grid(*load_cloud(dir + "/" + type + ".ply"), 1e-6);
  }
  for (const std::string type : {"int", "short", "uint", "int32"}) {
    INFO(type);
    std::ostringstream s;
    s << "ply\nformat ascii 1.0\nelement vertex 3\nproperty " << type << " x\nproperty " << type << " y\nproperty "
      << type << " z\nend_header\n1 2 3\n40 50 60\n700 800 900\n";
    test::write_file(dir + "/" + type + ".ply", s.str());
    const auto c = load_cloud(dir + "/" + type + ".ply");
    REQUIRE(c->size() == 3);
    CHECK((*c)[0].x == 1.0f);
    CHECK((*c)[1].y == 50.0f);
    CHECK((*c)[2].z == 900.0f);
  }
  test::write_file(dir + "/half.ply",
                   "ply\nformat ascii 1.0\nelement vertex 1\nproperty half x\nproperty half y\nproperty half z\n"
                   "end_header\n1 2 3\n");
  CHECK_THAT(error_of([&] { load_cloud(dir + "/half.ply"); }), Contains("half.ply:4") && Contains("'half'"));
  test::write_file(dir + "/noz.ply",
                   "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n1 2\n");
  CHECK_THAT(error_of([&] { load_cloud(dir + "/noz.ply"); }), Contains("noz.ply:3") && Contains("no 'z'"));
}

TEST_CASE("save_cloud and write_file_atomic replace a symbolic link instead of writing through it") {
  const std::string dir = test::temp_dir("loaders_atomic");
  test::write_file(dir + "/input.txt", "precious");
  fs::create_symlink("input.txt", dir + "/out.json");
  write_file_atomic(dir + "/out.json", "{}\n");
  CHECK_FALSE(fs::is_symlink(dir + "/out.json"));
  std::ifstream in(dir + "/input.txt");
  std::string kept;
  std::getline(in, kept);
  CHECK(kept == "precious");
  auto cloud = std::make_shared<Cloud>();
  for (const auto& p : grid_points()) {
    Point q;
    q.x = static_cast<float>(p.x()), q.y = static_cast<float>(p.y()), q.z = static_cast<float>(p.z());
    cloud->push_back(q);
  }
  fs::create_symlink("input.txt", dir + "/a.ply");
  save_cloud(dir + "/a.ply", *cloud);
  CHECK_FALSE(fs::is_symlink(dir + "/a.ply"));
  check_grid(*load_cloud(dir + "/a.ply"), 1e-6);
  CHECK(fs::file_size(dir + "/input.txt") == 8);
  // no temporary file is left behind
  size_t files = 0;
  for (const auto& e : fs::directory_iterator(dir)) files += e.path().filename().string()[0] == '.' ? 100 : 1;
  CHECK(files == 3);
  fs::create_directory(dir + "/d.json");
  CHECK_THAT(error_of([&] { write_file_atomic(dir + "/d.json", "{}"); }), Contains("d.json") && Contains("directory"));
}

TEST_CASE("duplicate YAML keys are errors at the second key") {
  const std::string text = "reglab: 1\nname: a\npipeline:\n  refiner:\n    icp_point_to_point:\n"
                           "      max_iterations: 10\n      max_iterations: 20\n";
  CHECK_THAT(error_of([&] { parse_yaml(text, "p.yaml"); }),
             Contains("p.yaml:7:7") && Contains("duplicate key 'max_iterations'") && Contains("fix:"));
  CHECK_THAT(error_of([&] { parse_yaml("a: 1\nb: [ {c: 1, c: 2} ]\n", "q.yaml"); }), Contains("q.yaml:2:"));
  CHECK(parse_yaml("a: 1\nb: {a: 2}\n", "ok.yaml")["b"]["a"].as<int>() == 2);  // same key, other map: fine
}

TEST_CASE("lengths in res are range-checked at parse time and once the resolution is known") {
  const ParamTable table{p_length("radius", "5res", 1e-4, 10.0, "r")};
  Params p = table.defaults();
  // 1e9res is over 10 m for any cloud sampled coarser than 1 um
  CHECK_THAT(error_of([&] { table.set(p, "radius", "1e9res", {"p.yaml", 7, 15}, "fpfh"); }),
             Contains("p.yaml:7:15") && Contains("for any cloud resolution"));
  table.set(p, "radius", "2000res", {"p.yaml", 7, 15}, "fpfh");
  check_resolved_lengths(table, p, 0.001, {"p.yaml", 7, 15}, "fpfh");  // 2 m: in range
  // 2000 x 2^-7 m = 15.6 m > 10 m (a power of two keeps "at most 1280res" exact)
  CHECK_THAT(error_of([&] { check_resolved_lengths(table, p, 0.0078125, {"p.yaml", 7, 15}, "fpfh"); }),
             Contains("p.yaml:7:15") && Contains("resolves to 15.6 m") && Contains("at most 1280res"));
  table.set(p, "radius", "1e-3res", {}, "fpfh");
  CHECK_THAT(error_of([&] { check_resolved_lengths(table, p, 0.01, {}, "fpfh"); }), Contains("resolves to 10 um"));
}

TEST_CASE("lengths print with three significant digits in a readable unit") {
  CHECK(fmt_length_m(0) == "0 m");
  CHECK(fmt_length_m(3.2e-7) == "0.32 um");
  CHECK(fmt_length_m(4.25e-6) == "4.25 um");
  CHECK(fmt_length_m(0.0123456) == "12.3 mm");
  CHECK(fmt_length_m(2.5) == "2.5 m");
  CHECK(fmt_length_m(12345.0) == "12.3 km");
  CHECK(fmt_length_m(999.0) == "999 m");
  CHECK(fmt_length_m(1731.3) == "1.73 km");  // was "1.73e+03 m" (three digits of a number in m)
  CHECK(fmt_length_m(8.71e-12) == "8.71e-12 m");  // an exact fit's rounding noise
}
