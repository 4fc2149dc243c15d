// prepare_output_dir: the one check every command's -o goes through, so a bad
// output folder gets the same exit-2 message from run, reconstruct, study,
// merge and simulate.
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>

#include "reglab/errors.hpp"
#include "reglab/input_output.hpp"

namespace fs = std::filesystem;

namespace reglab {

namespace {

const char* const kFix = "give a folder you can write to for -o";

// Why `dir` could not be created: the nearest existing ancestor is a file, or
// it does not let us create a folder in it (permission, a read-only or virtual
// file system such as /proc).
std::string why_not_created(const std::string& dir, const std::error_code& ec) {
  std::error_code e;
  fs::path p = fs::absolute(dir, e).parent_path();
  while (!p.empty() && !fs::exists(fs::symlink_status(p, e)) && p != p.parent_path()) p = p.parent_path();
  if (!p.empty() && fs::exists(p, e) && !fs::is_directory(p, e)) return "'" + p.string() + "' is a file, not a folder";
  return "'" + p.string() + "' does not let us create a folder in it: " + ec.message();
}

void check_output_file(const fs::path& p) {
  std::error_code ec;
  const auto ls = fs::symlink_status(p, ec);
  if (fs::is_symlink(ls))
    throw InputError("is a symbolic link; reglab does not write outputs through links",
                     "remove the link, or give another folder for -o", {p.string()});
  if (fs::is_directory(ls))
    throw InputError("is a directory, so the output file cannot be written",
                     "remove or rename that directory, or give another folder for -o", {p.string()});
  if (fs::exists(ls) && !fs::is_regular_file(ls))
    throw InputError("exists and is not a regular file", "remove it, or give another folder for -o", {p.string()});
}

}  // namespace

void prepare_output_dir(const std::string& dir, const std::vector<std::string>& outputs) {
  if (dir.empty()) throw InputError("-o is empty", "give the output folder, e.g. -o out/", {"-o"});
  std::error_code ec;
  const auto st = fs::status(dir, ec);
  if (fs::is_symlink(fs::symlink_status(dir, ec)) && !fs::exists(st))
    throw InputError("is a symbolic link to a missing folder ('" + fs::read_symlink(dir, ec).string() + "')",
                     "create that folder, remove the link, or give another folder for -o", {dir});
  if (fs::exists(st) && !fs::is_directory(st))
    throw InputError("the output path exists and is not a directory", "give a directory for -o", {dir});
  if (!fs::exists(st)) {
    fs::create_directories(dir, ec);
    if (ec) throw InputError("cannot create the output folder: " + why_not_created(dir, ec), kFix, {dir});
  }
  // a probe file tells permission, read-only mounts and quota apart from nothing
  std::string probe = (fs::path(dir) / ".reglab-write-test-XXXXXX").string();
  const int fd = ::mkstemp(probe.data());
  if (fd < 0)
    throw InputError(std::string("cannot write in the output folder (") + std::strerror(errno) + ")", kFix, {dir});
  ::close(fd);
  fs::remove(probe, ec);
  for (const auto& name : outputs) check_output_file(fs::path(dir) / name);
}

}  // namespace reglab
