#pragma once
// Replay of recorded RGB-D sequences: TUM RGB-D, Redwood / Open3D, iai_kinect2
// recordings and folders of organized PCD files; and the recorder that writes
// frames in a layout replay (and TUM / Open3D tools) read back.
#include <optional>
#include <string>
#include <vector>

#include "reglab/types.hpp"
#include "trajectory_io.hpp"

namespace reglab::kinect2 {

struct ReplayOptions {
  std::string path;
  std::string format = "auto";      // auto, tum, redwood, iai_kinect2, pcd
  std::string intrinsics;           // YAML file; "" = <path>/intrinsics.yaml when present
  std::string camera = "auto";      // auto (by image size), kinect2, primesense
  double depth_scale = 0;           // depth units per metre; 0 = the format's default
  double max_time_difference = 0.02;  // seconds, for TUM associations
  bool skip_unmatched = false;      // drop TUM frames without a match instead of failing
  std::string trajectory;           // poses file overriding the folder's own
};

class Replay {
 public:
  explicit Replay(const ReplayOptions& options);
  size_t size() const { return items_.size(); }
  const std::string& format() const { return format_; }
  Frame frame(size_t index) const;

  struct Item {
    std::string id, depth, colour, cloud;
    double timestamp = 0;
    std::optional<Eigen::Isometry3d> pose;
  };

 private:
  void open_tum();
  void open_redwood();
  void open_iai();
  void open_pcd();
  void assign_poses_by_order(const std::string& file);
  CameraIntrinsics intrinsics_for(int width, int height, const std::string& file) const;

  ReplayOptions options_;
  std::string format_;
  double scale_ = 1000;
  std::optional<CameraIntrinsics> yaml_intrinsics_;
  std::vector<Item> items_;
};

// Writes frames as <dir>/{rgb,depth,cloud}/NNNNNN.{png,png,pcd} plus rgb.txt,
// depth.txt, groundtruth.txt (TUM), trajectory.log (Redwood) and intrinsics.yaml.
class Recorder {
 public:
  Recorder(const std::string& dir, const CameraIntrinsics& K);
  void write(const Frame& frame);
  static constexpr double kDepthScale = 5000;  // TUM convention: 0.2 mm steps, up to 13 m

 private:
  void write_intrinsics(const CameraIntrinsics& K) const;
  std::string dir_;
  CameraIntrinsics K_;
  int count_ = 0;
};

}  // namespace reglab::kinect2
