#pragma once
// Internals of the study engine shared by its files: the SQLite store, hashing,
// the outputs, the JSON forms of cells and results. The kind extension point is
// kind.hpp, the frame cache frames.hpp.
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "reglab/engine/study.hpp"
#include "../clock.hpp"

struct sqlite3;

namespace reglab {

using timing::Clock;  // ../clock.hpp: the engines' one clock
using timing::seconds_since;

std::string hash_hex(const std::string& text);
unsigned long long mix_seed(unsigned long long a, const std::string& b);
Kind kind_of_stage(const std::string& stage);
// {plugin, params} with every parameter's value as text (cell configs, the manifest)
nlohmann::json stage_json(const StageSpec& s);
nlohmann::json transform_json(const TransformSpec& t);  // the transform as the cell config holds it
// The seed of a cell's random translation direction: from what the cell id hashes
// (the data source, the moved frame, the transform, the repeat), not from the data
// entry's position in the file, so one cell id always means one motion.
unsigned long long motion_seed(unsigned long long study_seed, const DataEntry& d, size_t target_frame,
                               const TransformSpec& t, int repeat);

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
void add_verdict(VerdictCounts& v, const StoredCell& s);
VerdictCounts count_verdicts(const std::vector<StoredCell>& cells, const std::string& experiment = "");

void write_csv(const std::vector<StoredCell>& cells, const std::string& study, const std::string& file);
void write_figures_and_report(const std::vector<StoredCell>& cells, const nlohmann::json& manifest,
                              const std::string& dir);
nlohmann::json cell_to_json(const Cell& c);
Cell cell_from_json(const nlohmann::json& j);
nlohmann::json result_to_json(const CellResult& r);
CellResult result_from_json(const nlohmann::json& j);

}  // namespace reglab
