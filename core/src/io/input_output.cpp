// reglab/input_output.hpp: the size limits a file may declare before reglab
// allocates for it, and atomic writes (a temporary file beside the target,
// fsync, rename). prepare_output_dir is in output_dir.cpp.
#include "reglab/input_output.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "reglab/errors.hpp"
#include "formats.hpp"

namespace fs = std::filesystem;

namespace reglab {

// ---- size limits -----------------------------------------------------------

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


bool blank_or_comment(std::string& line) {
  if (auto h = line.find('#'); h != std::string::npos) line.resize(h);
  return line.find_first_not_of(" \t\r\n") == std::string::npos;
}

// ---- atomic writes ---------------------------------------------------------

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

namespace io {

void write_atomically(const std::string& path, const std::string& ext,
                      const std::function<void(const std::string& temporary)>& write) {
  const std::string tmp = create_temp_beside(path, ext);
  try {
    write(tmp);
  } catch (const std::exception& e) {
    std::error_code ec;
    fs::remove(tmp, ec);
    throw RuntimeError("could not write " + path + ": " + e.what());
  }
  commit_temp(tmp, path);
}

}  // namespace io

void write_file_atomic(const std::string& path, const std::string& text) {
  io::write_atomically(path, ".tmp", [&](const std::string& tmp) {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    out << text;
    out.flush();
    if (!out) throw RuntimeError("the disk may be full");
  });
}

}  // namespace reglab
