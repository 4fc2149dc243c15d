// Running a study: a pool of forked worker processes (forked after the plugins
// are loaded), the parent the only writer of the store. A worker that dies (a
// plugin's segfault or abort) fails its cell with the signal's name and is
// replaced; the study goes on.
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <spdlog/spdlog.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <functional>
#include <set>
#include <thread>

#include "reglab/input_output.hpp"
#include "reglab/threads.hpp"
#include "study_internal.hpp"

#ifndef REGLAB_VERSION
#define REGLAB_VERSION "unknown"
#endif
#ifndef REGLAB_GIT_REVISION
#define REGLAB_GIT_REVISION "unknown"
#endif

namespace fs = std::filesystem;
using nlohmann::json;

namespace reglab {

namespace {

bool write_all(int fd, const void* data, size_t n) {
  const char* p = static_cast<const char*>(data);
  while (n > 0) {
    const ssize_t w = ::write(fd, p, n);
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) return false;
    p += w;
    n -= static_cast<size_t>(w);
  }
  return true;
}

bool read_all(int fd, void* data, size_t n) {
  char* p = static_cast<char*>(data);
  while (n > 0) {
    const ssize_t r = ::read(fd, p, n);
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) return false;
    p += r;
    n -= static_cast<size_t>(r);
  }
  return true;
}

std::string signal_name(int sig) {
  const char* abbrev = sigabbrev_np(sig);
  return abbrev ? std::string("SIG") + abbrev : "signal " + std::to_string(sig);
}

struct Worker {
  pid_t pid = -1;
  int to = -1, from = -1;  // command pipe (parent writes), result pipe (parent reads)
  long cell = -1;          // index into `pending` being run, -1 idle
  std::string group;       // data/pair/transform of its last cell: cells of one group share frames
};

[[noreturn]] void worker_main(int in, int out, const StudySpec& spec, const std::vector<Cell>& cells,
                              const Registry& registry, int threads) {
  // die with the parent: a kill -9 of the study must not leave workers computing
  prctl(PR_SET_PDEATHSIG, SIGKILL);
  signal(SIGPIPE, SIG_DFL);
  // Ctrl-C reaches the whole process group: the parent decides (the CLI dies and
  // takes its workers along, an embedding application stops them through
  // StudyOptions::stop); a worker killed by it would record its cell as failed
  signal(SIGINT, SIG_IGN);
  set_process_thread_budget(threads);
  StudyCache cache;
  for (;;) {
    uint32_t i = 0;
    if (!read_all(in, &i, sizeof i)) _exit(0);
    const CellResult r = run_cell(spec, cells.at(i), registry, cache);
    const std::string msg = result_to_json(r).dump();
    const uint64_t n = msg.size();
    if (!write_all(out, &n, sizeof n) || !write_all(out, msg.data(), msg.size())) _exit(1);
  }
}

Worker spawn(const StudySpec& spec, const std::vector<Cell>& cells, const Registry& registry, int threads,
             const std::vector<Worker>& others) {
  int a[2], b[2];
  if (pipe(a) != 0 || pipe(b) != 0) throw RuntimeError(std::string("pipe: ") + std::strerror(errno));
  std::fflush(nullptr);
  const pid_t pid = fork();
  if (pid < 0) throw RuntimeError(std::string("fork: ") + std::strerror(errno));
  if (pid == 0) {
    ::close(a[1]);
    ::close(b[0]);
    for (const Worker& w : others) {
      if (w.to >= 0) ::close(w.to);
      if (w.from >= 0) ::close(w.from);
    }
    worker_main(a[0], b[1], spec, cells, registry, threads);
  }
  ::close(a[0]);
  ::close(b[1]);
  fcntl(a[1], F_SETFD, FD_CLOEXEC);
  fcntl(b[0], F_SETFD, FD_CLOEXEC);
  Worker w;
  w.pid = pid;
  w.to = a[1];
  w.from = b[0];
  return w;
}

// Kills and reaps the workers still running when run_study leaves early (an
// exception, a stop): without it they would wait for commands forever.
struct WorkerReaper {
  std::vector<Worker>& workers;
  ~WorkerReaper() {
    for (Worker& w : workers) {
      if (w.pid < 0) continue;
      ::kill(w.pid, SIGKILL);
      if (w.to >= 0) ::close(w.to);
      if (w.from >= 0) ::close(w.from);
      int status = 0;
      waitpid(w.pid, &status, 0);
      w.pid = -1;
    }
  }
};

// Cells of one group share prepared frames (and key points when their detector
// agrees): the data entry, its pair and the transform, across experiments, since
// the prepared-frame cache is keyed on those and not on the experiment.
std::string group_of(const Cell& c) {
  return std::to_string(c.data) + "/" + std::to_string(c.source_frame) + "/" + std::to_string(c.target_frame) + "/" +
         c.transform_label;
}

std::string iso_time(std::time_t t) {
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&t));
  return buf;
}

std::string cpu_model() {
  std::ifstream in("/proc/cpuinfo");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("model name", 0) == 0) {
      const auto c = line.find(':');
      return c == std::string::npos ? line : line.substr(c + 2);
    }
  return "unknown";
}

json plugins_json(const Registry& registry) {
  json arr = json::array();
  for (const auto& e : registry.entries())
    arr.push_back({{"name", e.info->name}, {"kind", to_string(e.info->kind)}, {"version", e.info->version},
                   {"library", e.library}});
  return arr;
}

json spec_json(const StudySpec& spec) {
  json ex = json::array();
  for (const auto& e : spec.experiments) {
    json pipes = json::array();
    auto stage = [](const std::optional<StageSpec>& st) { return st ? stage_json(*st) : json(nullptr); };
    for (const auto& p : e.pipelines) {
      json pre = json::array();
      for (const auto& f : p.preprocess) pre.push_back(stage_json(f));
      pipes.push_back({{"name", p.name}, {"file", p.file}, {"preprocess", pre}, {"detector", stage(p.detector)},
                       {"descriptor", stage(p.descriptor)}, {"aligner", stage(p.aligner)},
                       {"refiner", stage(p.refiner)}});
    }
    json tr = json::array();
    for (const auto& t : e.transforms) tr.push_back(t.label);
    json j = {{"name", e.name}, {"kind", e.kind}, {"pipelines", pipes}, {"transforms", tr}, {"repeats", e.repeats}};
    if (e.sweep) j["sweep"] = {{"param", e.sweep->path()}, {"values", e.sweep->values}};
    ex.push_back(j);
  }
  json data = json::array();
  for (const auto& d : spec.data) {
    json p = json::object();
    for (const auto& [k, v] : d.source.params.values()) p[k] = value_to_string(v);
    data.push_back({{"id", d.id}, {"label", d.label}, {"source", d.source.plugin}, {"params", p}, {"frames", d.frames}});
  }
  return {{"file", spec.file}, {"text", spec.text}, {"seed", spec.seed}, {"data", data}, {"experiments", ex}};
}

json verdict_counts_json(const std::vector<StoredCell>& cells) {
  const VerdictCounts v = count_verdicts(cells);
  return {{"ok", v.ok}, {"weak", v.weak}, {"failed", v.failed}, {"unrecorded", v.unrecorded}};
}

void write_outputs(const std::vector<StoredCell>& cells, json manifest, const std::string& study,
                   const std::string& dir) {
  size_t ok = 0, failed = 0;
  for (const auto& c : cells) (c.result.ok ? ok : failed)++;
  manifest["cells_ok"] = ok;
  manifest["cells_failed"] = failed;
  json failures = json::array();
  for (const auto& c : cells)
    if (!c.result.ok) failures.push_back({{"cell", c.cell.id}, {"reason", c.result.reason}});
  manifest["failures"] = failures;
  manifest["verdicts"] = verdict_counts_json(cells);
  // where the time goes: per experiment, cells and the seconds they took (summed
  // over workers, so it can exceed the wall time) and per stage
  json per = json::object();
  for (const auto& c : cells) {
    json& e = per[c.cell.experiment_name];
    if (e.is_null()) e = {{"kind", c.cell.kind}, {"cells", 0}, {"cell_seconds", 0.0}, {"stage_seconds", json::object()}};
    e["cells"] = e["cells"].get<int>() + 1;
    e["cell_seconds"] = e["cell_seconds"].get<double>() + (std::isfinite(c.result.seconds) ? c.result.seconds : 0.0);
    for (const auto& [stage, t] : c.result.timings_s)
      e["stage_seconds"][stage] = e["stage_seconds"].value(stage, 0.0) + t;
  }
  manifest["experiments_time"] = per;
  json seeds = json::object();
  for (const auto& c : cells) seeds[c.cell.id] = c.cell.seed;
  manifest["cell_seeds"] = seeds;
  write_csv(cells, study, (fs::path(dir) / "results.csv").string());
  std::ofstream((fs::path(dir) / "manifest.json").string()) << manifest.dump(2) << "\n";
  write_figures_and_report(cells, manifest, dir);
}

}  // namespace

namespace {

// What a study writes into -o (figures/ is a folder of its own).
const std::vector<std::string> kStudyOutputs = {"results.sqlite", "results.csv", "manifest.json", "report.md"};

// An SQLite file without a study's metadata (an empty file is a valid, empty database).
InputError not_a_study_store(const std::string& db) {
  return InputError("is not a study's results store (it records no study)",
                    "give a folder written by `reglab study -o`, or move the file away and run the study again", {db});
}

}  // namespace

StudyStopped::StudyStopped(size_t finished, size_t total)
    : RuntimeError("the study was stopped with " + std::to_string(finished) + " of " + std::to_string(total) +
                   " cells finished; they are kept in results.sqlite: run it again with --resume (resume=True) to "
                   "continue"),
      finished_(finished) {}

namespace {

// The pool of forked workers running the pending cells (indices into `all`); the
// parent hands each result to `record`. Its destructor kills and reaps the workers
// still running when the study leaves early (an exception, a stop).
class WorkerPool {
 public:
  using Record = std::function<void(const Cell&, const CellResult&)>;
  WorkerPool(const StudySpec& spec, const std::vector<Cell>& all, const std::vector<size_t>& pending,
             const Registry& registry, int threads)
      : spec_(spec), all_(all), pending_(pending), registry_(registry), threads_(threads),
        taken_(pending.size(), false), reaper_{workers_} {}

  // Runs every pending cell with `jobs` workers; `stop` (may be empty) is polled
  // at least every 0.2 s and throws StudyStopped(skipped + finished, total).
  void run(int jobs, const Record& record, const std::function<bool()>& stop, size_t skipped, size_t total) {
    signal(SIGPIPE, SIG_IGN);  // a dead worker's pipe is an EOF to handle, not a reason to die
    for (int j = 0; j < jobs && !pending_.empty(); ++j) {
      workers_.push_back(spawn(spec_, all_, registry_, threads_, workers_));
      assign(workers_.back());
    }
    while (finished_ < pending_.size()) {
      // the reaper kills the workers; the store keeps what finished
      if (stop && stop()) throw StudyStopped(skipped + finished_, total);
      std::vector<pollfd> fds;
      for (const Worker& w : workers_) fds.push_back({w.from, POLLIN, 0});
      const int ready = poll(fds.data(), fds.size(), stop ? 200 : -1);
      if (ready < 0) {
        if (errno == EINTR) continue;
        throw RuntimeError(std::string("poll: ") + std::strerror(errno));
      }
      if (ready == 0) continue;
      for (size_t k = 0; k < workers_.size(); ++k)
        if (fds[k].revents & (POLLIN | POLLHUP | POLLERR)) collect(k, record);
      drop_finished();
    }
    for (Worker& w : workers_) {
      if (w.to >= 0) ::close(w.to);
      if (w.from >= 0) ::close(w.from);
      int status = 0;
      waitpid(w.pid, &status, 0);
      w.pid = -1;
    }
  }

 private:
  // Gives the worker its next cell: its own group first (its frames are cached),
  // then a group no one runs, then any. False when none is left.
  bool assign(Worker& w) {
    long pick = -1;
    for (size_t i = next_free_; i < pending_.size() && pick < 0; ++i)
      if (!taken_[i] && group_of(all_[pending_[i]]) == w.group) pick = static_cast<long>(i);
    for (size_t i = next_free_; i < pending_.size() && pick < 0; ++i)
      if (!taken_[i] && !busy_groups_.count(group_of(all_[pending_[i]]))) pick = static_cast<long>(i);
    for (size_t i = next_free_; i < pending_.size() && pick < 0; ++i)
      if (!taken_[i]) pick = static_cast<long>(i);
    if (pick < 0) return false;
    taken_[static_cast<size_t>(pick)] = true;
    while (next_free_ < pending_.size() && taken_[next_free_]) ++next_free_;
    w.cell = pick;
    w.group = group_of(all_[pending_[static_cast<size_t>(pick)]]);
    busy_groups_.insert(w.group);
    const uint32_t idx = static_cast<uint32_t>(pending_[static_cast<size_t>(pick)]);
    if (!write_all(w.to, &idx, sizeof idx)) throw RuntimeError("a study worker stopped reading");
    return true;
  }

  // Worker k is readable: its result, or its death in the middle of a cell
  // (the cell fails with the signal and a fresh worker takes its place).
  void collect(size_t k, const Record& record) {
    Worker& w = workers_[k];
    uint64_t n = 0;
    std::string msg;
    bool got = read_all(w.from, &n, sizeof n);
    if (got) {
      msg.resize(n);
      got = read_all(w.from, msg.data(), n);
    }
    const Cell& c = all_[pending_[static_cast<size_t>(w.cell)]];
    busy_groups_.erase(w.group);
    if (got) {
      ++finished_;
      record(c, result_from_json(json::parse(msg)));
      w.cell = -1;
      if (!assign(w)) {
        ::close(w.to);
        w.to = -1;
      }
      return;
    }
    ::close(w.to);
    ::close(w.from);
    int status = 0;
    waitpid(w.pid, &status, 0);
    CellResult r;
    r.ok = false;
    r.reason = WIFSIGNALED(status) ? "worker killed by " + signal_name(WTERMSIG(status))
                                   : "worker exited with status " + std::to_string(WEXITSTATUS(status));
    ++finished_;
    record(c, r);
    Worker fresh;
    fresh.pid = -1;
    if (next_free_ < pending_.size()) {
      std::vector<Worker> others;
      for (size_t q = 0; q < workers_.size(); ++q)
        if (q != k) others.push_back(workers_[q]);
      fresh = spawn(spec_, all_, registry_, threads_, others);
      fresh.group = w.group;
      w = fresh;
      assign(w);
    } else {
      w.to = w.from = -1;
      w.pid = -1;
    }
  }

  // Drops finished workers from the poll set.
  void drop_finished() {
    std::vector<Worker> alive;
    for (Worker& w : workers_) {
      if (w.pid < 0) continue;
      if (w.to < 0) {
        ::close(w.from);
        int status = 0;
        waitpid(w.pid, &status, 0);
        continue;
      }
      alive.push_back(w);
    }
    workers_ = alive;
    if (workers_.empty() && finished_ < pending_.size())
      throw RuntimeError("study workers are gone with cells left to run");
  }

  const StudySpec& spec_;
  const std::vector<Cell>& all_;
  const std::vector<size_t>& pending_;
  const Registry& registry_;
  const int threads_;
  std::vector<Worker> workers_;
  std::vector<bool> taken_;
  size_t next_free_ = 0, finished_ = 0;
  std::set<std::string> busy_groups_;
  const WorkerReaper reaper_;
};

// Opens (-o new) or reopens (--resume) the study's store; refuses another study or shard.
std::unique_ptr<Store> open_store(const StudySpec& spec, const StudyOptions& o, const std::vector<Cell>& all,
                                  const std::string& hash, const std::string& shard_str) {
  prepare_output_dir(o.output, kStudyOutputs);
  const std::string db = (fs::path(o.output) / "results.sqlite").string();
  const bool existed = fs::exists(db);
  if (existed && !o.resume)
    throw InputError("the output directory already holds a study (results.sqlite)",
                     "pass --resume to continue it, or give a new -o directory", {o.output});
  auto store = std::make_unique<Store>(db, true);
  if (existed) {
    if (store->meta("study_hash").empty()) throw not_a_study_store(db);
    if (store->meta("study_hash") != hash)
      throw InputError("the output directory holds another study (config hash " + store->meta("study_hash") +
                           ", this one " + hash + ")",
                       "resume with the same study file, or give a new -o directory", {o.output});
    if (store->meta("shard") != shard_str)
      throw InputError("the output directory holds shard " + store->meta("shard") + ", not " + shard_str,
                       "resume with the same --shard", {o.output});
  } else {
    store->set_meta("study_hash", hash);
    store->set_meta("study", spec.name);
    store->set_meta("shard", shard_str);
    store->set_meta("cells_total", std::to_string(all.size()));
    store->set_meta("spec", spec_json(spec).dump());
    store->set_plan(all);
  }
  return store;
}

}  // namespace

StudySummary run_study(const StudySpec& spec, const Registry& registry, const StudyOptions& o) {
  const auto t0 = Clock::now();
  const std::time_t start = std::time(nullptr);
  if (o.shards < 1 || o.shard < 0 || o.shard >= o.shards)
    throw InputError("--shard " + std::to_string(o.shard) + "/" + std::to_string(o.shards) + " is not a slice",
                     "give I/N with 0 <= I < N");
  if (o.jobs < 1) throw InputError("--jobs must be at least 1", "give --jobs N");
  const std::vector<Cell> all = expand_cells(spec);
  const std::string hash = study_hash(all);
  const std::vector<Cell> mine = shard_cells(all, o.shard, o.shards);
  const std::string shard_str = std::to_string(o.shard) + "/" + std::to_string(o.shards);
  const std::unique_ptr<Store> store = open_store(spec, o, all, hash, shard_str);
  std::set<std::string> done;
  for (const auto& id : store->finished_ids()) done.insert(id);
  std::vector<size_t> pending;  // indices into `all`
  for (const Cell& c : mine)
    if (!done.count(c.id)) pending.push_back(c.index);

  StudySummary sum;
  sum.cells = mine.size();
  sum.skipped = mine.size() - pending.size();
  StudyProgress prog;
  prog.total = mine.size();
  prog.skipped = sum.skipped;
  prog.done = sum.skipped;
  if (o.progress) o.progress(prog);

  // the pool: jobs x threads per job <= cores
  const int jobs = std::max(1, std::min<int>(o.jobs, static_cast<int>(std::max<size_t>(pending.size(), 1))));
  const int threads = std::max(1, process_thread_budget() / jobs);
  size_t finished = 0;
  const auto record = [&](const Cell& c, const CellResult& r) {
    store->put(c, r);
    ++finished;
    (r.ok ? sum.ok : sum.failed)++;
    if (!r.ok) spdlog::warn("cell {} ({} {} {} {}) failed: {}", c.id, c.experiment_name, c.dataset, c.transform_label,
                            series_of(c), r.reason);
    prog.done = sum.skipped + finished;
    prog.failed = sum.failed;
    prog.elapsed_s = seconds_since(t0);
    prog.eta_s = prog.elapsed_s / static_cast<double>(finished) * static_cast<double>(pending.size() - finished);
    prog.last = c.experiment_name + " " + c.dataset + " " + c.frame + " " + c.transform_label + " " + series_of(c) +
                (c.x ? " " + c.parameter + "=" + std::to_string(*c.x) : "");
    prog.last_failed = !r.ok;
    if (o.progress) o.progress(prog);
  };
  WorkerPool(spec, all, pending, registry, threads).run(jobs, record, o.stop, sum.skipped, mine.size());

  const std::vector<StoredCell> stored = store->cells();
  for (const StoredCell& c : stored) sum.stored_ok += c.result.ok;
  sum.wall_s = seconds_since(t0);
  json manifest = {{"reglab_version", REGLAB_VERSION},
                   {"git_revision", REGLAB_GIT_REVISION},
                   {"study", spec.name},
                   {"study_hash", hash},
                   {"shard", shard_str},
                   {"cells_total", all.size()},
                   {"cells_in_shard", mine.size()},
                   {"cells_resumed", sum.skipped},
                   {"jobs", jobs},
                   {"threads_per_job", threads},
                   {"plugins", plugins_json(registry)},
                   {"config", spec_json(spec)},
                   {"machine", {{"cores", hardware_threads()}, {"cpu", cpu_model()}}},
                   {"start", iso_time(start)},
                   {"end", iso_time(std::time(nullptr))},
                   {"wall_s", sum.wall_s}};
  write_outputs(stored, manifest, spec.name, o.output);
  return sum;
}

StudySummary merge_studies(const std::vector<std::string>& inputs, const std::string& output,
                           const Registry& registry) {
  const auto t0 = Clock::now();
  if (inputs.empty()) throw InputError("nothing to merge", "give shard output directories: reglab merge A B -o OUT");
  prepare_output_dir(output, kStudyOutputs);  // before reading the shards, as every command checks -o first
  std::string hash, study, spec;
  std::vector<std::string> plan;
  std::map<std::string, StoredCell> cells;
  std::map<std::string, std::string> from;
  for (const std::string& dir : inputs) {
    const std::string db = (fs::path(dir) / "results.sqlite").string();
    if (!fs::exists(db))
      throw InputError("no results.sqlite in '" + dir + "'", "give directories written by `reglab study -o`", {dir});
    Store s(db, false);
    const std::string h = s.meta("study_hash");
    if (h.empty()) throw not_a_study_store(db);
    if (hash.empty()) {
      hash = h;
      study = s.meta("study");
      spec = s.meta("spec");
      plan = s.plan();
    } else if (h != hash) {
      throw InputError("'" + dir + "' holds another study (config hash " + h + ", not " + hash + " of '" + inputs[0] +
                           "')",
                       "merge only shards of one study file", {dir});
    }
    for (StoredCell& c : s.cells()) {
      auto it = cells.find(c.cell.id);
      if (it == cells.end()) {
        from[c.cell.id] = dir;
        cells.emplace(c.cell.id, std::move(c));
        continue;
      }
      // a duplicate must carry the same numbers (the seconds may differ)
      const auto& a = it->second.result.rows;
      const auto& b = c.result.rows;
      // a verdict of "" (a shard stored before verdicts) agrees with any
      const std::string &va = it->second.result.verdict, &vb = c.result.verdict;
      bool same = a.size() == b.size() && it->second.result.ok == c.result.ok && (va.empty() || vb.empty() || va == vb);
      if (same && va.empty()) it->second.result.verdict = vb;
      for (size_t i = 0; same && i < a.size(); ++i)
        same = a[i].metric == b[i].metric && a[i].x == b[i].x &&
               (a[i].value == b[i].value || (std::isnan(a[i].value) && std::isnan(b[i].value)));
      if (!same)
        throw InputError("cell " + c.cell.id + " is in '" + from[c.cell.id] + "' and '" + dir +
                             "' with different results",
                         "re-run one of the shards; a study gives the same numbers for a cell wherever it runs", {dir});
    }
  }
  std::vector<std::string> missing;
  for (const auto& id : plan)
    if (!cells.count(id)) missing.push_back(id);
  if (!missing.empty()) {
    std::string list;
    for (size_t i = 0; i < missing.size() && i < 20; ++i) list += (i ? ", " : "") + missing[i];
    if (missing.size() > 20) list += ", ...";
    throw InputError(std::to_string(missing.size()) + " of " + std::to_string(plan.size()) +
                         " cells are missing: " + list,
                     "run (or --resume) the shards that hold them, then merge again");
  }
  const std::string db = (fs::path(output) / "results.sqlite").string();
  if (fs::exists(db)) throw InputError("the merge output already holds results.sqlite", "give a new -o directory", {output});
  Store out(db, true);
  out.set_meta("study_hash", hash);
  out.set_meta("study", study);
  out.set_meta("shard", "0/1");
  out.set_meta("cells_total", std::to_string(plan.size()));
  out.set_meta("spec", spec);
  std::vector<Cell> plan_cells;
  for (const auto& id : plan) plan_cells.push_back(cells.at(id).cell);
  std::sort(plan_cells.begin(), plan_cells.end(), [](const Cell& a, const Cell& b) { return a.index < b.index; });
  out.set_plan(plan_cells);
  StudySummary sum;
  for (const Cell& c : plan_cells) {
    const StoredCell& s = cells.at(c.id);
    out.put(s.cell, s.result);
    ++sum.cells;
    (s.result.ok ? sum.ok : sum.failed)++;
  }
  sum.stored_ok = sum.ok;
  sum.wall_s = seconds_since(t0);
  json manifest = {{"reglab_version", REGLAB_VERSION},
                   {"git_revision", REGLAB_GIT_REVISION},
                   {"study", study},
                   {"study_hash", hash},
                   {"merged_from", inputs},
                   {"cells_total", plan.size()},
                   {"plugins", plugins_json(registry)},
                   {"config", json::parse(spec.empty() ? "{}" : spec)},
                   {"machine", {{"cores", hardware_threads()}, {"cpu", cpu_model()}}},
                   {"end", iso_time(std::time(nullptr))}};
  write_outputs(out.cells(), manifest, study, output);
  return sum;
}

}  // namespace reglab
