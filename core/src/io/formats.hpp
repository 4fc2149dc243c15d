#pragma once
// The cloud file formats, one reader (and writer) each, behind load_cloud and
// save_cloud (cloud_io.cpp): pcd.cpp, ply.cpp, and the LZF decompressor of
// binary_compressed PCD (lzf.cpp). Our own, not PCL's: PCL's readers trust
// their headers (crashes and silent prefixes found by fuzzing, hence the strict
// checks here), and libpcl_io brings VTK and OpenNI into every process that
// reads a cloud, about a tenth of a second of start-up (bench/startup.py).
//
// Each reader checks the whole file before it allocates (sizes against
// input_limits(), every ASCII row, truncation) and throws InputError with
// file:line:column and a fix; it hands the points to a PointRows (cloud_io.cpp
// turns them into a Cloud as they come: no copy of the whole file's points).
#include <pcl/PCLPointCloud2.h>

#include <Eigen/Geometry>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <functional>
#include <string>
#include <vector>

#include "reglab/cloud.hpp"
#include "reglab/errors.hpp"

namespace reglab::io {

// Where a reader's points go: first their layout (a blob's fields, point_step,
// width, height and is_dense, without data), then their rows, point-major in
// that layout, in pieces of `count` points, in order.
class PointRows {
 public:
  virtual ~PointRows() = default;
  virtual void begin(const pcl::PCLPointCloud2& layout) = 0;
  virtual void rows(const std::uint8_t* data, size_t count) = 0;
};

// PCD (ascii, binary, binary_compressed): the points to `out`, a megabyte of
// rows at a time from binary and binary_compressed files; returns the header's
// VIEWPOINT.
struct PcdViewpoint {
  Eigen::Vector4f origin = Eigen::Vector4f::Zero();
  Eigen::Quaternionf orientation = Eigen::Quaternionf::Identity();
};
PcdViewpoint read_pcd(const std::string& path, PointRows& out);
// binary PCD of every field of Point (x y z rgb normal_x normal_y normal_z curvature)
void write_pcd(const std::string& path, const Cloud& cloud);

// PLY (ascii, binary_little_endian, binary_big_endian): the vertex element, with
// PCL's names for what PLY names otherwise (nx -> normal_x; red, green, blue and
// alpha -> one packed rgb field). With `faces`, also the vertex indices of each
// face (element face, list property vertex_indices or vertex_index); other
// elements are skipped.
pcl::PCLPointCloud2 read_ply(const std::string& path, std::vector<std::vector<int>>* faces = nullptr);
// binary little-endian PLY: x y z, nx ny nz curvature (when the cloud has normals), red green blue
void write_ply(const std::string& path, const Cloud& cloud);

// Decompresses LZF data (liblzf's format, as PCL writes binary_compressed PCD);
// the number of bytes written, or 0 when the data is corrupt or does not fit.
size_t lzf_decompress(const std::uint8_t* in, size_t in_size, std::uint8_t* out, size_t out_size);

// Writes `path` atomically: `write` fills a fresh temporary file beside it
// (ending in `ext`, so writers that pick a format by extension agree), which
// then replaces `path` by rename (input_output.cpp). An exception from `write`
// removes the temporary file and becomes a RuntimeError naming `path`.
void write_atomically(const std::string& path, const std::string& ext,
                      const std::function<void(const std::string& temporary)>& write);

// Shared by the readers.
bool has_field(const pcl::PCLPointCloud2& c, const std::string& name);
std::string with_commas(unsigned long long n);
// Refuses a declared point count or data size over the limits (before anything
// is allocated for it); `what` says where the number came from.
void check_declared_size(unsigned long long points, unsigned long long bytes, const std::string& what,
                         const Location& where);
// A number in an ASCII row: the whole token must be a number (nan/inf are how
// PCL writes invalid points, so they are numbers here).
bool ascii_number(const char* begin, const char* end);
// One value of any PCL field type as a double; the size of a PCL field type (0 when unknown).
double field_value(const std::uint8_t* p, std::uint8_t datatype);
size_t field_size(std::uint8_t datatype);
// memcpy of a size known only at run time, inlined for a field's usual sizes
// (a call per 4-byte field was a tenth of reading a compressed PCD)
inline void copy_field(std::uint8_t* to, const std::uint8_t* from, size_t size) {
  switch (size) {
    case 4: std::memcpy(to, from, 4); return;
    case 8: std::memcpy(to, from, 8); return;
    case 12: std::memcpy(to, from, 12); return;
    case 16: std::memcpy(to, from, 16); return;
    default: std::memcpy(to, from, size);
  }
}
// Stores v (parsed from text) as a value of a PCL field type at p.
void store_field_value(std::uint8_t* p, std::uint8_t datatype, const char* text);

}  // namespace reglab::io
