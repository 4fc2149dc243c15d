#include "reglab/cloud.hpp"

#include <pcl/PCLPointCloud2.h>
#include <pcl/common/io.h>
#include <pcl/conversions.h>
#include <pcl/io/pcd_io.h>
#include <pcl/io/ply_io.h>
#include <pcl/kdtree/kdtree_flann.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <array>
#include <cstring>
#include <deque>
#include <map>
#include <mutex>
#include <sstream>

#include "reglab/errors.hpp"

namespace fs = std::filesystem;

namespace reglab {

bool is_finite(const Point& p) { return std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z); }

size_t count_finite(const Cloud& cloud) {
  return static_cast<size_t>(std::count_if(cloud.begin(), cloud.end(), [](const Point& p) { return is_finite(p); }));
}

bool has_normals(const Cloud& cloud) {
  return std::any_of(cloud.begin(), cloud.end(), [](const Point& p) {
    return is_finite(p) && std::isfinite(p.normal_x) && std::isfinite(p.normal_y) && std::isfinite(p.normal_z) &&
           (p.normal_x != 0 || p.normal_y != 0 || p.normal_z != 0);
  });
}

bool has_colour(const Cloud& cloud) {
  return std::any_of(cloud.begin(), cloud.end(), [](const Point& p) { return p.r != 0 || p.g != 0 || p.b != 0; });
}

Cloud::Ptr remove_non_finite(const Cloud& cloud) {
  auto out = std::make_shared<Cloud>();
  out->reserve(cloud.size());
  for (const auto& p : cloud)
    if (is_finite(p)) out->push_back(p);
  out->width = static_cast<uint32_t>(out->size());
  out->height = 1;
  out->is_dense = true;
  out->sensor_origin_ = cloud.sensor_origin_;
  out->sensor_orientation_ = cloud.sensor_orientation_;
  return out;
}

Cloud::Ptr transformed(const Cloud& cloud, const Eigen::Isometry3d& T) {
  auto out = std::make_shared<Cloud>(cloud);
  const Eigen::Matrix3f R = T.linear().cast<float>();
  const Eigen::Vector3f t = T.translation().cast<float>();
  for (auto& p : *out) {
    p.getVector3fMap() = R * p.getVector3fMap() + t;
    p.getNormalVector3fMap() = R * p.getNormalVector3fMap();
  }
  return out;
}

// ---- resolution ------------------------------------------------------------

static double measure_resolution(const Cloud& cloud) {
  auto finite = remove_non_finite(cloud);
  if (finite->size() < 2) return 0;
  pcl::KdTreeFLANN<Point> tree;
  tree.setInputCloud(finite);
  const size_t n = finite->size(), samples = std::min<size_t>(n, 5000);
  const double stride = static_cast<double>(n) / samples;
  std::vector<int> idx(2);
  std::vector<float> d2(2);
  double sum = 0;
  size_t count = 0;
  for (size_t s = 0; s < samples; ++s) {
    const auto i = static_cast<size_t>(s * stride);
    if (tree.nearestKSearch((*finite)[i], 2, idx, d2) == 2 && d2[1] > 0) {
      sum += std::sqrt(d2[1]);
      ++count;
    }
  }
  return count ? sum / count : 0;
}

double cloud_resolution(const Cloud::ConstPtr& cloud) {
  if (!cloud || cloud->empty()) return 0;
  return measure_resolution(*cloud);
}

double pair_resolution(double a, double b) {
  if (a > 0 && b > 0) return 0.5 * (a + b);
  return a > 0 ? a : b > 0 ? b : 0;
}

double cloud_resolution(const Frame& frame) {
  return frame.resolution > 0 ? frame.resolution : cloud_resolution(frame.cloud);
}

// ---- I/O -------------------------------------------------------------------

static bool has_field(const pcl::PCLPointCloud2& c, const std::string& name) {
  return std::any_of(c.fields.begin(), c.fields.end(), [&](const pcl::PCLPointField& f) { return f.name == name; });
}

// PCL's readers trust their headers and can crash on garbage or truncated
// files; check the header and the data size ourselves before handing over.
static void check_pcd_header(const std::string& path) {
  const Location where{path};
  const std::string fix = "check that the file is a complete PCD file (re-export or re-copy it)";
  std::ifstream in(path, std::ios::binary);
  std::string line;
  std::vector<std::string> fields, sizes, types, counts;
  long long width = -1, height = 1, points = -1;
  std::string data;
  size_t header_bytes = 0;
  int line_no = 0;
  while (data.empty() && std::getline(in, line)) {
    ++line_no;
    header_bytes += line.size() + 1;
    if (line.size() > 4096 || line.find('\0') != std::string::npos)
      throw InputError("not a PCD file (binary data where the header should be)", fix, {path, line_no, 0});
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ls(line);
    std::string key;
    ls >> key;
    std::vector<std::string> values;
    for (std::string v; ls >> v;) values.push_back(v);
    auto number = [&](long long& out) {
      char* end = nullptr;
      if (values.size() != 1) throw InputError("malformed PCD header line '" + line + "'", fix, {path, line_no, 0});
      out = std::strtoll(values[0].c_str(), &end, 10);
      if (*end != '\0' || out < 0) throw InputError("malformed PCD header line '" + line + "'", fix, {path, line_no, 0});
    };
    if (key == "VERSION" || key == "VIEWPOINT") continue;
    if (key == "FIELDS") fields = values;
    else if (key == "SIZE") sizes = values;
    else if (key == "TYPE") types = values;
    else if (key == "COUNT") counts = values;
    else if (key == "WIDTH") number(width);
    else if (key == "HEIGHT") number(height);
    else if (key == "POINTS") number(points);
    else if (key == "DATA") data = values.empty() ? "?" : values[0];
    else throw InputError("not a PCD file (unexpected header line '" + line.substr(0, 60) + "')", fix, {path, line_no, 0});
  }
  if (data.empty()) throw InputError("not a PCD file (no DATA line in the header)", fix, where);
  if (fields.empty() || sizes.size() != fields.size() || types.size() != fields.size() ||
      (!counts.empty() && counts.size() != fields.size()))
    throw InputError("malformed PCD header (FIELDS, SIZE, TYPE and COUNT disagree)", fix, where);
  if (width < 0) throw InputError("malformed PCD header (no WIDTH)", fix, where);
  if (points < 0) points = width * height;
  if (points != width * height)
    throw InputError("malformed PCD header (POINTS " + std::to_string(points) + " is not WIDTH x HEIGHT)", fix, where);
  if (points == 0) throw InputError("the cloud has no points", "give a non-empty cloud", where);
  if (data != "ascii" && data != "binary" && data != "binary_compressed")
    throw InputError("unknown PCD DATA type '" + data + "'", fix, where);
  long long step = 0;
  for (size_t i = 0; i < fields.size(); ++i) {
    const long long size = std::strtoll(sizes[i].c_str(), nullptr, 10);
    const long long count = counts.empty() ? 1 : std::strtoll(counts[i].c_str(), nullptr, 10);
    if (size <= 0 || size > 8 || count <= 0) throw InputError("malformed PCD header (bad SIZE or COUNT)", fix, where);
    step += size * count;
  }
  std::error_code ec;
  const auto file_size = static_cast<long long>(fs::file_size(path, ec));
  const long long available = file_size - static_cast<long long>(header_bytes);
  if (data == "binary" && available < points * step)
    throw InputError("the file is truncated (" + std::to_string(std::max(0LL, available)) + " of " +
                         std::to_string(points * step) + " bytes of point data)",
                     fix, where);
  if (data == "binary_compressed" && available < 8)
    throw InputError("the file is truncated (no compressed data)", fix, where);
}

static void check_ply_header(const std::string& path) {
  const Location where{path};
  const std::string fix = "check that the file is a complete PLY file (re-export or re-copy it)";
  std::ifstream in(path, std::ios::binary);
  std::string line;
  if (!std::getline(in, line) || line.rfind("ply", 0) != 0)
    throw InputError("not a PLY file (it does not start with 'ply')", fix, {path, 1, 1});
  bool vertex = false, end = false, binary = false;
  long long vertices = 0, vertex_bytes = 0;
  bool in_vertex = false, has_list_in_vertex = false;
  int line_no = 1;
  size_t header_bytes = line.size() + 1;
  while (!end && std::getline(in, line)) {
    ++line_no;
    header_bytes += line.size() + 1;
    if (line.size() > 4096) throw InputError("not a PLY file (header line too long)", fix, {path, line_no, 0});
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::istringstream ls(line);
    std::string key;
    ls >> key;
    if (key == "format") {
      std::string f;
      ls >> f;
      binary = f != "ascii";
    } else if (key == "element") {
      std::string name;
      long long n = -1;
      ls >> name >> n;
      in_vertex = name == "vertex";
      if (in_vertex) vertex = true, vertices = n;
      if (n < 0) throw InputError("malformed PLY element line '" + line + "'", fix, {path, line_no, 0});
    } else if (key == "property" && in_vertex) {
      std::string type;
      ls >> type;
      static const std::map<std::string, int> sizes = {
          {"char", 1},  {"uchar", 1},  {"int8", 1},   {"uint8", 1},   {"short", 2},   {"ushort", 2},
          {"int16", 2}, {"uint16", 2}, {"int", 4},    {"uint", 4},    {"int32", 4},   {"uint32", 4},
          {"float", 4}, {"float32", 4}, {"double", 8}, {"float64", 8}};
      if (type == "list") has_list_in_vertex = true;
      else if (auto it = sizes.find(type); it != sizes.end()) vertex_bytes += it->second;
      else throw InputError("unknown PLY property type '" + type + "'", fix, {path, line_no, 0});
    } else if (key == "end_header") {
      end = true;
    }
  }
  if (!end) throw InputError("not a PLY file (no end_header)", fix, where);
  if (!vertex || vertices == 0) throw InputError("the PLY file has no vertices", "give a non-empty cloud", where);
  std::error_code ec;
  const auto available = static_cast<long long>(fs::file_size(path, ec)) - static_cast<long long>(header_bytes);
  if (binary && !has_list_in_vertex && available < vertices * vertex_bytes)
    throw InputError("the file is truncated (" + std::to_string(std::max(0LL, available)) + " of " +
                         std::to_string(vertices * vertex_bytes) + " bytes of vertex data)",
                     fix, where);
}

Cloud::Ptr load_cloud(const std::string& path) {
  const Location where{path};
  std::error_code ec;
  if (!fs::exists(path, ec))
    throw InputError("no such file", "check the path (relative paths start at the current directory)", where);
  if (fs::is_directory(path, ec))
    throw InputError("is a directory, not a cloud file", "give a .pcd or .ply file inside it", where);
  std::string ext = fs::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
  if (ext != ".pcd" && ext != ".ply")
    throw InputError("unknown cloud format '" + ext + "'", "give a .pcd or .ply file", where);
  if (fs::file_size(path, ec) == 0) throw InputError("the file is empty", "give a non-empty .pcd or .ply file", where);

  if (ext == ".pcd")
    check_pcd_header(path);
  else
    check_ply_header(path);

  pcl::PCLPointCloud2 blob;
  Eigen::Vector4f origin = Eigen::Vector4f::Zero();
  Eigen::Quaternionf orientation = Eigen::Quaternionf::Identity();
  int rc = -1;
  try {
    if (ext == ".pcd") {
      pcl::PCDReader reader;
      int version = 0;
      rc = reader.read(path, blob, origin, orientation, version);
    } else {
      pcl::PLYReader reader;
      int version = 0;
      rc = reader.read(path, blob, origin, orientation, version);
    }
  } catch (const std::exception& e) {
    throw InputError(std::string("cannot read the cloud (") + e.what() + ")",
                     "check that the file is a complete " + ext.substr(1) + " file", where);
  }
  if (rc < 0)
    throw InputError("cannot read the cloud (truncated or not a " + ext.substr(1) + " file)",
                     "re-export the file, or check it is a complete point cloud", where);
  if (!has_field(blob, "x") || !has_field(blob, "y") || !has_field(blob, "z"))
    throw InputError("the file has no x, y, z fields", "give a point cloud with x y z coordinates", where);
  const size_t expected = static_cast<size_t>(blob.width) * blob.height * blob.point_step;
  if (blob.data.size() < expected)
    throw InputError("the file is truncated (" + std::to_string(blob.data.size()) + " of " +
                         std::to_string(expected) + " bytes of point data)",
                     "re-export or re-copy the file", where);

  auto cloud = std::make_shared<Cloud>();
  pcl::fromPCLPointCloud2(blob, *cloud);
  const bool normals = has_field(blob, "normal_x");
  const bool colour = has_field(blob, "rgb") || has_field(blob, "rgba") || has_field(blob, "red");
  for (auto& p : *cloud) {
    if (!normals) p.normal_x = p.normal_y = p.normal_z = p.curvature = std::numeric_limits<float>::quiet_NaN();
    if (!colour) p.r = p.g = p.b = 0, p.a = 255;
  }
  cloud->sensor_origin_ = origin;
  cloud->sensor_orientation_ = orientation;
  if (cloud->empty()) throw InputError("the cloud has no points", "give a non-empty cloud", where);
  if (count_finite(*cloud) == 0)
    throw InputError("the cloud has no finite point (all NaN or infinite)", "give a cloud with valid points", where);
  return cloud;
}

void save_cloud(const std::string& path, const Cloud& cloud) {
  std::string ext = fs::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
  int rc = -1;
  if (ext == ".ply")
    rc = pcl::io::savePLYFileBinary(path, cloud);
  else if (ext == ".pcd")
    rc = pcl::io::savePCDFileBinary(path, cloud);
  else
    throw InputError("cannot write '" + ext + "' clouds", "use a .ply or .pcd file name", {path});
  if (rc < 0) throw RuntimeError("could not write " + path);
}

Frame load_frame(const std::string& path) {
  Frame f;
  f.id = fs::path(path).stem().string();
  f.cloud = load_cloud(path);
  return f;
}

Eigen::Isometry3d to_isometry(const Eigen::Matrix4d& m, const std::string& what) {
  const Eigen::Matrix3d R = m.topLeftCorner<3, 3>();
  const double orth = (R.transpose() * R - Eigen::Matrix3d::Identity()).norm();
  if (!m.allFinite() || orth > 1e-3 || std::abs(R.determinant() - 1.0) > 1e-3 ||
      (m.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).norm() > 1e-9)
    throw InputError("is not a rigid transform (rotation part not orthonormal, or last row not 0 0 0 1)",
                     "give a 4x4 rigid transform, row-major", {what});
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  // re-orthonormalise so small rounding in the file does not propagate
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(R, Eigen::ComputeFullU | Eigen::ComputeFullV);
  T.linear() = svd.matrixU() * svd.matrixV().transpose();
  T.translation() = m.topRightCorner<3, 1>();
  return T;
}

Eigen::Isometry3d load_transform(const std::string& path) {
  std::ifstream in(path);
  std::error_code ec;
  if (!fs::exists(path, ec)) throw InputError("no such file", "give a text file with a 4x4 matrix", {path});
  if (fs::is_directory(path, ec)) throw InputError("is a directory", "give a text file with a 4x4 matrix", {path});
  std::vector<double> v;
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (auto hash = line.find('#'); hash != std::string::npos) line.resize(hash);
    std::replace(line.begin(), line.end(), ',', ' ');
    std::istringstream ls(line);
    std::string tok;
    while (ls >> tok) {
      char* end = nullptr;
      const double d = std::strtod(tok.c_str(), &end);
      if (*end != '\0' || !std::isfinite(d))
        throw InputError("'" + tok + "' is not a number", "write 16 numbers, a 4x4 matrix row by row",
                         {path, line_no, 0});
      v.push_back(d);
    }
  }
  if (v.size() != 16)
    throw InputError("expected 16 numbers (a 4x4 matrix), found " + std::to_string(v.size()),
                     "write the matrix row by row, 4 numbers per line", {path});
  Eigen::Matrix4d m;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m(r, c) = v[r * 4 + c];
  return to_isometry(m, path);
}

}  // namespace reglab
