#pragma once
// A pipeline: preprocess filters -> detector -> descriptor -> aligner -> refiner,
// read from YAML (DESIGN section 5) and validated against the plugins' tables.
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "reglab/engine/free_space.hpp"
#include "reglab/registry.hpp"

namespace reglab {

struct StageSpec {
  std::string plugin;
  Params params;
  Location where;
};

struct PipelineSpec {
  std::string file;
  std::string name;
  std::vector<StageSpec> preprocess;
  // Applied after `preprocess` to make the cloud the coarse stages (detector,
  // descriptor, aligner) see; the refiner registers the `preprocess` output.
  // Empty: the coarse stages see the preprocessed cloud itself.
  std::vector<StageSpec> coarse_preprocess;
  std::optional<StageSpec> detector, descriptor, aligner, refiner;
  std::vector<std::string> plugin_paths;  // only honoured with allow_plugin_paths
};

struct PipelineLoadOptions {
  bool allow_plugin_paths = false;  // --allow-pipeline-plugin-paths
};

// Parses and validates a pipeline file. Every problem is an InputError with
// file:line:column. Plugin paths the file declares are added to `registry`
// (only when allowed) before plugin names are resolved.
PipelineSpec load_pipeline(const std::string& file, Registry& registry, const PipelineLoadOptions& options = {});
// pipelines/default.yaml as built into the library, and that pipeline parsed.
const char* default_pipeline_yaml();
PipelineSpec load_default_pipeline(Registry& registry);
constexpr const char* kDefaultPipelineName = "pipelines/default.yaml (built in)";
PipelineSpec parse_pipeline(const std::string& yaml_text, const std::string& file_name, Registry& registry,
                            const PipelineLoadOptions& options = {});

struct PairResult {
  Eigen::Isometry3d T_target_source = Eigen::Isometry3d::Identity();
  double fitness = 0, inlier_rmse = 0;
  // ok, weak or failed (DESIGN 9, reglab/types.hpp): failed when a side has too
  // few points, the coarse alignment failed or the refinement failed; weak when
  // the refinement is weak; ok otherwise. `converged` is verdict == ok.
  Verdict verdict = Verdict::failed;
  bool converged = false;
  std::string reason;  // when not ok: why it failed, or which motion is weak and why
  // weak: the motion the registration hardly constrains, in words ("translation
  // along (0.02, 1, 0)") and as a unit twist (rx, ry, rz, tx, ty, tz) in the
  // target frame (RefineResult::weakest_motion); empty and zero otherwise
  std::string weak_motion;
  Eigen::Matrix<double, 6, 1> weak_twist = Eigen::Matrix<double, 6, 1>::Zero();
  int weak_motions = 0;  // how many motions are that weak (RefineResult::weak_motions; >= 1 when weak)
  // The larger fraction of one frame's registered points in the other camera's
  // free space (reglab/engine/free_space.hpp); -1 when neither frame has a depth
  // view or the pair failed before. Above kFreeSpaceMaxFraction the verdict is failed.
  double free_space_violation = -1;
  bool free_space_failed = false;  // the free-space check made the verdict failed
  // stage name -> seconds, in order; source and target are prepared concurrently, so
  // preprocess/detect/describe report the longer of the two sides
  std::vector<std::pair<std::string, double>> timings_s;
  Frame source, target;                                   // after preprocessing
  size_t source_keypoints = 0, target_keypoints = 0;
  std::optional<AlignResult> align;
  std::optional<RefineResult> refine;
};

// One side of a pair after preprocessing, detection and description: computed
// once, it can be registered against many others (a study's transforms, a sequence).
struct PreparedFrame {
  Frame frame;   // preprocessed: what the refiner registers
  Frame coarse;  // what detector, descriptor and aligner see (frame after coarse_preprocess)
  Keypoints keypoints;  // indices into coarse.cloud
  Descriptors descriptors;
  double preprocess_s = 0, detect_s = 0, describe_s = 0;
  // The camera's depth image of the frame before preprocessing (depth_view of the
  // organized raw cloud), null when it has none: the free-space check's evidence.
  std::shared_ptr<const DepthView> view;
};

class Pipeline {
 public:
  Pipeline(const PipelineSpec& spec, const Registry& registry);
  const PipelineSpec& spec() const { return spec_; }
  // The refiner this pipeline built, null without one (its interface's queries).
  const Refiner* refiner() const { return refiner_.get(); }
  // The metric leaf of the first preprocess filter that answers Filter::voxel_leaf
  // with one in metres, 0 when none does (the study's default tau and overlap).
  double voxel_leaf() const;

  // Applies the preprocess filters in order and measures the result's resolution
  // once (frame.resolution). Filters see resolution 0 (their input is measured).
  Frame preprocess(const Frame& frame) const;
  // Applies `coarse_preprocess` to a preprocessed frame and measures the result's
  // resolution; the frame itself when the pipeline has none.
  Frame coarsen(const Frame& preprocessed) const;
  // Coarsens, detects and describes a preprocessed frame (detect/describe only when
  // the pipeline has coarse stages). `resolution` / `coarse_resolution` > 0 replace
  // the measured values of the dense / coarse frame: pass the pair's one value.
  PreparedFrame features(const Frame& preprocessed, double resolution = 0, double coarse_resolution = 0) const;
  // preprocess() then features(): one side, computed once, registered against many.
  // Keeps the raw frame's depth view (PreparedFrame::view).
  // A study or sequence passes one value for all frames that meet in pairs.
  PreparedFrame prepare(const Frame& frame, double resolution = 0, double coarse_resolution = 0) const;
  // Aligns and refines two prepared frames. "Nres" lengths resolve against one
  // value for the pair (pair_resolution of the two frames'). Timings report the
  // preparation of both sides as the longer of the two.
  PairResult register_prepared(const PreparedFrame& source, const PreparedFrame& target,
                               const Eigen::Isometry3d& T_init = Eigen::Isometry3d::Identity()) const;
  // Registers source onto target: both sides preprocessed, the pair's resolution
  // fixed, then features and registration. The sides run concurrently, each on
  // its share of the calling thread's budget (reglab/threads.hpp). `T_init`
  // seeds the refiner when there is no coarse stage (identity otherwise). A side
  // with fewer than 6 points after preprocessing (3 without a refiner) fails the
  // pair at once (verdict failed, the reason naming the side).
  PairResult run(const Frame& source, const Frame& target,
                 const Eigen::Isometry3d& T_init = Eigen::Isometry3d::Identity()) const;
  // run() on frames the caller gives up: each side's raw cloud is let go once
  // that side is preprocessed (freed when nothing else holds it), so the later
  // stages reuse its memory instead of faulting in fresh pages. The same result.
  // `reglab run` without -o: a room pair's peak memory 93 -> 75 MB (1 thread).
  PairResult run(Frame&& source, Frame&& target,
                 const Eigen::Isometry3d& T_init = Eigen::Isometry3d::Identity()) const;

 private:
  PipelineSpec spec_;
  // run(); `give_up_source` / `give_up_target` (the same frames, or null): their
  // clouds are reset once preprocessed
  PairResult run_frames(const Frame& source, const Frame& target, const Eigen::Isometry3d& T_init,
                        Frame* give_up_source, Frame* give_up_target) const;
  // detect + describe on `coarse` (already coarsened, resolutions final)
  PreparedFrame detect_describe(Frame dense, Frame coarse) const;
  // A failed result when a side has too few points to register; reason "" otherwise.
  PairResult too_few_points(const Frame& source, const Frame& target) const;
  std::vector<std::shared_ptr<Filter>> filters_, coarse_filters_;
  // Each stage's parameter table from the registry, whoever built the spec (a YAML
  // file or the study engine): "Nres" is range-checked once the resolution is known.
  std::vector<ParamTable> filter_tables_, coarse_filter_tables_;
  ParamTable detector_table_, descriptor_table_, aligner_table_, refiner_table_;
  std::shared_ptr<Detector> detector_;
  std::shared_ptr<Descriptor> descriptor_;
  std::shared_ptr<Aligner> aligner_;
  std::shared_ptr<Refiner> refiner_;
};

}  // namespace reglab
