#include "reglab/engine/sequence/up_axis.hpp"

#include <Eigen/Eigenvalues>
#include <cmath>

#include "reglab/cloud.hpp"
#include "reglab/nearest.hpp"

namespace reglab {

namespace {

constexpr double kHorizontalDeg = 25;  // a surface this close to level counts as horizontal
constexpr double kLevelDeg = 8;        // the second pass: this close to the first mean
constexpr size_t kSamples = 20000;     // model points whose surface normal is estimated
constexpr int kNeighbours = 16;

// The mean of the sample points' surface normals (PCA of their neighbours) that lie
// within kHorizontalDeg of `guess`, each turned to agree with it, then of those
// within kLevelDeg of that mean (sloped surfaces and noisy normals left out);
// false when fewer than a tenth of the samples are horizontal surfaces.
bool horizontal_surfaces(const Cloud& model, const Eigen::Vector3d& guess, Eigen::Vector3d& up, size_t& count) {
  const NearestNeighbours index(model);
  std::vector<Eigen::Vector3f> samples;
  const size_t step = std::max<size_t>(1, model.size() / kSamples);
  for (size_t i = 0; i < model.size(); i += step)
    if (is_finite(model[i])) samples.push_back(model[i].getVector3fMap());
  if (samples.size() < 100) return false;
  const auto hoods = index.neighbours(samples, 0, kNeighbours);
  std::vector<Eigen::Vector3d> normals;
  normals.reserve(hoods.size());
  for (const auto& hood : hoods) {
    if (hood.size() < 5) continue;
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (const int j : hood) mean += model[static_cast<size_t>(j)].getVector3fMap().cast<double>();
    mean /= static_cast<double>(hood.size());
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
    for (const int j : hood) {
      const Eigen::Vector3d d = model[static_cast<size_t>(j)].getVector3fMap().cast<double>() - mean;
      cov += d * d.transpose();
    }
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
    normals.push_back(eig.eigenvectors().col(0));  // the smallest eigenvalue's: the surface normal
  }
  // the normals within `deg` of `axis`, turned to agree with it: their sum and count
  auto near = [&](const Eigen::Vector3d& axis, double deg, Eigen::Vector3d& sum) {
    const double cos_max = std::cos(deg * M_PI / 180);
    sum.setZero();
    size_t n = 0;
    for (Eigen::Vector3d v : normals) {
      if (v.dot(axis) < 0) v = -v;
      if (v.dot(axis) < cos_max) continue;
      sum += v;
      ++n;
    }
    return n;
  };
  Eigen::Vector3d sum;
  count = near(guess, kHorizontalDeg, sum);
  if (count * 10 < samples.size() || sum.norm() == 0) return false;
  const Eigen::Vector3d first = sum.normalized();
  if (near(first, kLevelDeg, sum) == 0 || sum.norm() == 0) return false;
  up = sum.normalized();
  return true;
}

}  // namespace

UpAxis estimate_up(const std::vector<Eigen::Isometry3d>& camera_poses, const Cloud* model) {
  UpAxis u;
  Eigen::Vector3d cameras = Eigen::Vector3d::Zero();
  for (const auto& T : camera_poses) cameras += -T.linear().col(1);
  const bool upright = !camera_poses.empty() && cameras.norm() >= 0.5 * static_cast<double>(camera_poses.size());
  const Eigen::Vector3d guess = upright ? Eigen::Vector3d(cameras.normalized()) : Eigen::Vector3d::UnitZ();
  u.up = guess;
  u.source = upright ? "the cameras' mean -y" : "+z (the cameras disagree on up)";
  Eigen::Vector3d surfaces;
  size_t count = 0;
  if (model && model->size() >= 100 && horizontal_surfaces(*model, guess, surfaces, count)) {
    u.up = surfaces;
    u.source = "horizontal surfaces (" + std::to_string(count) + " samples) near " + u.source;
  }
  return u;
}

}  // namespace reglab
