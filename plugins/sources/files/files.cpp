// Frames from PCD / PLY files: a list of paths and/or a glob, in order, with
// optional ground-truth poses (T_world_frame) from a text file.
#include <glob.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "reglab/plugin.hpp"
#include "reglab/support/support.hpp"

namespace fs = std::filesystem;

namespace {

// One pose per non-empty, non-comment line: "tx ty tz qx qy qz qw" (TUM, with
// or without a leading timestamp) or 16 numbers of a row-major 4x4 matrix.
std::vector<Eigen::Isometry3d> read_poses(const std::string& file) {
  std::ifstream in(file);
  if (!in) throw reglab::InputError("cannot open the poses file", "check the `poses` path", {file});
  std::vector<Eigen::Isometry3d> poses;
  std::string line;
  int no = 0;
  while (std::getline(in, line)) {
    ++no;
    if (auto h = line.find('#'); h != std::string::npos) line.resize(h);
    std::istringstream ls(line);
    std::vector<double> v;
    std::string tok;
    while (ls >> tok) {
      char* end = nullptr;
      const double d = std::strtod(tok.c_str(), &end);
      if (*end != '\0' || !std::isfinite(d))
        throw reglab::InputError("'" + tok + "' is not a number", "each pose line holds numbers only", {file, no, 0});
      v.push_back(d);
    }
    if (v.empty()) continue;
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    if (v.size() == 7 || v.size() == 8) {
      const size_t o = v.size() - 7;
      Eigen::Quaterniond q(v[o + 6], v[o + 3], v[o + 4], v[o + 5]);
      if (std::abs(q.norm() - 1.0) > 1e-3)
        throw reglab::InputError("the quaternion is not unit length (norm " + std::to_string(q.norm()) + ")",
                                 "write qx qy qz qw of a unit quaternion", {file, no, 0});
      T.linear() = q.normalized().toRotationMatrix();
      T.translation() = Eigen::Vector3d(v[o], v[o + 1], v[o + 2]);
    } else if (v.size() == 16) {
      Eigen::Matrix4d m;
      for (int r = 0; r < 4; ++r)
        for (int c = 0; c < 4; ++c) m(r, c) = v[static_cast<size_t>(r * 4 + c)];
      T = reglab::to_isometry(m, file + ":" + std::to_string(no));
    } else {
      throw reglab::InputError("a pose line has " + std::to_string(v.size()) + " numbers",
                               "write 'tx ty tz qx qy qz qw' (optionally after a timestamp) or 16 numbers of a 4x4 matrix",
                               {file, no, 0});
    }
    poses.push_back(T);
  }
  return poses;
}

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
      poses_ = read_poses(p.str("poses"));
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
