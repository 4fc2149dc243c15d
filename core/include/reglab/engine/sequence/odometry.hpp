#pragma once
// Odometry: each view registered onto the previous view (frame-to-frame, the
// paper's protocol) or onto the running voxel model (frame-to-model), with the
// motion prior's fallback rules, behind one interface returning a step result.
#include <Eigen/Geometry>
#include <memory>
#include <optional>
#include <string>

#include "reglab/engine/pipeline.hpp"
#include "reglab/engine/sequence/motion_prior.hpp"
#include "reglab/engine/sequence/options.hpp"
#include "reglab/engine/sequence/pipelines.hpp"
#include "reglab/engine/sequence/pose_graph.hpp"
#include "reglab/engine/sequence/voxel_model.hpp"

namespace reglab {

// One view's odometry.
struct OdometryStep {
  Eigen::Isometry3d T_previous_view = Eigen::Isometry3d::Identity();  // the constant-velocity guess when it failed
  bool registered = false;
  std::string reason;  // ViewRecord::reason: why it failed, or how the fallback rules registered it
  bool coarse_fallback = false;  // ViewRecord::coarse_fallback
  bool degenerate = false;       // ViewRecord::degenerate
  double coarse_vs_guess_m = 0, coarse_vs_guess_deg = 0;
  double fitness = 0, inlier_rmse = 0;
  double free_space_violation = -1;  // ViewRecord::free_space_violation
  double align_s = 0, refine_s = 0;  // the registrations' stage seconds, summed
  // previous -> this view: information from the registration (along a motion the
  // prior fixed, only a degeneracy_ratio share of it), or a weak guess edge
  PoseGraphEdge edge;
};

class Odometry {
 public:
  virtual ~Odometry() = default;
  // View 0 at its pose; it becomes the previous view.
  virtual void start(PreparedFrame first, const Eigen::Isometry3d& T_world_first) = 0;
  // Registers view `prior.view`, which then becomes the previous view.
  virtual OdometryStep step(PreparedFrame view, const MotionPrior& prior) = 0;
  // the last view started or stepped
  const PreparedFrame& latest() const { return previous_; }
  void release() { previous_ = {}; }

 protected:
  Odometry(const SequencePipelines& pipelines, const SequenceOptions& options, double resolution, double max_corr)
      : pipelines_(pipelines), o_(options), resolution_(resolution), max_corr_(max_corr) {}
  // The step's record from the registration `r` (none: `reason` says why) that
  // gave `rel`, and its edge; `free_motion` (in the previous view's frame) is the
  // motion the prior fixed.
  OdometryStep conclude(OdometryStep s, const std::optional<PairResult>& r, std::string reason,
                        const std::optional<Eigen::Matrix<double, 6, 1>>& free_motion, const PreparedFrame& view,
                        const MotionPrior& prior, bool information_from_refiner);

  const SequencePipelines& pipelines_;
  const SequenceOptions& o_;
  double resolution_, max_corr_;
  PreparedFrame previous_;
  double last_fitness_ = 0;  // of the last registered view: the yardstick of the coarse recheck
};

// Each view onto the previous one: with coarse odometry, the coarse result is
// checked against the refiner alone from the constant-velocity guess
// (needs_recheck, guess_wins); a degenerate result the prior completes registers.
class FrameToFrameOdometry : public Odometry {
 public:
  FrameToFrameOdometry(const SequencePipelines& pipelines, const SequenceOptions& options, double resolution,
                       double max_corr)
      : Odometry(pipelines, options, resolution, max_corr) {}
  void start(PreparedFrame first, const Eigen::Isometry3d& T_world_first) override;
  OdometryStep step(PreparedFrame view, const MotionPrior& prior) override;
};

// Each view onto the part of the running voxel model it can see at its predicted
// pose (the coarse result onto the previous view, else the guess), refined alone.
class FrameToModelOdometry : public Odometry {
 public:
  FrameToModelOdometry(const SequencePipelines& pipelines, const SequenceOptions& options, double resolution,
                       double max_corr)
      : Odometry(pipelines, options, resolution, max_corr), model_(options.model_voxel_m) {}
  void start(PreparedFrame first, const Eigen::Isometry3d& T_world_first) override;
  OdometryStep step(PreparedFrame view, const MotionPrior& prior) override;
  const VoxelModel& model() const { return model_; }

 private:
  VoxelModel model_;
};

// options.odometry's kind. `options` and `pipelines` must outlive it.
std::unique_ptr<Odometry> make_odometry(const SequencePipelines& pipelines, const SequenceOptions& options,
                                        double resolution, double max_corr);

}  // namespace reglab
