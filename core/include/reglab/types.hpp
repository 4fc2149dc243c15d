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

struct RefineResult {
  Eigen::Isometry3d T_target_source = Eigen::Isometry3d::Identity();
  double fitness = 0, inlier_rmse = 0;
  bool converged = false;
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
  // true when that ratio is below the refiner's threshold: `converged` is then
  // false, `reason` says why, and `weakest_motion` is the motion the pairs hardly
  // constrain (a slide along a wall): a unit twist (rx, ry, rz, tx, ty, tz), a left
  // perturbation in the target frame as `information`. Along it the estimate is
  // about the initial one (`moved_along_weakest_m` says how far it moved, in metres
  // of displacement at the pairs); the other five motions are the data's. A caller
  // with an independent prior for that motion (a sequence's motion model) may use
  // the result; anyone else should not.
  bool degenerate = false;
  Eigen::Matrix<double, 6, 1> weakest_motion = Eigen::Matrix<double, 6, 1>::Zero();
  double moved_along_weakest_m = 0;
  // with a degeneracy probe (ICP's degeneracy_probe): how far from the result,
  // along the weakest motion, the restarts either side of it ended (the farthest
  // of the two; the first that failed to come back when one did); 0 without a probe
  double degeneracy_probe_m = 0;
};

}  // namespace reglab
