// load_cloud / save_cloud (reglab/cloud_io.hpp): the table from extension to
// format, the checks every format shares, and the conversion of a reader's PCL
// blob to Cloud. Each format's reader and writer is its own file (pcd.cpp, ply.cpp).
#include "reglab/cloud_io.hpp"

#include <pcl/PCLPointCloud2.h>
#include <pcl/conversions.h>

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <limits>
#include <utility>

#include "reglab/cloud.hpp"
#include "reglab/errors.hpp"
#include "formats.hpp"

namespace fs = std::filesystem;

namespace reglab {

namespace {

using namespace io;

// What a reader gives: the points as a PCL blob, the sensor pose when the format
// stores one (PCD's VIEWPOINT), and with `faces` a mesh's faces (PLY).
struct ReadCloud {
  pcl::PCLPointCloud2 blob;
  Eigen::Vector4f origin = Eigen::Vector4f::Zero();
  Eigen::Quaternionf orientation = Eigen::Quaternionf::Identity();
};

ReadCloud read_pcd_file(const std::string& path, std::vector<std::vector<int>>* /*faces: PCD has none*/) {
  PcdCloud pcd = read_pcd(path);
  return {std::move(pcd.blob), pcd.origin, pcd.orientation};
}

ReadCloud read_ply_file(const std::string& path, std::vector<std::vector<int>>* faces) {
  return {read_ply(path, faces), Eigen::Vector4f::Zero(), Eigen::Quaternionf::Identity()};
}

// The one table from extension to format: a new format is a row here and a file
// in io/ with its reader and writer.
struct CloudFormat {
  const char* extension;
  ReadCloud (*read)(const std::string& path, std::vector<std::vector<int>>* faces);
  void (*write)(const std::string& path, const Cloud& cloud);
};
constexpr CloudFormat kFormats[] = {
    {".pcd", read_pcd_file, write_pcd},
    {".ply", read_ply_file, write_ply},
};

std::string lower_extension(const std::string& path) {
  std::string ext = fs::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  return ext;
}

const CloudFormat* format_of(const std::string& ext) {
  for (const auto& f : kFormats)
    if (ext == f.extension) return &f;
  return nullptr;
}

// "a .pcd or .ply file", from the table
std::string known_formats() {
  std::string s;
  const size_t n = std::size(kFormats);
  for (size_t i = 0; i < n; ++i) s += (i == 0 ? "" : i + 1 == n ? " or " : ", ") + std::string(kFormats[i].extension);
  return "a " + s + " file";
}

// fromPCLPointCloud2 copies a field only when its type is PointT's (float): a
// double or integer x stays 0. Convert those fields ourselves.
void convert_non_float_fields(const pcl::PCLPointCloud2& blob, Cloud& cloud, const Location& where) {
  const std::pair<const char*, float Point::*> targets[] = {
      {"x", &Point::x},           {"y", &Point::y},           {"z", &Point::z},
      {"normal_x", &Point::normal_x}, {"normal_y", &Point::normal_y}, {"normal_z", &Point::normal_z},
      {"curvature", &Point::curvature}};
  const size_t n = static_cast<size_t>(blob.width) * blob.height;
  for (const auto& target : targets) {
    // not a structured binding: C++17 lambdas cannot capture those (clang)
    const std::string name = target.first;
    float Point::*const member = target.second;
    const auto f = std::find_if(blob.fields.begin(), blob.fields.end(),
                                [&](const pcl::PCLPointField& pf) { return pf.name == name; });
    if (f == blob.fields.end() || f->datatype == pcl::PCLPointField::FLOAT32) continue;
    const size_t size = field_size(f->datatype);
    if (size == 0 || f->offset + size > blob.point_step || cloud.size() != n)
      throw InputError("field '" + name + "' has a type reglab cannot read (PCL type " +
                           std::to_string(f->datatype) + ")",
                       "write coordinates as float, double or integer fields", where);
    for (size_t i = 0; i < n; ++i) {
      const double v = field_value(blob.data.data() + i * blob.point_step + f->offset, f->datatype);
      cloud[i].*member = static_cast<float>(v);
    }
  }
}

// load_cloud, and with `faces` the faces of a PLY mesh
Cloud::Ptr read_cloud_file(const std::string& path, std::vector<std::vector<int>>* faces) {
  const Location where{path};
  std::error_code ec;
  if (!fs::exists(path, ec))
    throw InputError("no such file", "check the path (relative paths start at the current directory)", where);
  if (fs::is_directory(path, ec))
    throw InputError("is a directory, not a cloud file", "give " + known_formats() + " inside it", where);
  const std::string ext = lower_extension(path);
  const CloudFormat* format = format_of(ext);
  if (!format) throw InputError("unknown cloud format '" + ext + "'", "give " + known_formats(), where);
  if (!fs::is_regular_file(path, ec)) throw InputError("is not a regular file", "give " + known_formats(), where);
  if (fs::file_size(path, ec) == 0)
    throw InputError("the file is empty", "give a non-empty " + known_formats().substr(2), where);

  ReadCloud read = format->read(path, faces);
  const pcl::PCLPointCloud2& blob = read.blob;
  if (!has_field(blob, "x") || !has_field(blob, "y") || !has_field(blob, "z"))
    throw InputError("the file has no x, y, z fields", "give a point cloud with x y z coordinates", where);
  const size_t expected = static_cast<size_t>(blob.width) * blob.height * blob.point_step;
  if (blob.data.size() < expected)
    throw InputError("the file is truncated (" + std::to_string(blob.data.size()) + " of " +
                         std::to_string(expected) + " bytes of point data)",
                     "re-export or re-copy the file", where);
  if (blob.width * static_cast<size_t>(blob.height) == 0)
    throw InputError("the cloud has no points", "give a non-empty cloud", where);

  auto cloud = std::make_shared<Cloud>();
  pcl::fromPCLPointCloud2(blob, *cloud);
  convert_non_float_fields(blob, *cloud, where);
  const bool normals = has_field(blob, "normal_x");
  const bool colour = has_field(blob, "rgb") || has_field(blob, "rgba") || has_field(blob, "red");
  if (!normals || !colour)
    for (auto& p : *cloud) {
      if (!normals) p.normal_x = p.normal_y = p.normal_z = p.curvature = std::numeric_limits<float>::quiet_NaN();
      if (!colour) p.r = p.g = p.b = 0, p.a = 255;
    }
  cloud->sensor_origin_ = read.origin;
  cloud->sensor_orientation_ = read.orientation;
  if (cloud->empty()) throw InputError("the cloud has no points", "give a non-empty cloud", where);
  if (count_finite(*cloud) == 0)
    throw InputError("the cloud has no finite point (all NaN or infinite)", "give a cloud with valid points", where);
  return cloud;
}

}  // namespace

Cloud::Ptr load_cloud(const std::string& path) { return read_cloud_file(path, nullptr); }

Frame load_frame(const std::string& path) {
  Frame f;
  f.id = fs::path(path).stem().string();
  f.cloud = load_cloud(path);
  return f;
}

PlyMesh load_ply_mesh(const std::string& path) {
  if (lower_extension(path) != ".ply") throw InputError("not a PLY file", "give a .ply mesh", {path});
  PlyMesh mesh;
  mesh.vertices = read_cloud_file(path, &mesh.faces);
  const auto n = static_cast<long long>(mesh.vertices->size());
  for (const auto& f : mesh.faces)
    for (const int v : f)
      if (v < 0 || v >= n)
        throw InputError("a face refers to vertex " + std::to_string(v) + " of " + std::to_string(n),
                         "fix or re-export the mesh", {path});
  return mesh;
}

void save_cloud(const std::string& path, const Cloud& cloud) {
  const std::string ext = lower_extension(path);
  const CloudFormat* format = format_of(ext);
  if (!format) throw InputError("cannot write '" + ext + "' clouds", "use " + known_formats() + " name", {path});
  write_atomically(path, ext, [&](const std::string& tmp) { format->write(tmp, cloud); });
}

}  // namespace reglab
