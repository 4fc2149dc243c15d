// reglab's own cloud readers and writers (core/src/io) against PCL's, which
// the tests still link: the same points, normals, colours and faces from the
// same files; files we write read back bit for bit, by PCL too; LZF against
// PCL's compressor, corrupt data refused without reading or writing outside the
// buffers.
#include <pcl/PolygonMesh.h>
#include <pcl/io/lzf.h>
#include <pcl/io/pcd_io.h>
#include <pcl/io/ply_io.h>

#include <cstring>
#include <random>

#include "../../core/src/io/formats.hpp"
#include "reglab/cloud.hpp"
#include "test_support.hpp"

using namespace reglab;
using Catch::Matchers::Contains;

namespace {

bool same(float a, float b) { return (std::isnan(a) && std::isnan(b)) || std::memcmp(&a, &b, sizeof a) == 0; }

// Every field of Point reglab reads, bit for bit (NaN equals NaN).
void check_same_points(const Cloud& a, const Cloud& b, bool normals, bool colour) {
  REQUIRE(a.size() == b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    INFO("point " << i);
    REQUIRE(same(a[i].x, b[i].x));
    REQUIRE(same(a[i].y, b[i].y));
    REQUIRE(same(a[i].z, b[i].z));
    if (normals) {
      REQUIRE(same(a[i].normal_x, b[i].normal_x));
      REQUIRE(same(a[i].normal_y, b[i].normal_y));
      REQUIRE(same(a[i].normal_z, b[i].normal_z));
    }
    if (colour) {
      REQUIRE(a[i].r == b[i].r);
      REQUIRE(a[i].g == b[i].g);
      REQUIRE(a[i].b == b[i].b);
    }
  }
}

template <class T>
void put(std::string& bytes, T v, bool big_endian) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  if (big_endian) std::reverse(b, b + sizeof(T));
  bytes.append(b, sizeof(T));
}

}  // namespace

TEST_CASE("LZF: what PCL's compressor wrote decompresses exactly, and corrupt data gives 0") {
  std::mt19937 rng(5);
  for (const size_t n : {1u, 31u, 32u, 1000u, 100000u}) {
    std::vector<char> raw(n);
    // half repetitive (back references, overlapping ones among them), half noise (literal runs)
    for (size_t i = 0; i < n; ++i) raw[i] = i < n / 2 ? static_cast<char>(i % 7) : static_cast<char>(rng());
    std::vector<char> packed(n * 2 + 64);
    const unsigned size = pcl::lzfCompress(raw.data(), static_cast<unsigned>(n), packed.data(),
                                           static_cast<unsigned>(packed.size()));
    REQUIRE(size > 0);
    std::vector<std::uint8_t> out(n);
    INFO(n << " bytes, " << size << " compressed");
    CHECK(io::lzf_decompress(reinterpret_cast<const std::uint8_t*>(packed.data()), size, out.data(), n) == n);
    CHECK(std::memcmp(out.data(), raw.data(), n) == 0);
    // one byte too little room, and a truncated stream: refused, nothing written past the buffer
    if (n > 1) {
      std::vector<std::uint8_t> small(n - 1);
      CHECK(io::lzf_decompress(reinterpret_cast<const std::uint8_t*>(packed.data()), size, small.data(), n - 1) == 0);
    }
  }
  // a back reference before the start of the output
  const std::uint8_t bad[] = {0x20, 0x05};  // length 3, offset 6, with nothing written yet
  std::uint8_t out[16];
  CHECK(io::lzf_decompress(bad, sizeof bad, out, sizeof out) == 0);
  const std::uint8_t cut[] = {0x05, 'a', 'b'};  // a literal run of 6 with 2 bytes given
  CHECK(io::lzf_decompress(cut, sizeof cut, out, sizeof out) == 0);
}

TEST_CASE("the real PLY mesh loads as PCL loads it: points, normals, colours and faces") {
  const std::string path = test::data_file("open3d/frag_115.ply");
  pcl::PolygonMesh pcl_mesh;
  REQUIRE(pcl::io::loadPLYFile(path, pcl_mesh) == 0);
  Cloud pcl_cloud;
  pcl::fromPCLPointCloud2(pcl_mesh.cloud, pcl_cloud);
  const auto ours = load_cloud(path);
  check_same_points(*ours, pcl_cloud, true, true);
  const PlyMesh mesh = load_ply_mesh(path);
  check_same_points(*mesh.vertices, *ours, true, true);
  REQUIRE(mesh.faces.size() == pcl_mesh.polygons.size());
  CHECK(mesh.faces.size() == 127229);  // the header's face count
  for (size_t i = 0; i < mesh.faces.size(); ++i) {
    REQUIRE(mesh.faces[i].size() == pcl_mesh.polygons[i].vertices.size());
    for (size_t k = 0; k < mesh.faces[i].size(); ++k)
      REQUIRE(mesh.faces[i][k] == static_cast<int>(pcl_mesh.polygons[i].vertices[k]));
  }
}

TEST_CASE("big-endian PLY with double coordinates, alpha and a face before the vertices") {
  const std::string dir = test::temp_dir("io_ply_be");
  std::string s =
      "ply\nformat binary_big_endian 1.0\nelement face 2\nproperty list uchar int vertex_indices\n"
      "property float quality\nelement vertex 3\nproperty double x\nproperty double y\nproperty double z\n"
      "property uchar red\nproperty uchar green\nproperty uchar blue\nproperty uchar alpha\n"
      "property float nx\nproperty float ny\nproperty float nz\nend_header\n";
  put<std::uint8_t>(s, 3, true);
  for (int v : {0, 1, 2}) put<std::int32_t>(s, v, true);
  put<float>(s, 0.5f, true);
  put<std::uint8_t>(s, 4, true);
  for (int v : {2, 1, 0, 1}) put<std::int32_t>(s, v, true);
  put<float>(s, 0.25f, true);
  const double xyz[3][3] = {{1.25, -2.5, 3.0}, {0.1, 0.2, 0.3}, {-7.0, 8.0, 1e-3}};
  for (int i = 0; i < 3; ++i) {
    for (double c : xyz[i]) put<double>(s, c, true);
    for (std::uint8_t c : {std::uint8_t(10 * i), std::uint8_t(20 + i), std::uint8_t(200), std::uint8_t(128)})
      put<std::uint8_t>(s, c, true);
    for (float n : {0.f, 0.6f, 0.8f}) put<float>(s, n, true);
  }
  test::write_file(dir + "/be.ply", s);
  const PlyMesh mesh = load_ply_mesh(dir + "/be.ply");
  const Cloud& c = *mesh.vertices;
  REQUIRE(c.size() == 3);
  for (int i = 0; i < 3; ++i) {
    CHECK(c[i].x == static_cast<float>(xyz[i][0]));
    CHECK(c[i].y == static_cast<float>(xyz[i][1]));
    CHECK(c[i].z == static_cast<float>(xyz[i][2]));
    CHECK(int{c[i].r} == 10 * i);
    CHECK(int{c[i].g} == 20 + i);
    CHECK(int{c[i].b} == 200);
    CHECK(int{c[i].a} == 128);
    CHECK(c[i].normal_y == 0.6f);
    CHECK(c[i].normal_z == 0.8f);
  }
  REQUIRE(mesh.faces.size() == 2);
  CHECK(mesh.faces[0] == std::vector<int>{0, 1, 2});
  CHECK(mesh.faces[1] == std::vector<int>{2, 1, 0, 1});
  // a face past the vertices is refused
  std::string bad = s;
  bad[bad.find("end_header\n") + 11 + 1 + 3] = 9;  // the first face's first index, big-endian low byte
  test::write_file(dir + "/bad.ply", bad);
  try {
    load_ply_mesh(dir + "/bad.ply");
    FAIL("no error");
  } catch (const InputError& e) {
    CHECK_THAT(e.what(), Contains("bad.ply") && Contains("refers to vertex 9 of 3"));
  }
}

TEST_CASE("ASCII PLY and ASCII PCD with packed colour load as PCL loads them") {
  const std::string dir = test::temp_dir("io_ascii");
  test::write_file(dir + "/a.ply",
                   "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\n"
                   "property uchar red\nproperty uchar green\nproperty uchar blue\nelement face 1\n"
                   "property list uchar int vertex_indices\nend_header\n0.5 1.5 -2.25 255 0 17\n1e-3 2 3 1 2 3\n"
                   "3 0 1 1\n");
  Cloud pcl_ply;
  REQUIRE(pcl::io::loadPLYFile(dir + "/a.ply", pcl_ply) == 0);
  check_same_points(*load_cloud(dir + "/a.ply"), pcl_ply, false, true);
  CHECK(load_ply_mesh(dir + "/a.ply").faces == std::vector<std::vector<int>>{{0, 1, 1}});
  // rgb as TYPE F (PCL's way: the bits of the packed integer) and as TYPE U
  for (const char* type : {"F", "U"}) {
    INFO("rgb TYPE " << type);
    const std::uint32_t packed = 0x00ff1102u;
    float as_float;
    std::memcpy(&as_float, &packed, 4);
    std::ostringstream rgb;
    rgb.precision(9);
    if (std::string(type) == "F") rgb << as_float; else rgb << packed;
    test::write_file(dir + "/a.pcd", std::string("VERSION 0.7\nFIELDS x y z rgb\nSIZE 4 4 4 4\nTYPE F F F ") + type +
                                         "\nCOUNT 1 1 1 1\nWIDTH 2\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 2\n"
                                         "DATA ascii\n0.1 0.2 0.3 " + rgb.str() + "\nnan nan nan " + rgb.str() + "\n");
    Cloud pcl_pcd;
    REQUIRE(pcl::io::loadPCDFile(dir + "/a.pcd", pcl_pcd) == 0);
    const auto ours = load_cloud(dir + "/a.pcd");
    check_same_points(*ours, pcl_pcd, false, true);
    CHECK(int{(*ours)[0].r} == 0xff);
    CHECK(int{(*ours)[0].b} == 0x02);
  }
}

TEST_CASE("clouds reglab writes read back bit for bit, by reglab and by PCL") {
  const std::string dir = test::temp_dir("io_write");
  Cloud c(4, 3);  // organised, with NaN points, normals and colour
  for (size_t i = 0; i < c.size(); ++i) {
    auto& p = c[i];
    p.x = 0.1f * static_cast<float>(i);
    p.y = i % 5 == 0 ? std::numeric_limits<float>::quiet_NaN() : -0.3f;
    p.z = 1.0f + 1e-7f * static_cast<float>(i);
    p.normal_x = 0, p.normal_y = 0.6f, p.normal_z = 0.8f, p.curvature = 0.01f * static_cast<float>(i);
    p.r = static_cast<std::uint8_t>(20 * i), p.g = 7, p.b = static_cast<std::uint8_t>(255 - i), p.a = 255;
  }
  c.sensor_origin_ = Eigen::Vector4f(1, 2, 3, 0);
  for (const char* ext : {".pcd", ".ply"}) {
    INFO(ext);
    const std::string path = dir + "/c" + ext;
    save_cloud(path, c);
    const auto back = load_cloud(path);
    check_same_points(*back, c, true, true);
    Cloud by_pcl;
    REQUIRE((std::string(ext) == ".pcd" ? pcl::io::loadPCDFile(path, by_pcl) : pcl::io::loadPLYFile(path, by_pcl)) == 0);
    check_same_points(by_pcl, c, true, true);
    for (size_t i = 0; i < c.size(); ++i) CHECK(same(back->at(i).curvature, c[i].curvature));
  }
  const auto pcd = load_cloud(dir + "/c.pcd");
  CHECK(pcd->width == 4);
  CHECK(pcd->height == 3);
  CHECK(pcd->sensor_origin_.head<3>() == Eigen::Vector3f(1, 2, 3));
  // a cloud without normals is written without them and reads back with NaN normals
  Cloud plain;
  plain.push_back(c[1]);
  plain[0].normal_x = plain[0].normal_y = plain[0].normal_z = std::numeric_limits<float>::quiet_NaN();
  save_cloud(dir + "/plain.ply", plain);
  CHECK(std::isnan(load_cloud(dir + "/plain.ply")->at(0).normal_x));
}
