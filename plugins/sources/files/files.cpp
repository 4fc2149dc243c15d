// Frames from PCD / PLY files: a list of paths and/or a glob, in order, with
// optional ground-truth poses (T_world_frame) from a text file.
#include <glob.h>

#include <filesystem>

#include "reglab/plugin.hpp"
#include "reglab/trajectory_io.hpp"
#include "reglab/support/support.hpp"

namespace fs = std::filesystem;

namespace {

class Files : public reglab::Source {
 public:
  explicit Files(const reglab::Params& p) {
    files_ = p.list("paths");
    const std::string pattern = p.str("glob");
    if (!pattern.empty()) {
      glob_t g{};
      const int rc = ::glob(pattern.c_str(), 0, nullptr, &g);
      if (rc == 0)
        for (size_t i = 0; i < g.gl_pathc; ++i) files_.emplace_back(g.gl_pathv[i]);  // glob sorts
      globfree(&g);
      if (rc != 0)
        throw reglab::InputError("files: the glob '" + pattern + "' matches no file", "check the pattern and folder");
    }
    if (files_.empty())
      throw reglab::InputError("files: no input files", "give `paths: [a.pcd, b.pcd]` or `glob: 'scans/*.pcd'`");
    for (const auto& f : files_) {
      std::error_code ec;
      if (!fs::is_regular_file(f, ec)) throw reglab::InputError("no such cloud file", "check the path", {f});
    }
    if (!p.str("poses").empty()) {
      poses_ = reglab::read_trajectory(p.str("poses"));
      if (poses_.size() != files_.size())
        throw reglab::InputError("the poses file has " + std::to_string(poses_.size()) + " poses for " +
                                     std::to_string(files_.size()) + " files",
                                 "give one pose per file, in the same order", {p.str("poses")});
    }
  }

  std::optional<reglab::Frame> next() override {
    if (next_ >= files_.size()) return std::nullopt;
    reglab::Frame f = reglab::load_frame(files_[next_]);
    if (!poses_.empty()) f.T_world_frame = poses_[next_];
    f.timestamp = static_cast<double>(next_);
    ++next_;
    return f;
  }
  std::optional<size_t> size() const override { return files_.size(); }

 private:
  std::vector<std::string> files_;
  std::vector<Eigen::Isometry3d> poses_;
  size_t next_ = 0;
};

}  // namespace

REGLAB_PLUGIN(Files, "files", "1.0.0", "Frames from PCD/PLY files (a list and/or a glob), optional ground-truth poses",
              {reglab::p_list("paths", {}, "cloud files, in order"),
               reglab::p_string("glob", "", "a glob pattern, e.g. scans/*.pcd (sorted)"),
               reglab::p_string("poses", "",
                                "ground-truth T_world_frame per file: 'tx ty tz qx qy qz qw' (TUM) or 16 numbers a line")})
