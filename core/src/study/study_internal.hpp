#pragma once
// Internals of the study engine shared by its files: the kind extension point,
// the frame cache, the SQLite store, hashing.
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "reglab/study.hpp"

struct sqlite3;

namespace reglab {

std::string hash_hex(const std::string& text);
unsigned long long mix_seed(unsigned long long a, const std::string& b);
Kind kind_of_stage(const std::string& stage);
// {plugin, params} with every parameter's value as text (cell configs, the manifest)
nlohmann::json stage_json(const StageSpec& s);

// ---- prepared frames, shared by the cells of one worker ---------------------

// Both sides of a cell's pair after the transform and preprocessing, at one resolution.
struct PairFrames {
  std::shared_ptr<const Frame> source, target;  // preprocessed; resolution = the pair's
  std::string source_key, target_key;            // cache keys (for features)
  // Ground truth mapping source coordinates into the target: a similarity
  // (rotation, translation, uniform scale about the target's centroid).
  Eigen::Affine3d A_target_source = Eigen::Affine3d::Identity();
  bool rigid = true;  // false for a scale transform
  double preprocess_s = 0;  // the longer side
  double voxel_leaf = 0;    // of the pipeline's voxel_grid filter, 0 without one
};

struct StudyCache::Impl {
  struct Raw {
    std::vector<Frame> frames;  // read from the start, kept for the cells that share them
  };
  std::map<std::string, Raw> raw;  // per data entry
  // key -> (value, seconds it took to compute)
  std::map<std::string, std::pair<std::shared_ptr<const Frame>, double>> preprocessed;
  std::map<std::string, std::pair<std::shared_ptr<const Keypoints>, double>> keypoints;
  std::map<std::string, std::pair<std::shared_ptr<const PreparedFrame>, double>> features;
  std::map<std::string, std::pair<std::shared_ptr<const Descriptors>, double>> descriptors;
  // plugin objects by kind, name and every parameter: one object per distinct
  // configuration serves all the cells of a worker (stateless kinds only: not sources)
  std::map<std::string, std::shared_ptr<PluginObject>> plugins;
};

// Reads, transforms and preprocesses the two frames of `cell` (cached).
PairFrames pair_frames(const StudySpec& spec, const Cell& cell, const PipelineSpec& pipeline,
                       const Registry& registry, StudyCache& cache);

// ---- kinds -------------------------------------------------------------------

struct CellInput {
  const StudySpec& spec;
  const ExperimentSpec& experiment;
  const Cell& cell;
  const PipelineSpec& pipeline;  // with the sweep value and the cell seed applied
  const Registry& registry;
  StudyCache& cache;
};

// One experiment kind. A new kind is a class like these plus one line in the
// table of kinds.cpp; spec parsing, cells, the store, workers, shards and merge
// need nothing else. figure_* tell the report how to draw it.
class StudyKind {
 public:
  virtual ~StudyKind() = default;
  virtual std::string name() const = 0;
  // which pipeline stages make a cell of this kind different (the others are not
  // part of its id, so e.g. repeatability cells do not multiply over refiners)
  virtual bool uses_stage(const std::string& stage) const = 0;
  // InputError (with the experiment's location) for what the kind cannot run
  virtual void validate(const ExperimentSpec& e, const StudySpec& study, const std::string& file) const = 0;
  // kind parameters that enter every cell's id
  virtual nlohmann::json config(const ExperimentSpec& e) const = 0;
  // A dimension of the cross-product the kind adds (label, config entering the
  // cell id); one unlabelled variant with a null config = no extra dimension, and
  // then the cell ids are those of a kind without the hook.
  struct Variant {
    std::string label;
    nlohmann::json config;
  };
  virtual std::vector<Variant> variants(const ExperimentSpec&) const { return {{"", nullptr}}; }
  // rough seconds of one cell on a 2-core machine (for `reglab validate`)
  virtual double estimate_seconds(const StudySpec& spec, const Cell& cell) const = 0;
  virtual CellResult run(const CellInput& in) const = 0;
  // the figure: metric on y, its label, and the x label ("" = the sweep)
  virtual std::string figure_metric() const = 0;
  virtual std::string figure_ylabel() const = 0;
  virtual std::string figure_xlabel(const std::string& sweep_parameter) const = 0;
};

const StudyKind* find_kind(const std::string& name);
std::vector<std::string> kind_names();

// ---- the store ---------------------------------------------------------------

class Store {
 public:
  // Opens or creates `file`. A new store records the study hash and the plan (all
  // cell ids of this study, also other shards'); an existing one must match it.
  // A damaged file, or one that is not SQLite, is an InputError naming it.
  Store(const std::string& file, bool create);
  ~Store();
  Store(const Store&) = delete;
  Store& operator=(const Store&) = delete;

  std::string meta(const std::string& key) const;  // "" when absent
  void set_meta(const std::string& key, const std::string& value);
  void set_plan(const std::vector<Cell>& cells);
  std::vector<std::string> plan() const;
  std::vector<std::string> finished_ids() const;
  // One transaction: the cell, its rows and timings (exactly once: the id is the key).
  void put(const Cell& cell, const CellResult& result);
  std::vector<StoredCell> cells() const;

 private:
  void exec(const std::string& sql) const;
  bool has_column(const std::string& table, const std::string& column) const;
  std::string integrity_problem() const;  // PRAGMA quick_check's first complaint, "" when sound
  void create_tables();
  sqlite3* db_ = nullptr;
  std::string file_;
};

// ---- outputs -----------------------------------------------------------------

// The registrations' verdicts (CellResult::verdict) over the cells that ran, of
// one experiment ("" = all): `unrecorded` counts alignment cells stored before
// verdicts were (a resumed or merged older store); other kinds have none.
struct VerdictCounts {
  size_t ok = 0, weak = 0, failed = 0, unrecorded = 0;
  size_t recorded() const { return ok + weak + failed; }
};
VerdictCounts count_verdicts(const std::vector<StoredCell>& cells, const std::string& experiment = "");

void write_csv(const std::vector<StoredCell>& cells, const std::string& study, const std::string& file);
void write_figures_and_report(const std::vector<StoredCell>& cells, const nlohmann::json& manifest,
                              const std::string& dir);
nlohmann::json cell_to_json(const Cell& c);
Cell cell_from_json(const nlohmann::json& j);
nlohmann::json result_to_json(const CellResult& r);
CellResult result_from_json(const nlohmann::json& j);

}  // namespace reglab
