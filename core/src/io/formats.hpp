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
// file:line:column and a fix; it returns the points as a PCL blob, which
// cloud_io.cpp converts to Cloud.
#include <pcl/PCLPointCloud2.h>

#include <Eigen/Geometry>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "reglab/cloud.hpp"
#include "reglab/errors.hpp"

namespace reglab::io {

// PCD (ascii, binary, binary_compressed), with the header's VIEWPOINT.
struct PcdCloud {
  pcl::PCLPointCloud2 blob;
  Eigen::Vector4f origin = Eigen::Vector4f::Zero();
  Eigen::Quaternionf orientation = Eigen::Quaternionf::Identity();
};
PcdCloud read_pcd(const std::string& path);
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
// Stores v (parsed from text) as a value of a PCL field type at p.
void store_field_value(std::uint8_t* p, std::uint8_t datatype, const char* text);

}  // namespace reglab::io
