#pragma once
// Prepared frames shared by the cells of one worker (StudyCache's implementation):
// the raw frames of each data entry, both sides of a pair after the transform and
// preprocessing, their key points, descriptors and pipeline features.
#include <map>
#include <memory>
#include <string>
#include <utility>

#include "reglab/engine/pipeline.hpp"
#include "reglab/engine/study.hpp"
#include "study_internal.hpp"

namespace reglab {

// A cached value and the seconds it took to compute.
template <class T>
using Timed = std::pair<std::shared_ptr<const T>, double>;

struct StudyCache::Impl {
  std::map<std::string, std::vector<Frame>> raw;  // per data entry: frames read from the start
  std::map<std::string, Timed<Frame>> preprocessed;
  std::map<std::string, Timed<Keypoints>> keypoints;
  std::map<std::string, Timed<PreparedFrame>> features;
  std::map<std::string, Timed<Descriptors>> descriptors;
  // per data entry and frame: the raw frame's depth view (null: none), for the free-space check
  std::map<std::string, std::shared_ptr<const DepthView>> views;
  // plugin objects by kind, name and every parameter: one object per distinct
  // configuration serves all the cells of a worker (stateless kinds only: not sources)
  std::map<std::string, std::shared_ptr<PluginObject>> plugins;
};

// The study engine's way into StudyCache (its Impl is private to the engine).
struct StudyCacheAccess {
  static StudyCache::Impl& of(StudyCache& c) { return *c.impl_; }
};

// Both sides of a cell's pair after the transform and preprocessing, at one resolution.
struct PairFrames {
  std::shared_ptr<const Frame> source, target;  // preprocessed; resolution = the pair's
  std::string source_key, target_key;            // cache keys (for features)
  // Ground truth mapping source coordinates into the target: a similarity
  // (rotation, translation, uniform scale about the target's centroid).
  Eigen::Affine3d A_target_source = Eigen::Affine3d::Identity();
  bool rigid = true;  // false for a scale transform
  // `pairs: exact_copy`: the target is the preprocessed source moved by
  // A_target_source point for point (target point i is the image of source point i)
  bool exact_copy = false;
  double preprocess_s = 0;  // the longer side
  double voxel_leaf = 0;    // of the pipeline's voxel_grid filter, 0 without one
  // The cameras' depth views (PreparedFrame::view): the source frame's, and the
  // target's moved with it (an exact copy's is the source camera moved); null
  // when the raw frame has none, and both null when the transform is not rigid.
  std::shared_ptr<const DepthView> source_view, target_view;
};

// Reads, transforms and preprocesses the two frames of `cell` (cached).
PairFrames pair_frames(const StudySpec& spec, const Cell& cell, const PipelineSpec& pipeline,
                       const Registry& registry, StudyCache& cache);

using TimedPair = std::pair<Timed<Keypoints>, Timed<Keypoints>>;
// Key points of both sides (cached on frame, resolution and detector configuration).
// On an exact copy the matching and alignment kinds take the copy's key points as
// the source's moved (`copy_keypoints`, the paper's protocol); repeatability
// detects on the copy (what it measures).
TimedPair keypoints_pair(const PairFrames& pf, const StageSpec& detector, const Registry& registry,
                         StudyCache& cache, bool copy_keypoints = false);
// Descriptors of both sides' key points (cached on frame, resolution, detector and
// descriptor configuration).
std::pair<Timed<Descriptors>, Timed<Descriptors>> descriptors_pair(const PairFrames& pf, const TimedPair& kp,
                                                                   const StageSpec& detector,
                                                                   const StageSpec& descriptor,
                                                                   const Registry& registry, StudyCache& cache);
// Detection and description of both sides through the pipeline (cached).
std::pair<std::shared_ptr<const PreparedFrame>, std::shared_ptr<const PreparedFrame>> features_pair(
    const PairFrames& pf, const Pipeline& pipeline, const Registry& registry, StudyCache& cache);

// Cache key of a pipeline's preprocessing (the sequence kind shares the pair kinds' keys).
std::string preprocess_key(const PipelineSpec& p);
// The metric leaf of the pipeline's first voxel-grid filter with one
// (Filter::voxel_leaf), 0 without one.
double voxel_leaf(const PipelineSpec& p, const Registry& registry);
// The cloud moved by a similarity (normals rotated, the sensor pose moved).
Cloud::Ptr moved_cloud(const Cloud& in, const Eigen::Affine3d& A);
std::vector<Eigen::Vector3f> moved_points(const std::vector<Eigen::Vector3f>& pts, const Eigen::Affine3d& A);

template <class F>
auto timed(F f) {
  const auto t0 = Clock::now();
  auto v = f();
  return std::make_pair(std::move(v), seconds_since(t0));
}

}  // namespace reglab
