#include "reglab/cloud.hpp"

#include <fcntl.h>
#include <pcl/PCLPointCloud2.h>
#include <pcl/common/io.h>
#include <pcl/conversions.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <array>
#include <atomic>
#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <map>
#include <mutex>
#include <sstream>

#include "reglab/errors.hpp"
#include "reglab/nearest.hpp"
#include "reglab/input_output.hpp"
#include "io/formats.hpp"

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
  std::vector<size_t> finite;  // the samples are taken over the finite points, in order
  finite.reserve(cloud.size());
  for (size_t i = 0; i < cloud.size(); ++i)
    if (is_finite(cloud[i])) finite.push_back(i);
  if (finite.size() < 2) return 0;
  const size_t n = finite.size(), samples = std::min<size_t>(n, 5000);
  const double stride = static_cast<double>(n) / samples;
  std::vector<Eigen::Vector3f> queries(samples);
  for (size_t s = 0; s < samples; ++s) queries[s] = cloud[finite[static_cast<size_t>(s * stride)]].getVector3fMap();
  // One batched search: a pcl::KdTreeFLANN query per sample opened a FLANN OpenMP
  // region each (a tenth of the preprocessing). The same exact 2 nearest, summed
  // in the same order, so the same value.
  const NearestNeighbours index(cloud);  // indexes the finite points
  std::vector<std::vector<float>> d2;
  const auto nn = index.neighbours(queries, 0.0, 2, 0, &d2);
  double sum = 0;
  size_t count = 0;
  for (size_t s = 0; s < samples; ++s)
    if (nn[s].size() == 2 && d2[s][1] > 0) {
      sum += std::sqrt(d2[s][1]);
      ++count;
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
// The readers and writers of each format are in io/ (pcd.cpp, ply.cpp); here the
// table from extension to reader, the conversion to Cloud and the atomic writes.

namespace {

using namespace io;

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

}  // namespace

namespace {

// load_cloud, and with `faces` the faces of a PLY mesh
Cloud::Ptr read_cloud_file(const std::string& path, std::vector<std::vector<int>>* faces) {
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
  if (!fs::is_regular_file(path, ec))
    throw InputError("is not a regular file", "give a .pcd or .ply file", where);
  if (fs::file_size(path, ec) == 0) throw InputError("the file is empty", "give a non-empty .pcd or .ply file", where);

  // the table from extension to reader
  pcl::PCLPointCloud2 blob;
  Eigen::Vector4f origin = Eigen::Vector4f::Zero();
  Eigen::Quaternionf orientation = Eigen::Quaternionf::Identity();
  if (ext == ".pcd") {
    PcdCloud pcd = read_pcd(path);
    blob = std::move(pcd.blob);
    origin = pcd.origin;
    orientation = pcd.orientation;
  } else {
    blob = read_ply(path, faces);
  }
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

}  // namespace

Cloud::Ptr load_cloud(const std::string& path) { return read_cloud_file(path, nullptr); }

PlyMesh load_ply_mesh(const std::string& path) {
  std::string ext = fs::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
  if (ext != ".ply") throw InputError("not a PLY file", "give a .ply mesh", {path});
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

namespace {

// A fresh, exclusively created file beside `path` (same folder, so rename is
// atomic), ending in `ext` so writers that pick a format by extension agree.
std::string create_temp_beside(const fs::path& path, const std::string& ext) {
  static std::atomic<unsigned> counter{0};
  const fs::path dir = path.has_parent_path() ? path.parent_path() : fs::path(".");
  for (int attempt = 0; attempt < 100; ++attempt) {
    const fs::path tmp = dir / ("." + path.filename().string() + ".tmp-" + std::to_string(::getpid()) + "-" +
                                std::to_string(counter++) + ext);
    const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0644);
    if (fd >= 0) {
      ::close(fd);
      return tmp.string();
    }
    if (errno != EEXIST)
      throw RuntimeError("could not create a file in " + dir.string() + ": " + std::strerror(errno));
  }
  throw RuntimeError("could not create a temporary file in " + dir.string());
}

void fsync_path(const std::string& path, bool directory) {
  const int fd = ::open(path.c_str(), (directory ? O_RDONLY | O_DIRECTORY : O_RDONLY) | O_CLOEXEC);
  if (fd < 0) return;
  const int rc = ::fsync(fd);
  ::close(fd);
  if (rc != 0 && !directory) throw RuntimeError("could not flush " + path + ": " + std::strerror(errno));
}

// Moves the finished temporary file over `path`. rename() replaces a symbolic
// link named `path` instead of writing through it, and a reader sees either
// the old file or the complete new one, never a truncated one.
void commit_temp(const std::string& tmp, const fs::path& path) {
  fsync_path(tmp, false);
  std::error_code ec;
  if (fs::is_directory(fs::symlink_status(path, ec))) {
    fs::remove(tmp, ec);
    throw InputError("is a directory, cannot write a file there", "remove or rename that directory",
                     {path.string()});
  }
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    const std::string why = std::strerror(errno);
    fs::remove(tmp, ec);
    throw RuntimeError("could not write " + path.string() + ": " + why);
  }
  fsync_path(path.has_parent_path() ? path.parent_path().string() : ".", true);
}

}  // namespace

void save_cloud(const std::string& path, const Cloud& cloud) {
  std::string ext = fs::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
  if (ext != ".ply" && ext != ".pcd")
    throw InputError("cannot write '" + ext + "' clouds", "use a .ply or .pcd file name", {path});
  const std::string tmp = create_temp_beside(path, ext);
  try {
    if (ext == ".ply")
      io::write_ply(tmp, cloud);
    else
      io::write_pcd(tmp, cloud);
  } catch (const std::exception& e) {
    std::error_code ec;
    fs::remove(tmp, ec);
    throw RuntimeError("could not write " + path + ": " + e.what());
  }
  commit_temp(tmp, path);
}

void write_file_atomic(const std::string& path, const std::string& text) {
  const std::string tmp = create_temp_beside(path, ".tmp");
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    out << text;
    out.flush();
    if (!out) {
      std::error_code ec;
      fs::remove(tmp, ec);
      throw RuntimeError("could not write " + path + " (disk full?)");
    }
  }
  commit_temp(tmp, path);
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
  if (!in) throw InputError("cannot be opened", "check its permissions", {path});
  // 16 numbers and comments: a file over the text limit is not a transform
  if (fs::file_size(path, ec) > input_limits().max_text_bytes)
    throw InputError("is " + io::with_commas(fs::file_size(path, ec)) + " bytes, not a 4x4 matrix file",
                     "give a text file with a 4x4 matrix (raise REGLAB_MAX_TEXT_BYTES if it really is one)", {path});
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
