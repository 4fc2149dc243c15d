#include "reglab/cloud.hpp"

#include <fcntl.h>
#include <pcl/PCLPointCloud2.h>
#include <pcl/common/io.h>
#include <pcl/conversions.h>
#include <pcl/io/lzf.h>
#include <pcl/io/pcd_io.h>
#include <pcl/io/ply_io.h>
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

namespace {

bool has_field(const pcl::PCLPointCloud2& c, const std::string& name) {
  return std::any_of(c.fields.begin(), c.fields.end(), [&](const pcl::PCLPointField& f) { return f.name == name; });
}

std::string with_commas(unsigned long long n) {
  std::string s = std::to_string(n);
  for (int i = static_cast<int>(s.size()) - 3; i > 0; i -= 3) s.insert(static_cast<size_t>(i), ",");
  return s;
}

// Refuses a declared point count or data size over the limits (before anything
// is allocated for it); `what` says where the number came from.
void check_declared_size(unsigned long long points, unsigned long long bytes, const std::string& what,
                         const Location& where) {
  const InputLimits& lim = input_limits();
  if (points > lim.max_points)
    throw InputError(what + " declares " + with_commas(points) + " points, over the limit of " +
                         with_commas(lim.max_points),
                     "check the file is not corrupt; to load a cloud this large, raise REGLAB_MAX_POINTS", where);
  if (bytes > lim.max_cloud_bytes)
    throw InputError(what + " declares " + with_commas(bytes) + " bytes of point data, over the limit of " +
                         with_commas(lim.max_cloud_bytes),
                     "check the file is not corrupt; to load a cloud this large, raise REGLAB_MAX_CLOUD_BYTES", where);
}

// A number in an ASCII PCD row: the whole token must be a number (nan/inf are
// how PCL writes invalid points, so they are numbers here).
bool ascii_number(const char* begin, const char* end) {
  if (begin == end) return false;
  std::string tok(begin, end);
  char* stop = nullptr;
  errno = 0;
  (void)std::strtod(tok.c_str(), &stop);
  return stop == tok.c_str() + tok.size();
}

// One value of any PCL field type as a double.
double field_value(const std::uint8_t* p, std::uint8_t datatype) {
  auto get = [p](auto v) {
    std::memcpy(&v, p, sizeof v);
    return static_cast<double>(v);
  };
  switch (datatype) {
    case pcl::PCLPointField::INT8: return get(std::int8_t{});
    case pcl::PCLPointField::UINT8: return get(std::uint8_t{});
    case pcl::PCLPointField::INT16: return get(std::int16_t{});
    case pcl::PCLPointField::UINT16: return get(std::uint16_t{});
    case pcl::PCLPointField::INT32: return get(std::int32_t{});
    case pcl::PCLPointField::UINT32: return get(std::uint32_t{});
    case pcl::PCLPointField::INT64: return get(std::int64_t{});
    case pcl::PCLPointField::UINT64: return get(std::uint64_t{});
    case pcl::PCLPointField::FLOAT32: return get(float{});
    case pcl::PCLPointField::FLOAT64: return get(double{});
    default: return std::numeric_limits<double>::quiet_NaN();
  }
}

size_t field_size(std::uint8_t datatype) {
  switch (datatype) {
    case pcl::PCLPointField::INT8:
    case pcl::PCLPointField::UINT8: return 1;
    case pcl::PCLPointField::INT16:
    case pcl::PCLPointField::UINT16: return 2;
    case pcl::PCLPointField::INT32:
    case pcl::PCLPointField::UINT32:
    case pcl::PCLPointField::FLOAT32: return 4;
    case pcl::PCLPointField::INT64:
    case pcl::PCLPointField::UINT64:
    case pcl::PCLPointField::FLOAT64: return 8;
    default: return 0;
  }
}

// A PCD header as check_pcd_header read it.
struct PcdHeader {
  std::vector<std::string> fields;
  std::vector<std::uint8_t> datatypes;  // pcl::PCLPointField types
  std::vector<std::uint32_t> counts;
  long long width = -1, height = 1, points = -1;
  long long step = 0;  // bytes per point
  std::string data;    // ascii | binary | binary_compressed
  size_t header_bytes = 0;
  Eigen::Vector4f origin = Eigen::Vector4f::Zero();
  Eigen::Quaternionf orientation = Eigen::Quaternionf::Identity();
};

std::uint8_t pcd_datatype(const std::string& type, long long size) {
  if (type == "F") return size == 4 ? pcl::PCLPointField::FLOAT32 : pcl::PCLPointField::FLOAT64;
  const bool is_signed = type == "I";
  switch (size) {
    case 1: return is_signed ? pcl::PCLPointField::INT8 : pcl::PCLPointField::UINT8;
    case 2: return is_signed ? pcl::PCLPointField::INT16 : pcl::PCLPointField::UINT16;
    case 4: return is_signed ? pcl::PCLPointField::INT32 : pcl::PCLPointField::UINT32;
    default: return is_signed ? pcl::PCLPointField::INT64 : pcl::PCLPointField::UINT64;
  }
}

// PCL's readers trust their headers: they can crash on garbage, read a prefix
// of the data, allocate what a corrupt header declares, and leave fields of a
// type PointT does not have at 0. Check the header, the data size and (ASCII)
// every row ourselves before handing the file over.
PcdHeader check_pcd_header(const std::string& path) {
  const Location where{path};
  const std::string fix = "check that the file is a complete PCD file (re-export or re-copy it)";
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError("cannot be opened", "check its permissions", where);
  std::string line;
  std::vector<std::string> fields, sizes, types, counts;
  int fields_line = 0, type_line = 0;
  long long width = -1, height = 1, points = -1;
  std::string data;
  size_t header_bytes = 0;
  int line_no = 0;
  std::array<double, 7> viewpoint = {0, 0, 0, 1, 0, 0, 0};
  while (data.empty() && std::getline(in, line)) {
    ++line_no;
    header_bytes += line.size() + 1;
    if (line.size() > 4096 || line.find('\0') != std::string::npos)
      throw InputError("not a PCD file (binary data where the header should be)", fix, {path, line_no, 0});
    // PCL skips an empty line but ends its header at a line of only white space
    // ("\r" in CRLF files): it then reads no fields and crashed in PCDReader::read
    // (found by fuzzing). Refuse what PCL would read differently from this check.
    if (!line.empty() && line.find_first_not_of(" \t\r") == std::string::npos)
      throw InputError("malformed PCD header (line " + std::to_string(line_no) +
                           " holds only white space, where PCL stops reading the header)",
                       "remove the blank line from the header", {path, line_no, 0});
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
      errno = 0;
      out = std::strtoll(values[0].c_str(), &end, 10);
      if (*end != '\0' || out < 0 || errno == ERANGE)
        throw InputError("malformed PCD header line '" + line + "'", fix, {path, line_no, 0});
    };
    if (key == "VERSION") continue;
    if (key == "VIEWPOINT") {
      double v[7];
      char* end = nullptr;
      bool ok = values.size() == 7;
      for (size_t i = 0; ok && i < 7; ++i) {
        v[i] = std::strtod(values[i].c_str(), &end);
        ok = *end == '\0' && std::isfinite(v[i]);
      }
      if (!ok)
        throw InputError("malformed PCD header line '" + line.substr(0, 60) + "'",
                         "VIEWPOINT holds 7 numbers: tx ty tz qw qx qy qz", {path, line_no, 0});
      viewpoint = {v[0], v[1], v[2], v[3], v[4], v[5], v[6]};
      continue;
    }
    if (key == "FIELDS") fields = values, fields_line = line_no;
    else if (key == "SIZE") sizes = values;
    else if (key == "TYPE") types = values, type_line = line_no;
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
  // bound the factors before multiplying so the product cannot overflow
  const auto max_points = static_cast<long long>(input_limits().max_points);
  if (width > max_points || height > max_points) check_declared_size(std::max(width, height), 0, "the header", where);
  if (points < 0) points = width * height;
  if (points != width * height)
    throw InputError("malformed PCD header (POINTS " + std::to_string(points) + " is not WIDTH x HEIGHT)", fix, where);
  if (points == 0) throw InputError("the cloud has no points", "give a non-empty cloud", where);
  if (data != "ascii" && data != "binary" && data != "binary_compressed")
    throw InputError("unknown PCD DATA type '" + data + "'", fix, where);
  long long step = 0, values_per_row = 0;
  PcdHeader header;
  for (size_t i = 0; i < fields.size(); ++i) {
    char* end = nullptr;
    const long long size = std::strtoll(sizes[i].c_str(), &end, 10);
    const bool size_ok = *end == '\0';
    const long long count = counts.empty() ? 1 : std::strtoll(counts[i].c_str(), &end, 10);
    if (!size_ok || *end != '\0' || size <= 0 || size > 8 || count <= 0 || count > 1'000'000)
      throw InputError("malformed PCD header (bad SIZE or COUNT of field '" + fields[i] + "')", fix, where);
    const std::string& t = types[i];
    const bool readable = (t == "F" && (size == 4 || size == 8)) ||
                          ((t == "I" || t == "U") && (size == 1 || size == 2 || size == 4 || size == 8));
    if (!readable)
      throw InputError("field '" + fields[i] + "' has TYPE " + t + " SIZE " + std::to_string(size) +
                           ", which is not a PCD number type",
                       "write fields as TYPE F (SIZE 4 or 8) or TYPE I/U (SIZE 1, 2, 4 or 8)", {path, type_line, 0});
    const bool coordinate = fields[i] == "x" || fields[i] == "y" || fields[i] == "z" || fields[i] == "normal_x" ||
                            fields[i] == "normal_y" || fields[i] == "normal_z";
    if (coordinate && count != 1)
      throw InputError("field '" + fields[i] + "' has COUNT " + std::to_string(count) + " (a coordinate needs 1)",
                       "write one value per coordinate field", {path, fields_line, 0});
    step += size * count;
    values_per_row += count;
    header.datatypes.push_back(pcd_datatype(t, size));
    header.counts.push_back(static_cast<std::uint32_t>(count));
  }
  header.fields = fields;
  header.width = width;
  header.height = height;
  header.points = points;
  header.step = step;
  header.data = data;
  header.header_bytes = header_bytes;
  header.origin = Eigen::Vector4f(static_cast<float>(viewpoint[0]), static_cast<float>(viewpoint[1]),
                                  static_cast<float>(viewpoint[2]), 0.f);
  header.orientation = Eigen::Quaternionf(static_cast<float>(viewpoint[3]), static_cast<float>(viewpoint[4]),
                                          static_cast<float>(viewpoint[5]), static_cast<float>(viewpoint[6]));
  for (const char* axis : {"x", "y", "z"})
    if (std::find(fields.begin(), fields.end(), axis) == fields.end())
      throw InputError(std::string("the file has no '") + axis + "' field", "give a point cloud with x y z fields",
                       {path, fields_line, 0});
  if (points > max_points || static_cast<unsigned long long>(points) * static_cast<unsigned long long>(step) >
                                 input_limits().max_cloud_bytes)
    check_declared_size(static_cast<unsigned long long>(points),
                        static_cast<unsigned long long>(points) * static_cast<unsigned long long>(step), "the header",
                        where);
  std::error_code ec;
  const auto file_size = static_cast<long long>(fs::file_size(path, ec));
  const long long available = file_size - static_cast<long long>(header_bytes);
  if (data == "binary" && available < points * step)
    throw InputError("the file is truncated (" + std::to_string(std::max(0LL, available)) + " of " +
                         std::to_string(points * step) + " bytes of point data)",
                     fix, where);
  if (data == "binary_compressed") {
    if (available < 8) throw InputError("the file is truncated (no compressed data)", fix, where);
    std::uint32_t sizes_le[2] = {0, 0};
    in.read(reinterpret_cast<char*>(sizes_le), sizeof sizes_le);
    const unsigned long long compressed = sizes_le[0], uncompressed = sizes_le[1];
    if (uncompressed != static_cast<unsigned long long>(points * step))
      throw InputError("the compressed data declares " + with_commas(uncompressed) + " bytes uncompressed, but " +
                           std::to_string(points) + " points of " + std::to_string(step) + " bytes are " +
                           with_commas(static_cast<unsigned long long>(points * step)),
                       fix, where);
    if (static_cast<long long>(compressed) > available - 8)
      throw InputError("the file is truncated (" + with_commas(static_cast<unsigned long long>(available - 8)) +
                           " of " + with_commas(compressed) + " bytes of compressed data)",
                       fix, where);
    // LZF cannot expand a byte string more than ~100 times (a back reference
    // of at most 264 bytes costs 2-3 bytes); more is a corrupt header
    if (uncompressed > 128 * compressed + 4096)
      throw InputError("the compressed data (" + with_commas(compressed) + " bytes) cannot hold " +
                           with_commas(uncompressed) + " bytes",
                       fix, where);
  }
  if (data == "ascii") {
    // strict rows: PCL turns a non-number into 0 and silently reads a prefix
    long long rows = 0;
    while (std::getline(in, line)) {
      ++line_no;
      if (!line.empty() && line.back() == '\r') line.pop_back();
      const char* p = line.c_str();
      const char* e = p + line.size();
      long long n = 0;
      bool blank = true;
      while (p < e) {
        while (p < e && (*p == ' ' || *p == '\t')) ++p;
        if (p == e) break;
        const char* b = p;
        while (p < e && *p != ' ' && *p != '\t') ++p;
        blank = false;
        if (!ascii_number(b, p))
          throw InputError("'" + std::string(b, static_cast<size_t>(std::min<long>(p - b, 40))) + "' is not a number",
                           "each row of an ASCII PCD holds " + std::to_string(values_per_row) + " numbers",
                           {path, line_no, static_cast<int>(b - line.c_str()) + 1});
        ++n;
      }
      if (blank) continue;
      ++rows;
      if (rows > points)
        throw InputError("more rows than the header's POINTS " + std::to_string(points),
                         "set POINTS, WIDTH and HEIGHT to the number of rows", {path, line_no, 0});
      if (n != values_per_row)
        throw InputError("row has " + std::to_string(n) + " values, the header declares " +
                             std::to_string(values_per_row),
                         "each row of an ASCII PCD holds one value per field (and COUNT values for arrays)",
                         {path, line_no, 0});
    }
    if (rows < points)
      throw InputError("the file has " + std::to_string(rows) + " rows, the header's POINTS says " +
                           std::to_string(points),
                       "set POINTS, WIDTH and HEIGHT to the number of rows, or re-copy the file", where);
  }
  return header;
}

// The point data of a binary or binary_compressed PCD, read by us from the
// header check_pcd_header read. PCL's PCDReader goes on parsing "header" lines
// after DATA, so point data whose first bytes look like a FIELDS/COLUMNS line
// re-defines the layout and crashed it (found by fuzzing); we read the body
// at the offset our header ends, as the format says.
pcl::PCLPointCloud2 read_pcd_body(const std::string& path, const PcdHeader& h) {
  const Location where{path};
  const std::string fix = "check that the file is a complete PCD file (re-export or re-copy it)";
  pcl::PCLPointCloud2 blob;
  blob.width = static_cast<std::uint32_t>(h.width);
  blob.height = static_cast<std::uint32_t>(h.height);
  blob.is_bigendian = false;
  blob.is_dense = false;
  std::uint32_t offset = 0;
  for (size_t i = 0; i < h.fields.size(); ++i) {
    pcl::PCLPointField f;
    f.name = h.fields[i];
    f.offset = offset;
    f.datatype = h.datatypes[i];
    f.count = h.counts[i];
    offset += static_cast<std::uint32_t>(field_size(f.datatype) * f.count);
    blob.fields.push_back(f);
  }
  blob.point_step = offset;
  blob.row_step = blob.point_step * blob.width;
  const size_t bytes = static_cast<size_t>(h.points) * static_cast<size_t>(h.step);
  std::ifstream in(path, std::ios::binary);
  in.seekg(static_cast<std::streamoff>(h.header_bytes));
  if (h.data == "binary") {
    blob.data.resize(bytes);
    if (!in.read(reinterpret_cast<char*>(blob.data.data()), static_cast<std::streamsize>(bytes)))
      throw InputError("the file is truncated (the point data ends early)", fix, where);
    return blob;
  }
  // binary_compressed: two little-endian uint32 (compressed, uncompressed
  // size), then LZF data holding the fields one after another (all x, all y, ...)
  std::uint32_t sizes[2] = {0, 0};
  in.read(reinterpret_cast<char*>(sizes), sizeof sizes);
  std::vector<char> compressed(sizes[0]);
  if (!in || !in.read(compressed.data(), static_cast<std::streamsize>(compressed.size())))
    throw InputError("the file is truncated (the compressed data ends early)", fix, where);
  std::vector<char> fields_major(bytes);
  if (bytes > 0 && pcl::lzfDecompress(compressed.data(), sizes[0], fields_major.data(),
                                      static_cast<unsigned>(bytes)) != bytes)
    throw InputError("the compressed point data is corrupt (LZF decompression failed)", fix, where);
  blob.data.resize(bytes);
  const size_t n = static_cast<size_t>(h.points);
  size_t field_start = 0;
  for (const auto& f : blob.fields) {
    const size_t size = field_size(f.datatype) * f.count;
    for (size_t i = 0; i < n; ++i)
      std::memcpy(blob.data.data() + i * blob.point_step + f.offset, fields_major.data() + field_start + i * size,
                  size);
    field_start += size * n;
  }
  return blob;
}

const std::map<std::string, int>& ply_type_sizes() {
  static const std::map<std::string, int> sizes = {
      {"char", 1},  {"uchar", 1},  {"int8", 1},   {"uint8", 1},   {"short", 2},   {"ushort", 2},
      {"int16", 2}, {"uint16", 2}, {"int", 4},    {"uint", 4},    {"int32", 4},   {"uint32", 4},
      {"float", 4}, {"float32", 4}, {"double", 8}, {"float64", 8}};
  return sizes;
}

// One element of a PLY header: its name, count and, per property, whether it is a list.
struct PlyElement {
  std::string name;
  long long count = 0;
  std::vector<bool> list_properties;
};

// The values of one ASCII PLY row, or a message saying what is wrong with it.
std::string ply_row_problem(const std::string& line, const PlyElement& e, const Location& at, Location& where) {
  std::vector<std::pair<size_t, size_t>> tokens;  // begin, length
  for (size_t i = 0; i < line.size();) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
    const size_t b = i;
    while (i < line.size() && line[i] != ' ' && line[i] != '\t') ++i;
    if (i > b) tokens.emplace_back(b, i - b);
  }
  for (const auto& [b, n] : tokens)
    if (!ascii_number(line.data() + b, line.data() + b + n)) {
      where = {at.file, at.line, static_cast<int>(b) + 1};
      return "'" + line.substr(b, std::min<size_t>(n, 40)) + "' is not a number";
    }
  where = at;
  size_t needed = 0;
  for (const bool list : e.list_properties) {
    if (!list) {
      ++needed;
      continue;
    }
    // a list: its count, then that many items
    const double count = needed < tokens.size() ? std::atof(line.c_str() + tokens[needed].first) : -1;
    if (count < 0 || count != std::floor(count) || count > static_cast<double>(tokens.size()))
      return "row has " + std::to_string(tokens.size()) + " values, which its list count does not fit (element '" +
             e.name + "')";
    needed += 1 + static_cast<size_t>(count);
  }
  if (needed != tokens.size())
    return "row has " + std::to_string(tokens.size()) + " values, the header declares " + std::to_string(needed) +
           " for element '" + e.name + "'";
  return {};
}

// PCL's ASCII PLY reader turns a word into nothing and drops the row: check
// every row as strictly as the PCD reader does (file:line:column).
void check_ply_ascii_body(std::istream& in, const std::string& path, int line_no,
                          const std::vector<PlyElement>& elements) {
  std::string line;
  for (const PlyElement& e : elements) {
    if (e.list_properties.empty()) continue;  // rows without values: nothing to check
    const std::string fix = "each row of element '" + e.name + "' holds one number per property (a list: its " +
                            "count, then the items); re-export the file";
    for (long long row = 0; row < e.count;) {
      if (!std::getline(in, line))
        throw InputError("the file has " + std::to_string(row) + " rows of element '" + e.name +
                             "', the header declares " + std::to_string(e.count),
                         "re-export or re-copy the file (it is truncated, or the header's count is wrong)", {path});
      ++line_no;
      if (!line.empty() && line.back() == '\r') line.pop_back();
      if (line.find_first_not_of(" \t") == std::string::npos) continue;
      Location where;
      if (const std::string problem = ply_row_problem(line, e, {path, line_no, 0}, where); !problem.empty())
        throw InputError(problem, fix, where);
      ++row;
    }
  }
  while (std::getline(in, line)) {
    ++line_no;
    if (line.find_first_not_of(" \t\r") != std::string::npos)
      throw InputError("more rows than the header's element counts", "set the element counts to the number of rows",
                       {path, line_no, 0});
  }
}

void check_ply_header(const std::string& path) {
  const Location where{path};
  const std::string fix = "check that the file is a complete PLY file (re-export or re-copy it)";
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError("cannot be opened", "check its permissions", where);
  std::string line;
  if (!std::getline(in, line) || line.rfind("ply", 0) != 0)
    throw InputError("not a PLY file (it does not start with 'ply')", fix, {path, 1, 1});
  bool vertex = false, end = false, binary = false, format = false;
  long long vertices = 0, vertex_bytes = 0;
  bool in_vertex = false;
  std::vector<std::string> vertex_properties;
  std::vector<PlyElement> elements;
  int line_no = 1, vertex_line = 0;
  size_t header_bytes = line.size() + 1;
  while (!end && std::getline(in, line)) {
    ++line_no;
    header_bytes += line.size() + 1;
    if (line.size() > 4096 || line.find('\0') != std::string::npos)
      throw InputError("not a PLY file (binary data where the header should be)", fix, {path, line_no, 0});
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::istringstream ls(line);
    std::string key;
    ls >> key;
    if (key == "format") {
      std::string f;
      ls >> f;
      if (f != "ascii" && f != "binary_little_endian" && f != "binary_big_endian")
        throw InputError("unknown PLY format '" + f + "'", "use ascii, binary_little_endian or binary_big_endian",
                         {path, line_no, 0});
      binary = f != "ascii";
      format = true;
    } else if (key == "element") {
      std::string name, count;
      ls >> name >> count;
      char* stop = nullptr;
      errno = 0;
      const long long n = std::strtoll(count.c_str(), &stop, 10);
      if (name.empty() || count.empty() || *stop != '\0' || n < 0 || errno == ERANGE)
        throw InputError("malformed PLY element line '" + line.substr(0, 60) + "'", fix, {path, line_no, 0});
      in_vertex = name == "vertex";
      if (in_vertex) vertex = true, vertices = n, vertex_line = line_no;
      elements.push_back({name, n, {}});
      check_declared_size(static_cast<unsigned long long>(n), 0, "element '" + name + "'", {path, line_no, 0});
    } else if (key == "property" && !elements.empty() && !in_vertex) {
      std::string type;
      ls >> type;
      elements.back().list_properties.push_back(type == "list");
    } else if (key == "property" && in_vertex) {
      std::string type, name;
      ls >> type;
      elements.back().list_properties.push_back(type == "list");
      if (type == "list") {
        std::string count_type, item_type;
        ls >> count_type >> item_type >> name;
        if (name == "x" || name == "y" || name == "z")
          throw InputError("vertex property '" + name + "' is a list (a coordinate needs one number)",
                           "write `property float " + name + "`", {path, line_no, 0});
        // PCL's PLY reader aborts the process on some vertex lists (an assert in
        // vertexListPropertyContentCallback, found by fuzz_ply), and reglab reads no
        // vertex property that is a list
        throw InputError("vertex property '" + name + "' is a list; reglab reads vertex properties of one number each",
                         "remove the list from the vertex element, or move it to an element of its own",
                         {path, line_no, 0});
      } else if (auto it = ply_type_sizes().find(type); it != ply_type_sizes().end()) {
        vertex_bytes += it->second;
        ls >> name;
      } else {
        throw InputError("unknown PLY property type '" + type + "'",
                         "use char, uchar, short, ushort, int, uint, float or double (or int8 ... float64)",
                         {path, line_no, 0});
      }
      vertex_properties.push_back(name);
    } else if (key == "end_header") {
      end = true;
    }
  }
  if (!end) throw InputError("not a PLY file (no end_header)", fix, where);
  if (!format) throw InputError("not a PLY file (no format line)", fix, where);
  if (!vertex || vertices == 0) throw InputError("the PLY file has no vertices", "give a non-empty cloud", where);
  for (const char* axis : {"x", "y", "z"})
    if (std::find(vertex_properties.begin(), vertex_properties.end(), axis) == vertex_properties.end())
      throw InputError(std::string("the vertices have no '") + axis + "' property",
                       "give a point cloud with x y z vertex properties", {path, vertex_line, 0});
  check_declared_size(static_cast<unsigned long long>(vertices),
                      static_cast<unsigned long long>(vertices) * static_cast<unsigned long long>(vertex_bytes),
                      "element 'vertex'", {path, vertex_line, 0});
  std::error_code ec;
  const auto available = static_cast<long long>(fs::file_size(path, ec)) - static_cast<long long>(header_bytes);
  // every vertex property has a fixed size (vertex lists are refused above)
  if (binary && available < vertices * vertex_bytes)
    throw InputError("the file is truncated (" + std::to_string(std::max(0LL, available)) + " of " +
                         std::to_string(vertices * vertex_bytes) + " bytes of vertex data)",
                     fix, where);
  // an ASCII vertex needs at least two characters per value
  if (!binary && available < vertices * 2 * static_cast<long long>(vertex_properties.size()))
    throw InputError("the file is truncated (" + std::to_string(std::max(0LL, available)) + " bytes for " +
                         std::to_string(vertices) + " vertices)",
                     fix, where);
  if (!binary) check_ply_ascii_body(in, path, line_no, elements);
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

}  // namespace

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
  if (!fs::is_regular_file(path, ec))
    throw InputError("is not a regular file", "give a .pcd or .ply file", where);
  if (fs::file_size(path, ec) == 0) throw InputError("the file is empty", "give a non-empty .pcd or .ply file", where);

  pcl::PCLPointCloud2 blob;
  Eigen::Vector4f origin = Eigen::Vector4f::Zero();
  Eigen::Quaternionf orientation = Eigen::Quaternionf::Identity();
  int rc = -1;
  PcdHeader pcd;
  if (ext == ".pcd")
    pcd = check_pcd_header(path);
  else
    check_ply_header(path);
  try {
    if (ext == ".pcd" && pcd.data != "ascii") {
      blob = read_pcd_body(path, pcd);
      origin = pcd.origin;
      orientation = pcd.orientation;
      rc = 0;
    } else if (ext == ".pcd") {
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
  int rc = -1;
  try {
    rc = ext == ".ply" ? pcl::io::savePLYFileBinary(tmp, cloud) : pcl::io::savePCDFileBinary(tmp, cloud);
  } catch (const std::exception& e) {
    std::error_code ec;
    fs::remove(tmp, ec);
    throw RuntimeError("could not write " + path + ": " + e.what());
  }
  if (rc < 0) {
    std::error_code ec;
    fs::remove(tmp, ec);
    throw RuntimeError("could not write " + path);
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
    throw InputError("is " + with_commas(fs::file_size(path, ec)) + " bytes, not a 4x4 matrix file",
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
