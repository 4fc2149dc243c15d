// Helpers shared by the cloud readers (formats.hpp).
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>

#include <algorithm>

#include "formats.hpp"
#include "reglab/input_output.hpp"

namespace reglab::io {

bool has_field(const pcl::PCLPointCloud2& c, const std::string& name) {
  return std::any_of(c.fields.begin(), c.fields.end(), [&](const pcl::PCLPointField& f) { return f.name == name; });
}

std::string with_commas(unsigned long long n) {
  std::string s = std::to_string(n);
  for (int i = static_cast<int>(s.size()) - 3; i > 0; i -= 3) s.insert(static_cast<size_t>(i), ",");
  return s;
}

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

bool ascii_number(const char* begin, const char* end) {
  if (begin == end) return false;
  std::string tok(begin, end);
  char* stop = nullptr;
  errno = 0;
  (void)std::strtod(tok.c_str(), &stop);
  return stop == tok.c_str() + tok.size();
}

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

void store_field_value(std::uint8_t* p, std::uint8_t datatype, const char* text) {
  auto put = [p](auto v) { std::memcpy(p, &v, sizeof v); };
  // the checks before let only numbers through; an integer field given a
  // fraction or a value out of its range keeps what strtoll/strtoull give, as C does
  switch (datatype) {
    case pcl::PCLPointField::FLOAT32: return put(std::strtof(text, nullptr));
    case pcl::PCLPointField::FLOAT64: return put(std::strtod(text, nullptr));
    case pcl::PCLPointField::INT8: return put(static_cast<std::int8_t>(std::strtoll(text, nullptr, 10)));
    case pcl::PCLPointField::UINT8: return put(static_cast<std::uint8_t>(std::strtoull(text, nullptr, 10)));
    case pcl::PCLPointField::INT16: return put(static_cast<std::int16_t>(std::strtoll(text, nullptr, 10)));
    case pcl::PCLPointField::UINT16: return put(static_cast<std::uint16_t>(std::strtoull(text, nullptr, 10)));
    case pcl::PCLPointField::INT32: return put(static_cast<std::int32_t>(std::strtoll(text, nullptr, 10)));
    case pcl::PCLPointField::UINT32: return put(static_cast<std::uint32_t>(std::strtoull(text, nullptr, 10)));
    case pcl::PCLPointField::INT64: return put(static_cast<std::int64_t>(std::strtoll(text, nullptr, 10)));
    case pcl::PCLPointField::UINT64: return put(static_cast<std::uint64_t>(std::strtoull(text, nullptr, 10)));
    default: return;
  }
}

}  // namespace reglab::io
