// results.sqlite: the store of record. WAL mode and one transaction per finished
// cell make a kill -9 at any moment lose at most the cells still running, never
// a row of a committed one; the cell id as primary key makes commits exactly-once.
#include <sqlite3.h>

#include <cmath>
#include <optional>
#include <type_traits>

#include "study_internal.hpp"

using nlohmann::json;

namespace reglab {

namespace {

class Statement {
 public:
  Statement(sqlite3* db, const std::string& sql) : db_(db) {
    if (sqlite3_prepare_v2(db, sql.c_str(), -1, &st_, nullptr) != SQLITE_OK)
      throw RuntimeError(std::string("results store: ") + sqlite3_errmsg(db) + " in: " + sql);
  }
  ~Statement() { sqlite3_finalize(st_); }
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;
  void bind(int i, const std::string& s) { sqlite3_bind_text(st_, i, s.c_str(), -1, SQLITE_TRANSIENT); }
  void bind(int i, double v) {
    if (std::isfinite(v)) sqlite3_bind_double(st_, i, v);
    else sqlite3_bind_null(st_, i);  // SQLite has no NaN: NULL, read back as NaN
  }
  void bind(int i, long long v) { sqlite3_bind_int64(st_, i, v); }
  void bind_null(int i) { sqlite3_bind_null(st_, i); }
  void bind(int i, std::optional<double> v) {
    if (v) bind(i, *v);
    else sqlite3_bind_null(st_, i);
  }
  bool step() {
    const int rc = sqlite3_step(st_);
    if (rc == SQLITE_ROW) return true;
    if (rc == SQLITE_DONE) return false;
    throw RuntimeError(std::string("results store: ") + sqlite3_errmsg(db_));
  }
  void reset() {
    sqlite3_reset(st_);
    sqlite3_clear_bindings(st_);
  }
  std::string text(int i) const {
    const auto* t = sqlite3_column_text(st_, i);
    return t ? reinterpret_cast<const char*>(t) : "";
  }
  double real(int i) const {
    return sqlite3_column_type(st_, i) == SQLITE_NULL ? std::nan("") : sqlite3_column_double(st_, i);
  }
  std::optional<double> opt(int i) const {
    if (sqlite3_column_type(st_, i) == SQLITE_NULL) return std::nullopt;
    return sqlite3_column_double(st_, i);
  }
  long long integer(int i) const { return sqlite3_column_int64(st_, i); }

 private:
  sqlite3* db_;
  sqlite3_stmt* st_ = nullptr;
};

}  // namespace

Store::Store(const std::string& file, bool create) : file_(file) {
  const int flags = SQLITE_OPEN_READWRITE | (create ? SQLITE_OPEN_CREATE : 0);
  if (sqlite3_open_v2(file.c_str(), &db_, flags, nullptr) != SQLITE_OK) {
    const std::string msg = db_ ? sqlite3_errmsg(db_) : "out of memory";
    sqlite3_close(db_);
    db_ = nullptr;
    throw InputError("cannot open results store: " + msg, "give a study output directory", {file});
  }
  sqlite3_busy_timeout(db_, 10000);
  // SQLite's own text ("file is not a database", "malformed") names no file and no way out
  if (const std::string problem = integrity_problem(); !problem.empty()) {
    sqlite3_close(db_);
    db_ = nullptr;
    throw InputError("is damaged or not a study's results store (SQLite: " + problem + ")",
                     "restore it from a copy, or run the study (or that shard) again into a new -o folder", {file});
  }
  create_tables();
}

// A truncated or overwritten store fails only when a page is read, perhaps
// after the study ran for hours: look at every page now. "" when sound.
std::string Store::integrity_problem() const {
  sqlite3_stmt* st = nullptr;
  if (sqlite3_prepare_v2(db_, "PRAGMA quick_check", -1, &st, nullptr) != SQLITE_OK) return sqlite3_errmsg(db_);
  std::string problem;
  int rc = 0;
  while ((rc = sqlite3_step(st)) == SQLITE_ROW) {
    const auto* t = sqlite3_column_text(st, 0);
    const std::string row = t ? reinterpret_cast<const char*>(t) : "";
    if (row != "ok" && problem.empty()) problem = row;
  }
  if (rc != SQLITE_DONE && problem.empty()) problem = sqlite3_errmsg(db_);
  sqlite3_finalize(st);
  return problem;
}

void Store::create_tables() {
  exec("PRAGMA journal_mode=WAL");
  exec("PRAGMA synchronous=NORMAL");  // WAL + NORMAL: durable against a killed process
  exec("CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)");
  exec("CREATE TABLE IF NOT EXISTS plan (id TEXT PRIMARY KEY, idx INTEGER NOT NULL)");
  exec("CREATE TABLE IF NOT EXISTS cells (id TEXT PRIMARY KEY, idx INTEGER NOT NULL, status TEXT NOT NULL, "
       "reason TEXT, seconds REAL, peak_rss_kb INTEGER, cell TEXT NOT NULL)");
  exec("CREATE TABLE IF NOT EXISTS rows (cell TEXT NOT NULL REFERENCES cells(id), n INTEGER NOT NULL, "
       "metric TEXT NOT NULL, x REAL, value REAL, PRIMARY KEY (cell, n))");
  exec("CREATE TABLE IF NOT EXISTS timings (cell TEXT NOT NULL REFERENCES cells(id), stage TEXT NOT NULL, "
       "seconds REAL, PRIMARY KEY (cell, stage))");
  // the verdict column came after the first stores: add it to one written
  // before (its cells keep NULL, read back as ""), so --resume and merge take it
  if (!has_column("cells", "verdict")) exec("ALTER TABLE cells ADD COLUMN verdict TEXT");
}

bool Store::has_column(const std::string& table, const std::string& column) const {
  Statement st(db_, "SELECT count(*) FROM pragma_table_info(?) WHERE name = ?");
  st.bind(1, table);
  st.bind(2, column);
  return st.step() && st.integer(0) > 0;
}

Store::~Store() { sqlite3_close(db_); }

void Store::exec(const std::string& sql) const {
  char* err = nullptr;
  if (sqlite3_exec(db_, sql.c_str(), nullptr, nullptr, &err) != SQLITE_OK) {
    const std::string msg = err ? err : "?";
    sqlite3_free(err);
    throw RuntimeError("results store " + file_ + ": " + msg);
  }
}

std::string Store::meta(const std::string& key) const {
  Statement st(db_, "SELECT value FROM meta WHERE key = ?");
  st.bind(1, key);
  return st.step() ? st.text(0) : "";
}

void Store::set_meta(const std::string& key, const std::string& value) {
  Statement st(db_, "INSERT OR REPLACE INTO meta (key, value) VALUES (?, ?)");
  st.bind(1, key);
  st.bind(2, value);
  st.step();
}

void Store::set_plan(const std::vector<Cell>& cells) {
  exec("BEGIN");
  Statement st(db_, "INSERT OR IGNORE INTO plan (id, idx) VALUES (?, ?)");
  for (const Cell& c : cells) {
    st.bind(1, c.id);
    st.bind(2, static_cast<long long>(c.index));
    st.step();
    st.reset();
  }
  exec("COMMIT");
}

std::vector<std::string> Store::plan() const {
  std::vector<std::string> out;
  Statement st(db_, "SELECT id FROM plan ORDER BY idx");
  while (st.step()) out.push_back(st.text(0));
  return out;
}

std::vector<std::string> Store::finished_ids() const {
  std::vector<std::string> out;
  Statement st(db_, "SELECT id FROM cells ORDER BY idx");
  while (st.step()) out.push_back(st.text(0));
  return out;
}

void Store::put(const Cell& cell, const CellResult& r) {
  exec("BEGIN IMMEDIATE");
  try {
    {
      Statement st(db_,
                   "INSERT INTO cells (id, idx, status, reason, seconds, peak_rss_kb, cell, verdict) "
                   "VALUES (?,?,?,?,?,?,?,?)");
      st.bind(1, cell.id);
      st.bind(2, static_cast<long long>(cell.index));
      st.bind(3, std::string(r.ok ? "ok" : "failed"));
      st.bind(4, r.reason);
      st.bind(5, r.seconds);
      st.bind(6, static_cast<long long>(r.peak_rss_kb));
      st.bind(7, cell_to_json(cell).dump());
      if (r.verdict.empty()) st.bind_null(8);
      else st.bind(8, r.verdict);
      st.step();
    }
    Statement rows(db_, "INSERT INTO rows (cell, n, metric, x, value) VALUES (?,?,?,?,?)");
    for (size_t i = 0; i < r.rows.size(); ++i) {
      rows.bind(1, cell.id);
      rows.bind(2, static_cast<long long>(i));
      rows.bind(3, r.rows[i].metric);
      rows.bind(4, r.rows[i].x);
      rows.bind(5, r.rows[i].value);
      rows.step();
      rows.reset();
    }
    Statement tim(db_, "INSERT OR REPLACE INTO timings (cell, stage, seconds) VALUES (?,?,?)");
    for (const auto& [stage, s] : r.timings_s) {
      tim.bind(1, cell.id);
      tim.bind(2, stage);
      tim.bind(3, s);
      tim.step();
      tim.reset();
    }
    exec("COMMIT");
  } catch (...) {
    exec("ROLLBACK");
    throw;
  }
}

std::vector<StoredCell> Store::cells() const {
  std::vector<StoredCell> out;
  std::map<std::string, size_t> at;
  {
    Statement st(db_, "SELECT id, status, reason, seconds, peak_rss_kb, cell, verdict FROM cells ORDER BY idx");
    while (st.step()) {
      StoredCell s;
      s.cell = cell_from_json(json::parse(st.text(5)));
      s.result.ok = st.text(1) == "ok";
      s.result.reason = st.text(2);
      s.result.verdict = st.text(6);  // NULL (before verdicts, kinds without one): ""
      s.result.seconds = st.real(3);
      s.result.peak_rss_kb = static_cast<long>(st.integer(4));
      at[s.cell.id] = out.size();
      out.push_back(std::move(s));
    }
  }
  {
    Statement st(db_, "SELECT cell, metric, x, value FROM rows ORDER BY cell, n");
    while (st.step()) out[at.at(st.text(0))].result.rows.push_back({st.text(1), st.opt(2), st.real(3)});
  }
  {
    Statement st(db_, "SELECT cell, stage, seconds FROM timings ORDER BY cell, rowid");
    while (st.step()) out[at.at(st.text(0))].result.timings_s.emplace_back(st.text(1), st.real(2));
  }
  return out;
}

std::vector<StoredCell> read_results(const std::string& file) { return Store(file, false).cells(); }
std::string read_study_name(const std::string& file) { return Store(file, false).meta("study"); }

// ---- JSON forms (worker messages, the store's cell column) ------------------

namespace {

// Every field of a Cell under its JSON key, for both directions (the worker
// messages and the store's cell column): f(key, member, required). Stores written
// before kinds had variants have neither variant key.
template <class C, class F>
void cell_fields(C& c, F&& f) {
  f("id", c.id, true);
  f("index", c.index, true);
  f("experiment", c.experiment, true);
  f("data", c.data, true);
  f("transform", c.transform, true);
  f("pipeline", c.pipeline, true);
  f("sweep", c.sweep, true);
  f("repeat", c.repeat, true);
  f("source_frame", c.source_frame, true);
  f("target_frame", c.target_frame, true);
  f("seed", c.seed, true);
  f("config", c.config, true);
  f("experiment_name", c.experiment_name, true);
  f("kind", c.kind, true);
  f("dataset", c.dataset, true);
  f("frame", c.frame, true);
  f("transform_label", c.transform_label, true);
  f("detector", c.detector, true);
  f("descriptor", c.descriptor, true);
  f("aligner", c.aligner, true);
  f("refiner", c.refiner, true);
  f("parameter", c.parameter, true);
  f("variant", c.variant, false);
  f("variant_label", c.variant_label, false);
  f("x", c.x, true);  // null when the cell has no sweep value
}

template <class T>
struct is_optional : std::false_type {};
template <class T>
struct is_optional<std::optional<T>> : std::true_type {};

}  // namespace

json cell_to_json(const Cell& c) {
  json j = json::object();
  cell_fields(c, [&](const char* key, const auto& v, bool) {
    using T = std::decay_t<decltype(v)>;
    if constexpr (is_optional<T>::value) j[key] = v ? json(*v) : json(nullptr);
    else j[key] = v;
  });
  return j;
}

Cell cell_from_json(const json& j) {
  Cell c;
  cell_fields(c, [&](const char* key, auto& v, bool required) {
    using T = std::decay_t<decltype(v)>;
    if (!required && !j.contains(key)) return;
    const json& value = j.at(key);  // throws for a missing required key
    if constexpr (is_optional<T>::value) {
      if (!value.is_null()) v = value.get<typename T::value_type>();
    } else {
      v = value.get<T>();
    }
  });
  return c;
}

json result_to_json(const CellResult& r) {
  json rows = json::array();
  for (const auto& row : r.rows)
    rows.push_back({row.metric, row.x ? json(*row.x) : json(nullptr),
                    std::isfinite(row.value) ? json(row.value) : json(nullptr)});
  json t = json::array();
  for (const auto& [s, v] : r.timings_s) t.push_back({s, v});
  return {{"ok", r.ok},   {"reason", r.reason}, {"verdict", r.verdict}, {"seconds", r.seconds},
          {"peak_rss_kb", r.peak_rss_kb}, {"rows", rows}, {"timings", t}};
}

CellResult result_from_json(const json& j) {
  CellResult r;
  r.ok = j.at("ok");
  r.reason = j.at("reason");
  r.verdict = j.value("verdict", std::string());
  r.seconds = j.at("seconds");
  r.peak_rss_kb = j.at("peak_rss_kb");
  for (const auto& row : j.at("rows")) {
    ResultRow rr;
    rr.metric = row.at(0);
    if (!row.at(1).is_null()) rr.x = row.at(1).get<double>();
    rr.value = row.at(2).is_null() ? std::nan("") : row.at(2).get<double>();
    r.rows.push_back(rr);
  }
  for (const auto& t : j.at("timings")) r.timings_s.emplace_back(t.at(0).get<std::string>(), t.at(1).get<double>());
  return r;
}

}  // namespace reglab
