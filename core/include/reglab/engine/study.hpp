#pragma once
// Declarative studies (DESIGN section 6): a YAML file names data, transforms, a
// matrix of plugin choices, a sweep and an experiment kind; the engine expands
// the cross-product into cells, runs them in worker processes, stores results in
// SQLite (exactly-once, resumable) and writes results.csv, manifest.json,
// figures/ and report.md.
//
// Adding a kind: one file under core/src/study/kinds/ (see core/src/study/kind.hpp):
// a class derived from StudyKind that parses its own options, says which data
// shapes it runs, runs a cell, names its figure metric and writes its report
// section and findings, registered by a REGLAB_STUDY_KIND line in that file. The
// `sequence` kind (experiment 4, reglab/engine/sequence.hpp) is one such class: a data
// entry with `pairs: sequence` is one whole sequence, each cell runs the sequence
// module over it (frames preprocessed once per worker and shared by the cells)
// and returns rows "cumulative_error" over x = view index (odometry alone, i.e.
// without loop closure) and "cumulative_error_loop" (after the pose graph), plus
// ATE, RPE and final drift of both; a kind may add a dimension of its own to the
// cross-product (StudyKind::variants: the sequence kind's `coarse: [true, false]`).
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "reglab/engine/pipeline.hpp"
#include "reglab/registry.hpp"

namespace reglab {

// ---- the study file ----------------------------------------------------------

// One geometric change applied to the target of a pair (DESIGN 6: the target is a
// transformed copy of the source, preprocessed after the transform).
struct TransformSpec {
  enum class Type { None, Rotate, Translate, Scale } type = Type::None;
  Eigen::Vector3d axis = Eigen::Vector3d::UnitX();  // rotate
  double degrees = 0;                               // rotate
  double distance_m = 0;                            // translate: length of the seeded random direction
  double factor = 1;                                // scale
  std::string label;                                // "rotate x 5deg", "translate 0.5m", "scale 1.25", "none"
  Location where;
};

struct DataEntry {
  std::string id;      // "kinect2#0": plugin name and position in the file
  std::string label;   // for tables and figures: "kinect2 neighbours", "files moved_copy"
  StageSpec source;    // source plugin and its validated parameters
  // moved_copy: each frame against a copy moved first and preprocessed after (a
  //   voxel grid resamples it; a match is correct within tau);
  // exact_copy: the paper's protocol, the copy is the preprocessed frame moved point
  //   for point (the copy's key points are the source's moved, a match is correct
  //   when it pairs a key point with its own image);
  // sequence: the frames in order are one multi-view sequence (kind `sequence`)
  enum class Pairs { Neighbours, MovedCopy, Sequence, ExactCopy } pairs = Pairs::MovedCopy;
  size_t max_pairs = 0;  // neighbours, sequence: first N pairs (N + 1 frames; 0 = all); copies: first N frames
  size_t frames = 0;     // how many frames the source is read for (set at expansion)
  Location where;
};

struct SweepSpec {
  std::string stage, param;  // "descriptor", "radius"
  std::vector<std::string> values;  // parameter text per step, e.g. "0.005", in SI units
  std::vector<double> xs;           // the same in SI (metres, radians, plain numbers)
  Location where;
  std::string path() const { return stage + "." + param; }
};

// The options a kind reads from its experiment (`eps` of repeatability, `tau` of
// matching, `coarse`, `loop_closure`, `odometry` of sequence): each kind's own
// type, defined in its file under core/src/study/kinds/.
struct KindOptions {
  virtual ~KindOptions() = default;
};

struct ExperimentSpec {
  std::string name;  // the study name for single-experiment files
  std::string kind;
  std::vector<TransformSpec> transforms;
  std::vector<PipelineSpec> pipelines;  // the expanded matrix
  std::optional<SweepSpec> sweep;
  std::vector<size_t> data;  // indices into StudySpec::data
  int repeats = 1;
  std::shared_ptr<const KindOptions> options;  // parsed by the kind, never null after parsing
  Location where;
};

struct StudySpec {
  std::string file, name;
  std::string text;  // the file as read (stored in the manifest)
  unsigned long long seed = 0;
  std::vector<DataEntry> data;
  std::vector<ExperimentSpec> experiments;
};

// Parses and validates a study file completely (every problem an InputError with
// file:line:column) before anything runs.
StudySpec load_study(const std::string& file, Registry& registry);
StudySpec parse_study(const std::string& yaml_text, const std::string& file, Registry& registry);
// True when the YAML text has a top-level `study:` key (validate tells studies from pipelines).
bool is_study_text(const std::string& yaml_text);

// ---- cells -----------------------------------------------------------------

struct Cell {
  std::string id;  // 16 hex digits: hash of `config`
  size_t index = 0;  // position in expansion order
  size_t experiment = 0, data = 0, transform = 0, pipeline = 0, sweep = 0;
  size_t variant = 0;  // the kind's own dimension (StudyKind::variants), 0 for kinds without one
  int repeat = 0;
  size_t source_frame = 0, target_frame = 0;
  unsigned long long seed = 0;  // from the study seed and the id
  std::string config;           // canonical JSON of the fully resolved cell
  // labels for the tidy columns
  std::string experiment_name, kind, dataset, frame, transform_label, detector, descriptor, aligner, refiner,
      parameter;
  std::string variant_label;  // "coarse" / "no coarse" for the sequence kind, "" otherwise
  std::optional<double> x;  // sweep value (SI)
};

std::vector<Cell> expand_cells(const StudySpec& spec);
// Hash of the study (all cell ids in order): shards of one study share it.
std::string study_hash(const std::vector<Cell>& cells);
// The pipeline a cell runs: the experiment's matrix entry with the sweep value and the cell seed applied.
PipelineSpec cell_pipeline(const StudySpec& spec, const Cell& cell, const Registry& registry);
// Deterministic slice I of N: the cells ordered by data entry, pair, transform
// label and index (the cells that share a worker's cached frames, key points and
// descriptors stay together), cut into N consecutive runs of n/N cells, in that order.
std::vector<Cell> shard_cells(const std::vector<Cell>& cells, int shard, int shards);

// Seconds per cell of each kind, measured on this 2-core machine (validate's estimate).
double estimate_seconds(const StudySpec& spec, const std::vector<Cell>& cells);

// ---- results ---------------------------------------------------------------

struct ResultRow {
  std::string metric;
  std::optional<double> x;  // the curve's abscissa (eps, sweep value); none for scalars
  double value = 0;
};

struct CellResult {
  bool ok = false;     // the cell ran (false: an exception or a signal)
  std::string reason;  // when not ok: exception text or the signal name
  // the registration's verdict in a cell that registers a pair (alignment):
  // "ok", "weak" or "failed" (DESIGN 9); "" for kinds without one and for cells
  // stored before verdicts were recorded
  std::string verdict;
  double seconds = 0;
  long peak_rss_kb = 0;
  std::vector<ResultRow> rows;
  std::vector<std::pair<std::string, double>> timings_s;
};

// A finished cell as stored.
struct StoredCell {
  Cell cell;
  CellResult result;
};

// ---- running ---------------------------------------------------------------

struct StudyProgress {
  size_t done = 0, failed = 0, total = 0, skipped = 0;
  double elapsed_s = 0, eta_s = 0;
  std::string last;  // the cell that just finished ("" for the start line)
  bool last_failed = false;
};

struct StudyOptions {
  std::string output;
  int jobs = 1;
  bool resume = false;
  int shard = 0, shards = 1;
  std::function<void(const StudyProgress&)> progress;  // called in the parent process
  // Polled in the parent at least every 0.2 s while cells run: true stops the study
  // as a kill would (workers killed, the finished cells kept in the store, so
  // --resume continues it) and run_study throws StudyStopped. An embedding
  // application's Ctrl-C (the Python module's KeyboardInterrupt).
  std::function<bool()> stop;
};

// What run_study throws when StudyOptions::stop said so: no outputs but the store.
class StudyStopped : public RuntimeError {
 public:
  StudyStopped(size_t finished, size_t total);
  size_t finished() const { return finished_; }

 private:
  size_t finished_ = 0;
};

struct StudySummary {
  size_t cells = 0, ok = 0, failed = 0, skipped = 0;
  size_t stored_ok = 0;  // ok cells in the store afterwards, resumed ones included
  double wall_s = 0;
};

// Runs (a shard of) a study into options.output: results.sqlite, results.csv,
// manifest.json, figures/, report.md. Cells run in forked worker processes.
StudySummary run_study(const StudySpec& spec, const Registry& registry, const StudyOptions& options);

// Runs one cell in this process (the workers call it; tests use it directly).
// `cache` keeps prepared frames between calls; pass the same object for cells of one study.
class StudyCache {
 public:
  StudyCache();
  ~StudyCache();
  StudyCache(const StudyCache&) = delete;
  StudyCache& operator=(const StudyCache&) = delete;

 private:
  friend struct StudyCacheAccess;  // the study engine's own sources (core/src/study/frames.hpp)
  struct Impl;
  std::unique_ptr<Impl> impl_;
};
CellResult run_cell(const StudySpec& spec, const Cell& cell, const Registry& registry, StudyCache& cache);

// Joins shard outputs into `output`: refuses other studies (hash), conflicting
// duplicates and missing cells (InputError naming them), then writes the outputs.
StudySummary merge_studies(const std::vector<std::string>& inputs, const std::string& output,
                           const Registry& registry);

// Reads every finished cell of a results.sqlite.
std::vector<StoredCell> read_results(const std::string& sqlite_file);
// The study name a results.sqlite records ("" when it records none).
std::string read_study_name(const std::string& sqlite_file);

// One tidy row of results.csv (DESIGN 6): an ok cell x metric x sweep value.
// `parameter` is "eps" for repeatability curves, the swept parameter's path for
// sweeps, "" for scalars (x empty).
struct TidyRow {
  std::string study, cell, dataset, frame, transform, detector, descriptor, aligner, refiner, parameter;
  std::optional<double> x;
  std::string metric;
  double value = 0, seconds = 0;
  std::string experiment, kind;
  int repeat = 0;
  std::string verdict;  // the cell's registration verdict (ok / weak / failed), empty when not recorded
};
// The rows results.csv holds, in its order (failed cells have none: their
// reasons are in manifest.json).
std::vector<TidyRow> tidy_rows(const std::vector<StoredCell>& cells, const std::string& study);

// ---- aggregation (what figures and the report show) -------------------------

// One curve: mean over cells of `metric` against x, for one (experiment, dataset,
// transform, series) group. series = detector[-descriptor][-aligner][-refiner]
// by kind (the aligner only when it is not ransac, the paper's, which every paper
// series shares), then the variant label ("iss3d-shot-icp_point_to_plane coarse").
struct Curve {
  std::string experiment, kind, dataset, transform, series, metric;
  std::vector<double> x, mean;
  std::vector<double> sd;  // sample standard deviation over those cells (0 for one cell)
  std::vector<size_t> n;   // cells averaged at each x
};
// Groups rows into curves (mean at each x over data pairs and repeats); rows
// without x are ignored. Failed cells never contribute.
std::vector<Curve> aggregate_curves(const std::vector<StoredCell>& cells, const std::string& metric);
std::string series_of(const Cell& cell);

// One line of the report's reference table.
struct Finding {
  std::string claim, paper, ours, verdict;  // verdict: "holds", "does not hold", "not measured"
  std::string dataset;  // the dataset it was measured on ("" for findings about none)
  std::string what;     // the claim without its "[dataset] " prefix
  std::string kind;     // the kind that measured it
};
std::vector<Finding> reference_findings(const std::vector<StoredCell>& cells);

// The paper's protocol beside ours (DESIGN 6): for every finding measured on an
// `exact_copy` dataset and on a `moved_copy` dataset of the same source, the
// paper's number, ours under each, a verdict for each and, where the verdicts
// differ, one sentence on why.
struct ProtocolFinding {
  std::string source;  // the two datasets: "capture exact / capture moved"
  std::string what, paper;
  std::string exact, exact_verdict;  // "" / "not measured" when only one protocol measured it
  std::string moved, moved_verdict;
  std::string why;  // "" when the verdicts agree
};
std::vector<ProtocolFinding> protocol_findings(const std::vector<StoredCell>& cells);

// Which method wins where (the alignment kind's report): for every (experiment,
// dataset, transform) of an alignment experiment with two or more series, the
// series with the highest recall (the mean of the cells' success: RRE < 15 deg
// and RTE < 30 cm, registration_success), ties broken by the lower mean RTE, and
// the runner-up.
// Failed cells never count. Ordered by experiment, dataset, transform.
struct Winner {
  std::string experiment, dataset, transform;
  std::string series, runner_up;
  double recall = 0, rte_m = 0;                      // the winner's
  double runner_up_recall = 0, runner_up_rte_m = 0;  // the runner-up's
  size_t series_compared = 0;
  bool tie = false;  // equal recall, mean RTEs under 0.1 mm apart
};
std::vector<Winner> alignment_winners(const std::vector<StoredCell>& cells);

// Which configuration wins a sequence experiment (the sequence kind's report): for
// every (experiment, dataset) with two or more series, the series with the fewest
// failed views (mean `failures` of its cells), ties broken by the lower mean ATE
// RMSE: by odometry alone (`ate_rmse_m`), or with `loop` after loop closure
// (`ate_rmse_m_loop`, over the series that ran it), and the runner-up. Failed
// cells never count. Ordered by experiment, dataset.
struct SequenceWinner {
  std::string experiment, dataset;
  std::string series, runner_up;
  double failures = 0, ate_m = 0;                      // the winner's means
  double runner_up_failures = 0, runner_up_ate_m = 0;  // the runner-up's
  size_t series_compared = 0;
  bool tie = false;  // equal failures, mean ATEs under 0.1 mm apart
};
std::vector<SequenceWinner> sequence_winners(const std::vector<StoredCell>& cells, bool loop);

}  // namespace reglab
