#pragma once
// Core data types shared by the core library and every plugin (the plugin ABI).
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <optional>
#include <string>
#include <vector>

#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

namespace reglab {

// Colour and normals travel with the points; missing normals are NaN.
using Point = pcl::PointXYZRGBNormal;
using Cloud = pcl::PointCloud<Point>;

struct CameraIntrinsics {
  double fx = 0, fy = 0, cx = 0, cy = 0;
  int width = 0, height = 0;
  double min_depth = 0, max_depth = 0;  // metres; 0 = unknown
};

struct Frame {
  std::string id;
  Cloud::ConstPtr cloud;  // organized (width x height) when it came from a camera
  std::optional<CameraIntrinsics> intrinsics;
  std::optional<Eigen::Isometry3d> T_world_frame;  // ground truth, when the source knows it
  double timestamp = 0;
  // Metres that "Nres" lengths resolve against (DESIGN 4): measured once after
  // preprocessing, one value for both frames of a pair. 0 = not measured yet
  // (cloud_resolution() then measures the cloud itself).
  double resolution = 0;
};

// Key points are indices into the frame's cloud plus their positions and scores.
struct Keypoints {
  std::vector<int> indices;
  std::vector<Eigen::Vector3f> positions;
  std::vector<float> scores;
  size_t size() const { return indices.size(); }
};

// One column per key point (dim x n). A key point without a usable descriptor
// (invalid local frame, empty neighbourhood) has valid[i] == false; its column is
// zero and never reaches matching.
struct Descriptors {
  Eigen::MatrixXf data;
  std::vector<bool> valid;
  std::string metric = "l2";
  long dim() const { return data.rows(); }
  long size() const { return data.cols(); }
};

struct Correspondence {
  int source = -1, target = -1;  // indices into the key points of each side
  float distance = 0;            // descriptor distance
};

struct FeatureSet {
  const Frame* frame = nullptr;
  const Keypoints* keypoints = nullptr;
  const Descriptors* descriptors = nullptr;
};

struct AlignResult {
  Eigen::Isometry3d T_target_source = Eigen::Isometry3d::Identity();
  std::vector<Correspondence> correspondences, inliers;
  bool converged = false;
  int iterations = 0;
  std::string reason;  // why it did not converge, when it did not
};

// The verdict on a registration (DESIGN 9):
// - ok: the result stands;
// - weak: the result stands, but one named motion is hardly constrained by the
//   data (a slide along a wall, a turn about a cylinder): along it the estimate
//   is about the initial one's. `reglab run` exits 0 with a warning naming the
//   motion, 1 under --strict;
// - failed: not a result (too few correspondences, not converged, fitness below
//   the floor, coarse alignment failed).
// A wrong answer is never ok: weak tells "right as far as the data can say" from
// ok, it does not make a doubtful result good.
enum class Verdict { ok, weak, failed };
inline const char* to_string(Verdict v) {
  switch (v) {
    case Verdict::ok: return "ok";
    case Verdict::weak: return "weak";
    case Verdict::failed: return "failed";
  }
  return "failed";
}

struct RefineResult {
  Eigen::Isometry3d T_target_source = Eigen::Isometry3d::Identity();
  double fitness = 0, inlier_rmse = 0;
  // true exactly when the verdict is ok (the yes/no of callers that accept only
  // ok: loop closures, a sequence's odometry, PCL's hasConverged)
  bool converged = false;
  // ok, weak or failed; ok only with `converged`. A refiner that sets only
  // `converged` (written before verdicts) gives ok or failed: verdict_of() below.
  Verdict verdict = Verdict::failed;
  int iterations = 0;
  std::vector<double> rmse_per_iteration;
  std::string reason;
  // Information matrix of the final correspondences in the (rx, ry, rz, tx, ty, tz)
  // parametrisation of the target frame (Open3D's get_information_matrix): sum over
  // pairs of J^T J with J = [-[q]x | I]. Zero when there were none. Pose graphs
  // weight their edges with it.
  Eigen::Matrix<double, 6, 6> information = Eigen::Matrix<double, 6, 6>::Zero();
  size_t correspondences = 0;  // pairs in the final iteration
  // The conditioning of the final pairs, from refiners that check it (ICP with
  // degeneracy_threshold > 0): the smallest / largest eigenvalue of the
  // point-to-plane normal equations in scaled coordinates, -1 when not checked.
  double degeneracy_ratio = -1;
  // true when that ratio is below the refiner's threshold (and a degeneracy probe,
  // if any, did not clear it): `converged` is then false, `reason` says why, the
  // verdict is weak (failed when the result also fails another check: the fitness
  // floor), and `weakest_motion` is the motion the pairs hardly constrain (a slide
  // along a wall): a unit twist (rx, ry, rz, tx, ty, tz), a left perturbation in
  // the target frame as `information`, and `weakest_motion_words` the same in
  // words ("translation along (0, 1, 0)"). Along it the estimate is about the
  // initial one (`moved_along_weakest_m` says how far it moved, in metres of
  // displacement at the pairs); the other five motions are the data's. A caller
  // with an independent prior for that motion (a sequence's motion model) may
  // complete the result with it.
  bool degenerate = false;
  Eigen::Matrix<double, 6, 1> weakest_motion = Eigen::Matrix<double, 6, 1>::Zero();
  std::string weakest_motion_words;
  // how many motions are below the threshold (weakest_motion is the weakest of
  // them): 1 for a floor and a wall, 3 for a plane within itself; 0 when not degenerate
  int weak_motions = 0;
  double moved_along_weakest_m = 0;
  // with a degeneracy probe (ICP's degeneracy_probe): how far from the result,
  // along the weakest motion, the restarts either side of it ended (the farthest
  // of the two; the first that failed to come back when one did); 0 without a probe
  double degeneracy_probe_m = 0;
};

// A refinement's verdict: ok when it converged, weak when the refiner said so,
// failed otherwise (so a refiner that only sets `converged` is read right).
inline Verdict verdict_of(const RefineResult& r) {
  if (r.converged) return Verdict::ok;
  return r.verdict == Verdict::weak ? Verdict::weak : Verdict::failed;
}

}  // namespace reglab
