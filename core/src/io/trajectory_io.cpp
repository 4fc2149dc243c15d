// The one parser of trajectory files (reglab/trajectory_io.hpp): the sources'
// pose files and replay ground truth all read through here, and the fuzz
// targets (tests/fuzz) call it directly.
#include "reglab/trajectory_io.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "reglab/cloud.hpp"
#include "reglab/errors.hpp"
#include "reglab/input_output.hpp"

namespace fs = std::filesystem;

namespace reglab {

namespace {

// Splits a line into numbers; throws at file:line for a token that is not one.
std::vector<double> numbers(const std::string& line, const std::string& file, int no, const std::string& expect) {
  std::istringstream ls(line);
  std::vector<double> v;
  std::string tok;
  while (ls >> tok) {
    char* end = nullptr;
    const double d = std::strtod(tok.c_str(), &end);
    if (end == tok.c_str() || *end != '\0' || !std::isfinite(d))
      throw InputError("malformed line: '" + tok + "' is not a number", expect, {file, no, 0});
    v.push_back(d);
  }
  return v;
}

Eigen::Isometry3d pose_from_tum(const double* v, const std::string& file, int no) {
  Eigen::Quaterniond q(v[6], v[3], v[4], v[5]);
  if (std::abs(q.norm() - 1.0) > 1e-3)
    throw InputError("the quaternion is not unit length (norm " + std::to_string(q.norm()) + ")",
                     "write qx qy qz qw of a unit quaternion", {file, no, 0});
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = q.normalized().toRotationMatrix();
  T.translation() = Eigen::Vector3d(v[0], v[1], v[2]);
  return T;
}


}  // namespace

std::vector<StampedPose> read_tum_trajectory(const std::string& file) {
  check_text_file_size(file);
  std::ifstream in(file);
  if (!in) throw InputError("cannot open the ground-truth file", "check the path", {file});
  std::vector<StampedPose> out;
  std::string line;
  int no = 0;
  const std::string expect = "each line is 'timestamp tx ty tz qx qy qz qw'";
  while (std::getline(in, line)) {
    ++no;
    if (blank_or_comment(line)) continue;
    const auto v = numbers(line, file, no, expect);
    if (v.size() != 8)
      throw InputError("malformed trajectory line: " + std::to_string(v.size()) + " numbers instead of 8", expect,
                       {file, no, 0});
    out.push_back({v[0], pose_from_tum(v.data() + 1, file, no)});
  }
  std::sort(out.begin(), out.end(), [](const StampedPose& a, const StampedPose& b) { return a.t < b.t; });
  return out;
}

// Redwood / Open3D .log: "id id n" then four rows of the 4x4 T_world_frame.
std::vector<std::pair<int, Eigen::Isometry3d>> read_redwood_log(const std::string& file) {
  check_text_file_size(file);
  std::ifstream in(file);
  if (!in) throw InputError("cannot open the trajectory", "check the path", {file});
  std::vector<std::pair<int, Eigen::Isometry3d>> out;
  std::string line;
  int no = 0;
  while (std::getline(in, line)) {
    ++no;
    if (blank_or_comment(line)) continue;
    const auto head = numbers(line, file, no, "a .log entry starts with three integers, then 4 rows of 4 numbers");
    // frame ids are ints: a larger number would not convert (found by fuzz_trajectory)
    if (head.size() != 3 || head[0] != std::floor(head[0]) || std::abs(head[0]) > 2147483647.0)
      throw InputError("malformed trajectory line: expected three integers (frame ids) starting an entry",
                       "a .log entry is a line 'i j n' followed by 4 rows of 4 numbers", {file, no, 0});
    Eigen::Matrix4d m;
    for (int r = 0; r < 4; ++r) {
      if (!std::getline(in, line))
        throw InputError("the trajectory ends inside an entry", "each entry has 4 matrix rows", {file, no + 1, 0});
      ++no;
      const auto row = numbers(line, file, no, "a matrix row has 4 numbers");
      if (row.size() != 4)
        throw InputError("malformed trajectory line: a matrix row has " + std::to_string(row.size()) +
                             " numbers instead of 4",
                         "each entry is 'i j n' then 4 rows of 4 numbers", {file, no, 0});
      for (int c = 0; c < 4; ++c) m(r, c) = row[static_cast<size_t>(c)];
    }
    out.emplace_back(static_cast<int>(head[0]), to_isometry(m, file + ":" + std::to_string(no - 3)));
  }
  return out;
}

std::vector<Eigen::Isometry3d> read_trajectory(const std::string& file) {
  std::error_code ec;
  if (!fs::is_regular_file(file, ec)) throw InputError("no such trajectory file", "check the path", {file});
  check_text_file_size(file);
  std::vector<Eigen::Isometry3d> out;
  std::string ext = fs::path(file).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (ext == ".log") {
    for (auto& [_, T] : read_redwood_log(file)) out.push_back(T);
    return out;
  }
  std::ifstream in(file);
  std::string line;
  int no = 0;
  const std::string expect = "write 'timestamp tx ty tz qx qy qz qw', 'tx ty tz qx qy qz qw' or 16 numbers a line";
  while (std::getline(in, line)) {
    ++no;
    if (blank_or_comment(line)) continue;
    const auto v = numbers(line, file, no, expect);
    if (v.size() == 7 || v.size() == 8) {
      out.push_back(pose_from_tum(v.data() + (v.size() - 7), file, no));
    } else if (v.size() == 16) {
      Eigen::Matrix4d m;
      for (int r = 0; r < 4; ++r)
        for (int c = 0; c < 4; ++c) m(r, c) = v[static_cast<size_t>(4 * r + c)];
      out.push_back(to_isometry(m, file + ":" + std::to_string(no)));
    } else {
      throw InputError("malformed trajectory line: " + std::to_string(v.size()) + " numbers", expect, {file, no, 0});
    }
  }
  return out;
}

}  // namespace reglab
