// PCD: the header check, the reader (ascii, binary, binary_compressed) and the
// binary writer (formats.hpp).
#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <vector>

#include "formats.hpp"
#include "reglab/input_output.hpp"

namespace fs = std::filesystem;

namespace reglab::io {

namespace {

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

// The header's lines as written, before their values are checked against each other.
struct PcdHeaderLines {
  std::vector<std::string> fields, sizes, types, counts;
  int fields_line = 0, type_line = 0, line_no = 0;  // line_no: the DATA line's
  long long width = -1, height = 1, points = -1;
  std::string data;
  size_t header_bytes = 0;
  std::array<double, 7> viewpoint = {0, 0, 0, 1, 0, 0, 0};
};

const char* const kPcdFix = "check that the file is a complete PCD file (re-export or re-copy it)";

// Reads the header's lines up to DATA (the stream is left at the point data).
PcdHeaderLines read_pcd_header_lines(std::istream& in, const std::string& path) {
  PcdHeaderLines h;
  std::string line;
  while (h.data.empty() && std::getline(in, line)) {
    const int line_no = ++h.line_no;
    h.header_bytes += line.size() + 1;
    if (line.size() > 4096 || line.find('\0') != std::string::npos)
      throw InputError("not a PCD file (binary data where the header should be)", kPcdFix, {path, line_no, 0});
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
      if (values.size() != 1) throw InputError("malformed PCD header line '" + line + "'", kPcdFix, {path, line_no, 0});
      errno = 0;
      out = std::strtoll(values[0].c_str(), &end, 10);
      if (*end != '\0' || out < 0 || errno == ERANGE)
        throw InputError("malformed PCD header line '" + line + "'", kPcdFix, {path, line_no, 0});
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
      h.viewpoint = {v[0], v[1], v[2], v[3], v[4], v[5], v[6]};
      continue;
    }
    if (key == "FIELDS") h.fields = values, h.fields_line = line_no;
    else if (key == "SIZE") h.sizes = values;
    else if (key == "TYPE") h.types = values, h.type_line = line_no;
    else if (key == "COUNT") h.counts = values;
    else if (key == "WIDTH") number(h.width);
    else if (key == "HEIGHT") number(h.height);
    else if (key == "POINTS") number(h.points);
    else if (key == "DATA") h.data = values.empty() ? "?" : values[0];
    else throw InputError("not a PCD file (unexpected header line '" + line.substr(0, 60) + "')", kPcdFix, {path, line_no, 0});
  }
  return h;
}

// The point count: WIDTH x HEIGHT, agreeing with POINTS, within the limits.
long long check_pcd_point_count(PcdHeaderLines& h, const Location& where) {
  if (h.data.empty()) throw InputError("not a PCD file (no DATA line in the header)", kPcdFix, where);
  if (h.fields.empty() || h.sizes.size() != h.fields.size() || h.types.size() != h.fields.size() ||
      (!h.counts.empty() && h.counts.size() != h.fields.size()))
    throw InputError("malformed PCD header (FIELDS, SIZE, TYPE and COUNT disagree)", kPcdFix, where);
  if (h.width < 0) throw InputError("malformed PCD header (no WIDTH)", kPcdFix, where);
  // bound the factors before multiplying so the product cannot overflow
  const auto max_points = static_cast<long long>(input_limits().max_points);
  if (h.width > max_points || h.height > max_points)
    check_declared_size(std::max(h.width, h.height), 0, "the header", where);
  if (h.points < 0) h.points = h.width * h.height;
  if (h.points != h.width * h.height)
    throw InputError("malformed PCD header (POINTS " + std::to_string(h.points) + " is not WIDTH x HEIGHT)", kPcdFix,
                     where);
  if (h.points == 0) throw InputError("the cloud has no points", "give a non-empty cloud", where);
  if (h.data != "ascii" && h.data != "binary" && h.data != "binary_compressed")
    throw InputError("unknown PCD DATA type '" + h.data + "'", kPcdFix, where);
  return h.points;
}

// Each field's PCL type and count, and the bytes per point; the header keeps them.
// Returns the values per ASCII row.
long long check_pcd_fields(const PcdHeaderLines& h, PcdHeader& header, const std::string& path) {
  const Location where{path};
  long long step = 0, values_per_row = 0;
  for (size_t i = 0; i < h.fields.size(); ++i) {
    char* end = nullptr;
    const long long size = std::strtoll(h.sizes[i].c_str(), &end, 10);
    const bool size_ok = *end == '\0';
    const long long count = h.counts.empty() ? 1 : std::strtoll(h.counts[i].c_str(), &end, 10);
    if (!size_ok || *end != '\0' || size <= 0 || size > 8 || count <= 0 || count > 1'000'000)
      throw InputError("malformed PCD header (bad SIZE or COUNT of field '" + h.fields[i] + "')", kPcdFix, where);
    const std::string& t = h.types[i];
    const bool readable = (t == "F" && (size == 4 || size == 8)) ||
                          ((t == "I" || t == "U") && (size == 1 || size == 2 || size == 4 || size == 8));
    if (!readable)
      throw InputError("field '" + h.fields[i] + "' has TYPE " + t + " SIZE " + std::to_string(size) +
                           ", which is not a PCD number type",
                       "write fields as TYPE F (SIZE 4 or 8) or TYPE I/U (SIZE 1, 2, 4 or 8)", {path, h.type_line, 0});
    const bool coordinate = h.fields[i] == "x" || h.fields[i] == "y" || h.fields[i] == "z" ||
                            h.fields[i] == "normal_x" || h.fields[i] == "normal_y" || h.fields[i] == "normal_z";
    if (coordinate && count != 1)
      throw InputError("field '" + h.fields[i] + "' has COUNT " + std::to_string(count) + " (a coordinate needs 1)",
                       "write one value per coordinate field", {path, h.fields_line, 0});
    step += size * count;
    values_per_row += count;
    header.datatypes.push_back(pcd_datatype(t, size));
    header.counts.push_back(static_cast<std::uint32_t>(count));
  }
  header.step = step;
  for (const char* axis : {"x", "y", "z"})
    if (std::find(h.fields.begin(), h.fields.end(), axis) == h.fields.end())
      throw InputError(std::string("the file has no '") + axis + "' field", "give a point cloud with x y z fields",
                       {path, h.fields_line, 0});
  return values_per_row;
}

// Binary data: the file holds what the header declares; compressed data: its
// sizes agree with the header and with what LZF can expand to.
void check_pcd_binary_size(std::istream& in, const PcdHeader& header, const std::string& path) {
  const Location where{path};
  const long long points = header.points, step = header.step;
  std::error_code ec;
  const auto file_size = static_cast<long long>(fs::file_size(path, ec));
  const long long available = file_size - static_cast<long long>(header.header_bytes);
  if (header.data == "binary" && available < points * step)
    throw InputError("the file is truncated (" + std::to_string(std::max(0LL, available)) + " of " +
                         std::to_string(points * step) + " bytes of point data)",
                     kPcdFix, where);
  if (header.data != "binary_compressed") return;
  if (available < 8) throw InputError("the file is truncated (no compressed data)", kPcdFix, where);
  std::uint32_t sizes_le[2] = {0, 0};
  in.read(reinterpret_cast<char*>(sizes_le), sizeof sizes_le);
  const unsigned long long compressed = sizes_le[0], uncompressed = sizes_le[1];
  if (uncompressed != static_cast<unsigned long long>(points * step))
    throw InputError("the compressed data declares " + with_commas(uncompressed) + " bytes uncompressed, but " +
                         std::to_string(points) + " points of " + std::to_string(step) + " bytes are " +
                         with_commas(static_cast<unsigned long long>(points * step)),
                     kPcdFix, where);
  if (static_cast<long long>(compressed) > available - 8)
    throw InputError("the file is truncated (" + with_commas(static_cast<unsigned long long>(available - 8)) +
                         " of " + with_commas(compressed) + " bytes of compressed data)",
                     kPcdFix, where);
  // LZF cannot expand a byte string more than ~100 times (a back reference
  // of at most 264 bytes costs 2-3 bytes); more is a corrupt header
  if (uncompressed > 128 * compressed + 4096)
    throw InputError("the compressed data (" + with_commas(compressed) + " bytes) cannot hold " +
                         with_commas(uncompressed) + " bytes",
                     kPcdFix, where);
}

// ASCII data: strict rows (PCL turns a non-number into 0 and silently reads a
// prefix), as many as POINTS, each of `values_per_row` numbers.
void check_pcd_ascii_rows(std::istream& in, long long points, long long values_per_row, int line_no,
                          const std::string& path) {
  std::string line;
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
                     "set POINTS, WIDTH and HEIGHT to the number of rows, or re-copy the file", {path});
}

// PCL's readers trust their headers: they can crash on garbage, read a prefix
// of the data, allocate what a corrupt header declares, and leave fields of a
// type PointT does not have at 0. Check the header, the data size and (ASCII)
// every row ourselves before handing the file over.
PcdHeader check_pcd_header(const std::string& path) {
  const Location where{path};
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError("cannot be opened", "check its permissions", where);
  PcdHeaderLines h = read_pcd_header_lines(in, path);
  const long long points = check_pcd_point_count(h, where);
  PcdHeader header;
  const long long values_per_row = check_pcd_fields(h, header, path);
  header.fields = h.fields;
  header.width = h.width;
  header.height = h.height;
  header.points = points;
  header.data = h.data;
  header.header_bytes = h.header_bytes;
  const auto& v = h.viewpoint;
  header.origin = Eigen::Vector4f(static_cast<float>(v[0]), static_cast<float>(v[1]), static_cast<float>(v[2]), 0.f);
  header.orientation = Eigen::Quaternionf(static_cast<float>(v[3]), static_cast<float>(v[4]), static_cast<float>(v[5]),
                                          static_cast<float>(v[6]));
  const auto max_points = static_cast<long long>(input_limits().max_points);
  if (points > max_points || static_cast<unsigned long long>(points) * static_cast<unsigned long long>(header.step) >
                                 input_limits().max_cloud_bytes)
    check_declared_size(static_cast<unsigned long long>(points),
                        static_cast<unsigned long long>(points) * static_cast<unsigned long long>(header.step),
                        "the header", where);
  check_pcd_binary_size(in, header, path);
  if (header.data == "ascii") check_pcd_ascii_rows(in, points, values_per_row, h.line_no, path);
  return header;
}

// The rows of an ASCII PCD (blank lines skipped), each value stored in its
// field's type: the same values PCL's reader gives.
void read_pcd_ascii(std::istream& in, pcl::PCLPointCloud2& blob) {
  blob.data.assign(static_cast<size_t>(blob.width) * blob.height * blob.point_step, 0);
  std::string line;
  for (size_t row = 0; row < static_cast<size_t>(blob.width) * blob.height && std::getline(in, line);) {
    std::istringstream ls(line);
    std::uint8_t* point = blob.data.data() + row * blob.point_step;
    std::string tok;
    bool any = false;
    for (const auto& f : blob.fields)
      for (std::uint32_t j = 0; j < f.count && ls >> tok; ++j) {
        store_field_value(point + f.offset + j * field_size(f.datatype), f.datatype, tok.c_str());
        any = true;
      }
    row += any;
  }
}

// The layout of the header's fields, as a blob without data.
pcl::PCLPointCloud2 pcd_layout(const PcdHeader& h) {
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
  return blob;
}

// A buffer of n bytes left uninitialised (a vector would zero them first: a
// pass over the memory, and its page faults, for nothing)
std::unique_ptr<std::uint8_t[]> raw_bytes(size_t n) { return std::unique_ptr<std::uint8_t[]>(new std::uint8_t[n]); }

// Points per piece handed to PointRows: about a megabyte of rows, so the
// piece's buffer stays in cache and is reused
size_t piece_points(size_t step) { return std::max<size_t>(1, (size_t{1} << 20) / std::max<size_t>(step, 1)); }

// The point data of a PCD, from the header check_pcd_header read, at the offset
// the header ends (PCL's PCDReader went on parsing "header" lines after DATA, so
// point data whose first bytes looked like a FIELDS line re-defined the layout
// and crashed it: found by fuzzing).
void read_pcd_body(const std::string& path, const PcdHeader& h, PointRows& out) {
  const Location where{path};
  const std::string fix = kPcdFix;
  pcl::PCLPointCloud2 blob = pcd_layout(h);
  out.begin(blob);
  const size_t n = static_cast<size_t>(h.points), step = blob.point_step;
  const size_t bytes = n * step;
  std::ifstream in(path, std::ios::binary);
  in.seekg(static_cast<std::streamoff>(h.header_bytes));
  if (h.data == "ascii") {
    read_pcd_ascii(in, blob);  // check_pcd_header checked every row
    out.rows(blob.data.data(), n);
    return;
  }
  const size_t piece = piece_points(step);
  if (h.data == "binary") {
    const auto buffer = raw_bytes(std::min(n, piece) * step);
    for (size_t first = 0; first < n; first += piece) {
      const size_t count = std::min(piece, n - first);
      if (!in.read(reinterpret_cast<char*>(buffer.get()), static_cast<std::streamsize>(count * step)))
        throw InputError("the file is truncated (the point data ends early)", fix, where);
      out.rows(buffer.get(), count);
    }
    return;
  }
  // binary_compressed: two little-endian uint32 (compressed, uncompressed
  // size), then LZF data holding the fields one after another (all x, all y, ...)
  std::uint32_t sizes[2] = {0, 0};
  in.read(reinterpret_cast<char*>(sizes), sizeof sizes);
  const auto compressed = raw_bytes(sizes[0]);
  if (!in || !in.read(reinterpret_cast<char*>(compressed.get()), static_cast<std::streamsize>(sizes[0])))
    throw InputError("the file is truncated (the compressed data ends early)", fix, where);
  const auto fields_major = raw_bytes(bytes);
  if (bytes > 0 && lzf_decompress(compressed.get(), sizes[0], fields_major.get(), bytes) != bytes)
    throw InputError("the compressed point data is corrupt (LZF decompression failed)", fix, where);
  // each piece's rows gathered from the fields' arrays
  std::vector<size_t> field_start, field_bytes;
  size_t start = 0;
  for (const auto& f : blob.fields) {
    field_start.push_back(start);
    field_bytes.push_back(field_size(f.datatype) * f.count);
    start += field_bytes.back() * n;
  }
  const auto rows = raw_bytes(std::min(n, piece) * step);
  for (size_t first = 0; first < n; first += piece) {
    const size_t count = std::min(piece, n - first);
    for (size_t k = 0; k < blob.fields.size(); ++k) {
      const size_t size = field_bytes[k];
      const std::uint8_t* from = fields_major.get() + field_start[k] + first * size;
      std::uint8_t* to = rows.get() + blob.fields[k].offset;
      for (size_t i = 0; i < count; ++i) copy_field(to + i * step, from + i * size, size);
    }
    out.rows(rows.get(), count);
  }
}

}  // namespace

PcdViewpoint read_pcd(const std::string& path, PointRows& out) {
  const PcdHeader h = check_pcd_header(path);
  read_pcd_body(path, h, out);
  return {h.origin, h.orientation};
}

void write_pcd(const std::string& path, const Cloud& cloud) {
  const bool organised = static_cast<size_t>(cloud.width) * cloud.height == cloud.size() && cloud.height > 1;
  const size_t width = organised ? cloud.width : cloud.size(), height = organised ? cloud.height : 1;
  const Eigen::Vector4f& o = cloud.sensor_origin_;
  const Eigen::Quaternionf& q = cloud.sensor_orientation_;
  std::ostringstream header;
  header.precision(9);
  header << "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\n"
         << "FIELDS x y z rgb normal_x normal_y normal_z curvature\nSIZE 4 4 4 4 4 4 4 4\n"
         << "TYPE F F F F F F F F\nCOUNT 1 1 1 1 1 1 1 1\nWIDTH " << width << "\nHEIGHT " << height
         << "\nVIEWPOINT " << o.x() << ' ' << o.y() << ' ' << o.z() << ' ' << q.w() << ' ' << q.x() << ' ' << q.y()
         << ' ' << q.z() << "\nPOINTS " << cloud.size() << "\nDATA binary\n";
  std::vector<float> data(cloud.size() * 8);
  for (size_t i = 0; i < cloud.size(); ++i) {
    const Point& p = cloud[i];
    float* d = &data[i * 8];
    d[0] = p.x, d[1] = p.y, d[2] = p.z;
    std::memcpy(&d[3], &p.rgba, sizeof(float));
    d[4] = p.normal_x, d[5] = p.normal_y, d[6] = p.normal_z, d[7] = p.curvature;
  }
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  const std::string text = header.str();
  out.write(text.data(), static_cast<std::streamsize>(text.size()));
  out.write(reinterpret_cast<const char*>(data.data()), static_cast<std::streamsize>(data.size() * sizeof(float)));
  out.close();
  if (!out) throw RuntimeError("could not write " + path + " (" + std::strerror(errno) + ")");
}

}  // namespace reglab::io
