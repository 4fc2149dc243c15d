// load_cloud / save_cloud (reglab/cloud_io.hpp): the table from extension to
// format, the checks every format shares, and the conversion of a reader's PCL
// blob to Cloud. Each format's reader and writer is its own file (pcd.cpp, ply.cpp).
#include "reglab/cloud_io.hpp"

#include <pcl/PCLPointCloud2.h>
#include <pcl/conversions.h>

#include <algorithm>
#include <cctype>
#include <cstring>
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

// What a reader gives beside the points: the sensor pose when the format stores
// one (PCD's VIEWPOINT). With `faces`, a mesh's faces (PLY).
struct ReadCloud {
  Eigen::Vector4f origin = Eigen::Vector4f::Zero();
  Eigen::Quaternionf orientation = Eigen::Quaternionf::Identity();
};

ReadCloud read_pcd_file(const std::string& path, PointRows& out, std::vector<std::vector<int>>* /*faces: none*/) {
  const PcdViewpoint v = read_pcd(path, out);
  return {v.origin, v.orientation};
}

ReadCloud read_ply_file(const std::string& path, PointRows& out, std::vector<std::vector<int>>* faces) {
  const pcl::PCLPointCloud2 blob = read_ply(path, faces);
  const size_t n = static_cast<size_t>(blob.width) * blob.height;
  out.begin(blob);
  if (blob.data.size() < n * blob.point_step)
    throw InputError("the file is truncated (" + std::to_string(blob.data.size()) + " of " +
                         std::to_string(n * blob.point_step) + " bytes of point data)",
                     "re-export or re-copy the file", {path});
  out.rows(blob.data.data(), n);
  return {};
}

// The one table from extension to format: a new format is a row here and a file
// in io/ with its reader and writer.
struct CloudFormat {
  const char* extension;
  ReadCloud (*read)(const std::string& path, PointRows& out, std::vector<std::vector<int>>* faces);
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

// A reader's rows as Points, appended as they come, each point written once:
// the bytes PCL's fromPCLPointCloud2 copies (its field mapping,
// pcl::createMapping), the fields it leaves at 0 because they are not float
// (a double or integer x) converted, and a cloud without normals given NaN
// normals and curvature, one without colour black and opaque. Converting a
// whole-file blob afterwards took a zeroed blob, a zeroed cloud, PCL's copy and
// a pass for the defaults. Read in a fresh process (the page faults included),
// median of 10: learn17.pcd (binary_compressed) 34 -> 29 ms, a capture 25 -> 22
// ms, a room view (binary) 17 -> 12 ms.
class CloudRows : public PointRows {
 public:
  CloudRows(Cloud& cloud, Location where) : cloud_(cloud), where_(std::move(where)) {}

  void begin(const pcl::PCLPointCloud2& layout) override {
    if (!has_field(layout, "x") || !has_field(layout, "y") || !has_field(layout, "z"))
      throw InputError("the file has no x, y, z fields", "give a point cloud with x y z coordinates", where_);
    n_ = static_cast<size_t>(layout.width) * layout.height;
    if (n_ == 0) throw InputError("the cloud has no points", "give a non-empty cloud", where_);
    pcl::createMapping<Point>(layout.fields, mapping_);
    converted_.clear();
    const std::pair<const char*, float Point::*> targets[] = {
        {"x", &Point::x},           {"y", &Point::y},           {"z", &Point::z},
        {"normal_x", &Point::normal_x}, {"normal_y", &Point::normal_y}, {"normal_z", &Point::normal_z},
        {"curvature", &Point::curvature}};
    for (const auto& target : targets) {
      // not a structured binding: C++17 lambdas cannot capture those (clang)
      const char* const name = target.first;
      float Point::*const member = target.second;
      const auto f = std::find_if(layout.fields.begin(), layout.fields.end(),
                                  [name](const pcl::PCLPointField& pf) { return pf.name == name; });
      if (f == layout.fields.end() || f->datatype == pcl::PCLPointField::FLOAT32) continue;
      const size_t size = field_size(f->datatype);
      if (size == 0 || f->offset + size > layout.point_step)
        throw InputError("field '" + std::string(name) + "' has a type reglab cannot read (PCL type " +
                             std::to_string(f->datatype) + ")",
                         "write coordinates as float, double or integer fields", where_);
      converted_.push_back({member, f->offset, f->datatype});
    }
    normals_ = has_field(layout, "normal_x");
    colour_ = has_field(layout, "rgb") || has_field(layout, "rgba") || has_field(layout, "red");
    step_ = layout.point_step;
    cloud_.clear();
    cloud_.points.reserve(n_);
    cloud_.width = layout.width;
    cloud_.height = layout.height;
    cloud_.is_dense = layout.is_dense == 1;
  }

  void rows(const std::uint8_t* data, size_t count) override {
    constexpr float nan = std::numeric_limits<float>::quiet_NaN();
    for (size_t i = 0; i < count; ++i, data += step_) {
      Point p;
      auto* bytes = reinterpret_cast<std::uint8_t*>(&p);
      for (const auto& m : mapping_) copy_field(bytes + m.struct_offset, data + m.serialized_offset, m.size);
      for (const auto& c : converted_) p.*c.member = static_cast<float>(field_value(data + c.offset, c.datatype));
      if (!normals_) p.normal_x = p.normal_y = p.normal_z = p.curvature = nan;
      if (!colour_) p.r = p.g = p.b = 0, p.a = 255;
      cloud_.points.push_back(p);
    }
  }

  // every row came
  bool complete() const { return cloud_.size() == n_; }

 private:
  struct Converted {
    float Point::*member;
    std::uint32_t offset;
    std::uint8_t datatype;
  };
  Cloud& cloud_;
  Location where_;
  pcl::MsgFieldMap mapping_;
  std::vector<Converted> converted_;
  size_t n_ = 0, step_ = 0;
  bool normals_ = false, colour_ = false;
};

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

  auto cloud = std::make_shared<Cloud>();
  CloudRows rows(*cloud, where);
  const ReadCloud read = format->read(path, rows, faces);
  if (!rows.complete())
    throw InputError("the file is truncated (" + std::to_string(cloud->size()) + " points of " +
                         std::to_string(static_cast<size_t>(cloud->width) * cloud->height) + ")",
                     "re-export or re-copy the file", where);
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
