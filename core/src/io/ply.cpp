// PLY: the header check, the reader (ascii, binary little and big endian) and
// the binary writer (formats.hpp).
#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <vector>

#include "formats.hpp"
#include "reglab/input_output.hpp"

namespace fs = std::filesystem;

namespace reglab::io {

namespace {

const std::map<std::string, int>& ply_type_sizes() {
  static const std::map<std::string, int> sizes = {
      {"char", 1},  {"uchar", 1},  {"int8", 1},   {"uint8", 1},   {"short", 2},   {"ushort", 2},
      {"int16", 2}, {"uint16", 2}, {"int", 4},    {"uint", 4},    {"int32", 4},   {"uint32", 4},
      {"float", 4}, {"float32", 4}, {"double", 8}, {"float64", 8}};
  return sizes;
}

// One property of a PLY element: `property TYPE NAME` or `property list COUNT ITEM NAME`.
struct PlyProperty {
  std::string type, count_type, item_type, name;
  bool list() const { return type == "list"; }
};

// One element of a PLY header: its name, count and, per property, whether it is a list.
struct PlyElement {
  std::string name;
  long long count = 0;
  std::vector<bool> list_properties;
  std::vector<PlyProperty> properties;
};

// A PLY header as check_ply_header read it.
struct PlyLayout {
  bool binary = false, big_endian = false;
  size_t header_bytes = 0;
  std::vector<PlyElement> elements;
};

// The property of a `property ...` line (after the word `property`).
PlyProperty ply_property(std::istringstream& ls) {
  PlyProperty p;
  ls >> p.type;
  if (p.list()) ls >> p.count_type >> p.item_type;
  ls >> p.name;
  return p;
}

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

PlyLayout check_ply_header(const std::string& path) {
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
  PlyLayout layout;
  std::vector<PlyElement>& elements = layout.elements;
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
      layout.big_endian = f == "binary_big_endian";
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
      elements.push_back({name, n, {}, {}});
      check_declared_size(static_cast<unsigned long long>(n), 0, "element '" + name + "'", {path, line_no, 0});
    } else if (key == "property" && !elements.empty() && !in_vertex) {
      elements.back().properties.push_back(ply_property(ls));
      elements.back().list_properties.push_back(elements.back().properties.back().list());
    } else if (key == "property" && in_vertex) {
      elements.back().properties.push_back(ply_property(ls));
      const std::string type = elements.back().properties.back().type, name = elements.back().properties.back().name;
      elements.back().list_properties.push_back(type == "list");
      if (type == "list") {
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
  layout.binary = binary;
  layout.header_bytes = header_bytes;
  return layout;
}

std::uint8_t ply_datatype(const std::string& type) {
  static const std::map<std::string, std::uint8_t> types = {
      {"char", pcl::PCLPointField::INT8},     {"int8", pcl::PCLPointField::INT8},
      {"uchar", pcl::PCLPointField::UINT8},   {"uint8", pcl::PCLPointField::UINT8},
      {"short", pcl::PCLPointField::INT16},   {"int16", pcl::PCLPointField::INT16},
      {"ushort", pcl::PCLPointField::UINT16}, {"uint16", pcl::PCLPointField::UINT16},
      {"int", pcl::PCLPointField::INT32},     {"int32", pcl::PCLPointField::INT32},
      {"uint", pcl::PCLPointField::UINT32},   {"uint32", pcl::PCLPointField::UINT32},
      {"float", pcl::PCLPointField::FLOAT32}, {"float32", pcl::PCLPointField::FLOAT32},
      {"double", pcl::PCLPointField::FLOAT64}, {"float64", pcl::PCLPointField::FLOAT64}};
  const auto it = types.find(type);
  return it == types.end() ? 0 : it->second;
}

// Where each vertex property goes in the blob: a field (offset), a colour
// channel (0-3: red green blue alpha), or nowhere.
struct VertexSlot {
  std::uint8_t datatype = 0;
  int offset = -1, channel = -1;
};

// The blob's fields for the vertex properties reglab reads, under PCL's names.
std::vector<VertexSlot> vertex_slots(const PlyElement& vertex, pcl::PCLPointCloud2& blob, bool& alpha) {
  static const std::map<std::string, std::string> names = {
      {"x", "x"},   {"y", "y"},   {"z", "z"},   {"nx", "normal_x"}, {"ny", "normal_y"}, {"nz", "normal_z"},
      {"normal_x", "normal_x"}, {"normal_y", "normal_y"}, {"normal_z", "normal_z"}, {"curvature", "curvature"}};
  static const std::map<std::string, int> channels = {{"red", 0}, {"green", 1}, {"blue", 2}, {"alpha", 3}};
  std::vector<VertexSlot> slots;
  std::uint32_t offset = 0;
  bool colour = false;
  alpha = false;
  for (const PlyProperty& p : vertex.properties) {
    VertexSlot s;
    s.datatype = ply_datatype(p.type);
    const auto name = names.find(p.name);
    const auto channel = channels.find(p.name);
    if (name != names.end() && !has_field(blob, name->second)) {
      pcl::PCLPointField f;
      f.name = name->second;
      f.offset = offset;
      f.datatype = s.datatype;
      f.count = 1;
      blob.fields.push_back(f);
      s.offset = static_cast<int>(offset);
      offset += static_cast<std::uint32_t>(field_size(s.datatype));
    } else if (channel != channels.end()) {
      s.channel = channel->second;
      colour = true;
      alpha |= channel->second == 3;
    }
    slots.push_back(s);
  }
  if (colour) {
    pcl::PCLPointField f;
    f.name = "rgb";
    f.offset = offset;
    f.datatype = pcl::PCLPointField::FLOAT32;  // the packed 0xAARRGGBB bits, as PCL stores rgb
    f.count = 1;
    blob.fields.push_back(f);
    offset += 4;
  }
  blob.point_step = offset;
  return slots;
}

// A colour channel of any property type as a byte: rounded and clamped to
// 0-255, NaN as 0 (a float colour can be anything; found by fuzz_ply).
std::uint8_t colour_byte(double v) {
  if (!(v > 0)) return 0;
  return static_cast<std::uint8_t>(std::min(std::round(v), 255.0));
}

// Packs the channels of one vertex into its rgb field.
void pack_colour(std::uint8_t* point, const pcl::PCLPointCloud2& blob, const std::uint8_t rgba[4]) {
  const std::uint32_t packed = std::uint32_t{rgba[3]} << 24 | std::uint32_t{rgba[0]} << 16 |
                               std::uint32_t{rgba[1]} << 8 | std::uint32_t{rgba[2]};
  std::memcpy(point + blob.fields.back().offset, &packed, 4);
}

// The list property of a face element that holds its vertex indices.
bool face_indices(const PlyElement& e, const PlyProperty& p) {
  return e.name == "face" && p.list() && (p.name == "vertex_indices" || p.name == "vertex_index");
}

// Reads the vertices into blob and, with `faces`, the faces' vertex indices; stops
// after the vertices when faces is null.
void read_ply_ascii(std::istream& in, const PlyLayout& layout, pcl::PCLPointCloud2& blob,
                    const std::vector<VertexSlot>& slots, bool colour, bool alpha,
                    std::vector<std::vector<int>>* faces) {
  std::string line, tok;
  bool vertices_read = false;
  for (const PlyElement& e : layout.elements) {
    if (e.properties.empty()) continue;  // no rows (as check_ply_ascii_body reads them)
    const bool vertex = e.name == "vertex";
    for (long long row = 0; row < e.count && std::getline(in, line);) {
      if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
      if (!vertex && faces && e.name == "face") {
        std::istringstream ls(line);
        for (const PlyProperty& p : e.properties) {
          if (!p.list()) {
            ls >> tok;
            continue;
          }
          ls >> tok;
          const long n = std::strtol(tok.c_str(), nullptr, 10);  // checked by check_ply_ascii_body
          std::vector<int> face;
          for (long k = 0; k < n && ls >> tok; ++k) face.push_back(static_cast<int>(std::strtol(tok.c_str(), nullptr, 10)));
          if (face_indices(e, p)) faces->push_back(std::move(face));
        }
      }
      if (vertex) {
        std::istringstream ls(line);
        std::uint8_t* point = blob.data.data() + static_cast<size_t>(row) * blob.point_step;
        std::uint8_t rgba[4] = {0, 0, 0, static_cast<std::uint8_t>(alpha ? 0 : 255)};
        for (const VertexSlot& s : slots) {
          ls >> tok;
          if (s.offset >= 0) store_field_value(point + s.offset, s.datatype, tok.c_str());
          if (s.channel >= 0) rgba[s.channel] = colour_byte(std::strtod(tok.c_str(), nullptr));
        }
        if (colour) pack_colour(point, blob, rgba);
      }
      ++row;
    }
    vertices_read |= vertex;
    if (vertices_read && (!faces || e.name == "face")) return;
  }
}

void read_ply_binary(std::istream& in, const PlyLayout& layout, pcl::PCLPointCloud2& blob,
                     const std::vector<VertexSlot>& slots, bool colour, bool alpha, const std::string& path,
                     std::vector<std::vector<int>>* faces) {
  const std::string fix = "check that the file is a complete PLY file (re-export or re-copy it)";
  auto read = [&](std::uint8_t* out, size_t n) {
    if (!in.read(reinterpret_cast<char*>(out), static_cast<std::streamsize>(n)))
      throw InputError("the file is truncated (the element data ends early)", fix, {path});
    if (layout.big_endian) std::reverse(out, out + n);
  };
  auto size_of = [&](const std::string& type, const PlyElement& e) {
    const size_t n = field_size(ply_datatype(type));
    if (n == 0)
      throw InputError("unknown PLY property type '" + type + "' in element '" + e.name + "'",
                       "use char, uchar, short, ushort, int, uint, float or double (or int8 ... float64)", {path});
    return n;
  };
  std::uint8_t value[8];
  bool vertices_read = false;
  for (const PlyElement& e : layout.elements) {
    if (e.name != "vertex") {  // skipped, but for the faces' vertex indices
      const bool face = faces && e.name == "face";
      for (long long row = 0; row < e.count; ++row)
        for (const PlyProperty& p : e.properties) {
          if (!p.list()) {
            read(value, size_of(p.type, e));
            continue;
          }
          const std::uint8_t count_type = ply_datatype(p.count_type);
          read(value, size_of(p.count_type, e));
          const double items = field_value(value, count_type);
          const size_t item = size_of(p.item_type, e);
          if (!(items >= 0) || items > 1e9)
            throw InputError("a list of element '" + e.name + "' declares " + std::to_string(items) + " items", fix,
                             {path});
          if (!face || !face_indices(e, p)) {
            in.seekg(static_cast<std::streamoff>(items) * static_cast<std::streamoff>(item), std::ios::cur);
            continue;
          }
          std::vector<int> f(static_cast<size_t>(items));
          for (int& index : f) {
            read(value, item);
            index = static_cast<int>(std::clamp(field_value(value, ply_datatype(p.item_type)), -1.0, 2147483647.0));
          }
          faces->push_back(std::move(f));
        }
      if (vertices_read && face) return;
      continue;
    }
    for (long long row = 0; row < e.count; ++row) {
      std::uint8_t* point = blob.data.data() + static_cast<size_t>(row) * blob.point_step;
      std::uint8_t rgba[4] = {0, 0, 0, static_cast<std::uint8_t>(alpha ? 0 : 255)};
      for (const VertexSlot& s : slots) {
        read(value, field_size(s.datatype));  // no lists among the vertex properties (checked)
        if (s.offset >= 0) std::memcpy(point + s.offset, value, field_size(s.datatype));
        if (s.channel >= 0) rgba[s.channel] = colour_byte(field_value(value, s.datatype));
      }
      if (colour) pack_colour(point, blob, rgba);
    }
    vertices_read = true;
    if (!faces) return;
  }
}

}  // namespace

pcl::PCLPointCloud2 read_ply(const std::string& path, std::vector<std::vector<int>>* faces) {
  const PlyLayout layout = check_ply_header(path);
  const auto vertex = std::find_if(layout.elements.begin(), layout.elements.end(),
                                   [](const PlyElement& e) { return e.name == "vertex"; });
  pcl::PCLPointCloud2 blob;
  bool alpha = false;
  const std::vector<VertexSlot> slots = vertex_slots(*vertex, blob, alpha);
  const bool colour = has_field(blob, "rgb");
  blob.width = static_cast<std::uint32_t>(vertex->count);
  blob.height = 1;
  blob.is_bigendian = false;
  blob.is_dense = false;
  blob.row_step = blob.point_step * blob.width;
  blob.data.assign(static_cast<size_t>(blob.width) * blob.point_step, 0);
  std::ifstream in(path, std::ios::binary);
  in.seekg(static_cast<std::streamoff>(layout.header_bytes));
  if (layout.binary)
    read_ply_binary(in, layout, blob, slots, colour, alpha, path, faces);
  else
    read_ply_ascii(in, layout, blob, slots, colour, alpha, faces);
  return blob;
}

void write_ply(const std::string& path, const Cloud& cloud) {
  const bool normals = has_normals(cloud);
  std::ostringstream header;
  header << "ply\nformat binary_little_endian 1.0\ncomment written by reglab\nelement vertex " << cloud.size()
         << "\nproperty float x\nproperty float y\nproperty float z\n";
  if (normals) header << "property float nx\nproperty float ny\nproperty float nz\nproperty float curvature\n";
  header << "property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n";
  const size_t step = (normals ? 28 : 12) + 3;
  std::vector<char> data(cloud.size() * step);
  for (size_t i = 0; i < cloud.size(); ++i) {
    const Point& p = cloud[i];
    char* d = &data[i * step];
    const float xyz[7] = {p.x, p.y, p.z, p.normal_x, p.normal_y, p.normal_z, p.curvature};
    std::memcpy(d, xyz, normals ? 28 : 12);
    d += normals ? 28 : 12;
    d[0] = static_cast<char>(p.r), d[1] = static_cast<char>(p.g), d[2] = static_cast<char>(p.b);
  }
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  const std::string text = header.str();
  out.write(text.data(), static_cast<std::streamsize>(text.size()));
  out.write(data.data(), static_cast<std::streamsize>(data.size()));
  out.close();
  if (!out) throw RuntimeError("could not write " + path + " (" + std::strerror(errno) + ")");
}

}  // namespace reglab::io
