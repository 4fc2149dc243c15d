#include "reglab/errors.hpp"
#include "reglab/input_output.hpp"

#include <cstdlib>
#include <filesystem>

namespace reglab {

std::string Location::str() const {
  if (file.empty()) return {};
  std::string s = file;
  if (line > 0) {
    s += ":" + std::to_string(line);
    if (column > 0) s += ":" + std::to_string(column);
  }
  return s;
}

static std::string compose(const std::string& message, const std::string& fix, const Location& where) {
  std::string s;
  const std::string at = where.str();
  if (!at.empty()) s += at + ": ";
  s += message;
  if (!fix.empty()) s += "\n  fix: " + fix;
  return s;
}

InputError::InputError(const std::string& message, const std::string& fix, Location where)
    : std::runtime_error(compose(message, fix, where)), message_(message), fix_(fix), where_(std::move(where)) {}

namespace {

std::uint64_t env_limit(const char* name, std::uint64_t fallback) {
  const char* v = std::getenv(name);
  if (!v || !*v) return fallback;
  char* end = nullptr;
  const unsigned long long n = std::strtoull(v, &end, 10);
  // a malformed override keeps the default rather than disabling the check
  return (*end == '\0' && n > 0) ? n : fallback;
}

InputLimits& limits_storage() {
  static InputLimits limits = [] {
    InputLimits l;
    l.max_points = env_limit("REGLAB_MAX_POINTS", l.max_points);
    l.max_cloud_bytes = env_limit("REGLAB_MAX_CLOUD_BYTES", l.max_cloud_bytes);
    l.max_yaml_bytes = env_limit("REGLAB_MAX_YAML_BYTES", l.max_yaml_bytes);
    l.max_text_bytes = env_limit("REGLAB_MAX_TEXT_BYTES", l.max_text_bytes);
    l.max_frame_index = env_limit("REGLAB_MAX_FRAME_INDEX", l.max_frame_index);
    l.max_image_pixels = env_limit("REGLAB_MAX_IMAGE_PIXELS", l.max_image_pixels);
    return l;
  }();
  return limits;
}

}  // namespace

const InputLimits& input_limits() { return limits_storage(); }
void set_input_limits(const InputLimits& limits) { limits_storage() = limits; }

void check_text_file_size(const std::string& file) {
  std::error_code ec;
  const auto size = std::filesystem::file_size(file, ec);
  if (!ec && size > input_limits().max_text_bytes)
    throw InputError("is " + std::to_string(size) + " bytes, over the text-file limit of " +
                         std::to_string(input_limits().max_text_bytes),
                     "check that this is the right file (raise REGLAB_MAX_TEXT_BYTES if it really is one)", {file});
}

}  // namespace reglab
