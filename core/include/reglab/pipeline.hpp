#pragma once
// A pipeline: preprocess filters -> detector -> descriptor -> aligner -> refiner,
// read from YAML (DESIGN section 5) and validated against the plugins' tables.
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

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
PipelineSpec parse_pipeline(const std::string& yaml_text, const std::string& file_name, Registry& registry,
                            const PipelineLoadOptions& options = {});

struct PairResult {
  Eigen::Isometry3d T_target_source = Eigen::Isometry3d::Identity();
  double fitness = 0, inlier_rmse = 0;
  bool converged = false;
  std::string reason;  // when not converged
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
  Frame frame;  // preprocessed
  Keypoints keypoints;
  Descriptors descriptors;
  double preprocess_s = 0, detect_s = 0, describe_s = 0;
};

class Pipeline {
 public:
  Pipeline(const PipelineSpec& spec, const Registry& registry);
  const PipelineSpec& spec() const { return spec_; }

  // Applies the preprocess filters in order and measures the result's resolution
  // once (frame.resolution). Filters see resolution 0 (their input is measured).
  Frame preprocess(const Frame& frame) const;
  // Detects and describes a preprocessed frame (only when the pipeline has coarse
  // stages). `resolution` > 0 replaces the frame's own: pass the pair's one value.
  PreparedFrame features(const Frame& preprocessed, double resolution = 0) const;
  // preprocess() then features(): one side, computed once, registered against many.
  // A study or sequence passes one `resolution` for all frames that meet in pairs.
  PreparedFrame prepare(const Frame& frame, double resolution = 0) const;
  // Aligns and refines two prepared frames. "Nres" lengths resolve against one
  // value for the pair (pair_resolution of the two frames'). Timings report the
  // preparation of both sides as the longer of the two.
  PairResult register_prepared(const PreparedFrame& source, const PreparedFrame& target,
                               const Eigen::Isometry3d& T_init = Eigen::Isometry3d::Identity()) const;
  // Registers source onto target: both sides preprocessed, the pair's resolution
  // fixed, then features and registration. The sides run concurrently, each on
  // its share of the calling thread's budget (reglab/threads.hpp). `T_init`
  // seeds the refiner when there is no coarse stage (identity otherwise).
  PairResult run(const Frame& source, const Frame& target,
                 const Eigen::Isometry3d& T_init = Eigen::Isometry3d::Identity()) const;

 private:
  PipelineSpec spec_;
  std::vector<std::shared_ptr<Filter>> filters_;
  std::shared_ptr<Detector> detector_;
  std::shared_ptr<Descriptor> descriptor_;
  std::shared_ptr<Aligner> aligner_;
  std::shared_ptr<Refiner> refiner_;
};

}  // namespace reglab
