// reglab/transform_io.hpp: one rigid 4x4 matrix from a text file.
#include "reglab/transform_io.hpp"

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <vector>

#include "reglab/errors.hpp"
#include "reglab/input_output.hpp"
#include "formats.hpp"

namespace fs = std::filesystem;

namespace reglab {

Eigen::Isometry3d to_isometry(const Eigen::Matrix4d& m, const std::string& what) {
  const Eigen::Matrix3d R = m.topLeftCorner<3, 3>();
  const double orth = (R.transpose() * R - Eigen::Matrix3d::Identity()).norm();
  if (!m.allFinite() || orth > 1e-3 || std::abs(R.determinant() - 1.0) > 1e-3 ||
      (m.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).norm() > 1e-9)
    throw InputError("is not a rigid transform (rotation part not orthonormal, or last row not 0 0 0 1)",
                     "give a 4x4 rigid transform, row-major", {what});
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  // re-orthonormalise so small rounding in the file does not propagate
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(R, Eigen::ComputeFullU | Eigen::ComputeFullV);
  T.linear() = svd.matrixU() * svd.matrixV().transpose();
  T.translation() = m.topRightCorner<3, 1>();
  return T;
}

Eigen::Isometry3d load_transform(const std::string& path) {
  std::ifstream in(path);
  std::error_code ec;
  if (!fs::exists(path, ec)) throw InputError("no such file", "give a text file with a 4x4 matrix", {path});
  if (fs::is_directory(path, ec)) throw InputError("is a directory", "give a text file with a 4x4 matrix", {path});
  if (!in) throw InputError("cannot be opened", "check its permissions", {path});
  // 16 numbers and comments: a file over the text limit is not a transform
  if (fs::file_size(path, ec) > input_limits().max_text_bytes)
    throw InputError("is " + io::with_commas(fs::file_size(path, ec)) + " bytes, not a 4x4 matrix file",
                     "give a text file with a 4x4 matrix (raise REGLAB_MAX_TEXT_BYTES if it really is one)", {path});
  std::vector<double> v;
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (blank_or_comment(line)) continue;
    std::replace(line.begin(), line.end(), ',', ' ');
    std::istringstream ls(line);
    std::string tok;
    while (ls >> tok) {
      char* end = nullptr;
      const double d = std::strtod(tok.c_str(), &end);
      if (*end != '\0' || !std::isfinite(d))
        throw InputError("'" + tok + "' is not a number", "write 16 numbers, a 4x4 matrix row by row",
                         {path, line_no, 0});
      v.push_back(d);
    }
  }
  if (v.size() != 16)
    throw InputError("expected 16 numbers (a 4x4 matrix), found " + std::to_string(v.size()),
                     "write the matrix row by row, 4 numbers per line", {path});
  Eigen::Matrix4d m;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m(r, c) = v[r * 4 + c];
  return to_isometry(m, path);
}

}  // namespace reglab
