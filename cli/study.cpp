// `reglab study` and `reglab merge`: thin wrappers over reglab/engine/study.hpp. The
// progress line is the CLI's: live (\r) on a terminal, plain lines otherwise.
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <cstdio>
#include <iostream>

#include "commands.hpp"
#include "options.hpp"
#include "reglab/engine/study.hpp"

namespace reglab::cli {

namespace {
struct StudyCliOptions {
  std::string file, output, shard;
  int jobs = 1;
  bool resume = false;
  std::vector<std::string> merge_inputs;
  std::string merge_output;
};
StudyCliOptions study_options;
constexpr long long kMaxShards = 100000;  // a SLURM array's size limit is of this order

// "I/N" with 0 <= I < N, strict digits (sscanf's %d overflows on 2^64 without
// a word); "" when valid.
std::string shard_problem(const std::string& text, long long& i, long long& n) {
  const auto slash = text.find('/');
  if (slash == std::string::npos) return "no '/'";
  if (const auto p = integer_problem(text.substr(slash + 1), 1, kMaxShards, &n); !p.empty()) return "N: " + p;
  if (const auto p = integer_problem(text.substr(0, slash), 0, n - 1, &i); !p.empty()) return "I: " + p;
  return {};
}

std::string duration(double s) {
  char buf[32];
  if (s >= 3600) std::snprintf(buf, sizeof buf, "%dh%02dm", static_cast<int>(s / 3600), static_cast<int>(s / 60) % 60);
  else if (s >= 60) std::snprintf(buf, sizeof buf, "%dm%02ds", static_cast<int>(s / 60), static_cast<int>(s) % 60);
  else std::snprintf(buf, sizeof buf, "%.0fs", s);
  return buf;
}

std::function<void(const StudyProgress&)> progress_printer(bool quiet) {
  if (quiet) return {};
  const bool tty = isatty(STDERR_FILENO);
  return [tty, last_pct = -1](const StudyProgress& p) mutable {
    const int pct = p.total ? static_cast<int>(100 * p.done / p.total) : 100;
    char line[256];
    std::snprintf(line, sizeof line, "[study] %zu/%zu cells (%d%%), %zu failed%s, elapsed %s, ETA %s", p.done,
                  p.total, pct, p.failed, p.skipped ? (", " + std::to_string(p.skipped) + " resumed").c_str() : "",
                  duration(p.elapsed_s).c_str(), p.done == p.total ? "0s" : duration(p.eta_s).c_str());
    if (tty) {
      std::fprintf(stderr, "\r\033[K%s", line);
      if (p.done == p.total) std::fprintf(stderr, "\n");
    } else if (p.last.empty() || p.last_failed || p.done == p.total || pct / 5 != last_pct / 5) {
      // plain lines: the start, every 5 %, failures and the end
      std::fprintf(stderr, "%s%s\n", line, p.last_failed ? (" - failed: " + p.last).c_str() : "");
    }
    last_pct = pct;
    std::fflush(stderr);
  };
}
}  // namespace

std::vector<CLI::App*> add_study_commands(CLI::App& app) {
  auto& o = study_options;
  auto* study = app.add_subcommand("study", "run a study: the cross-product of data x transforms x matrix x sweep");
  study->add_option("STUDY", o.file, "study YAML file")->required();
  study->add_option("-o,--output", o.output, "output directory (results.sqlite, results.csv, figures/, report.md)")
      ->required();
  study->add_option("--jobs", o.jobs, "worker processes (each gets cores / jobs threads)")
      ->check(integer_in(1, kMaxThreads))
      ->capture_default_str();
  study->add_flag("--resume", o.resume, "continue an interrupted study in the same directory");
  study->add_option("--shard", o.shard, "run only slice I of N (0-based), e.g. --shard 2/4")->type_name("I/N");
  auto* merge = app.add_subcommand("merge", "join the outputs of a study's shards into one");
  merge->add_option("DIR", o.merge_inputs, "shard output directories")->required();
  merge->add_option("-o,--output", o.merge_output, "merged output directory")->required();
  return {study, merge};
}

int cmd_study(const Global& g, bool quiet) {
  const auto& o = study_options;
  Registry registry = Registry::with_default_paths(g.plugin_paths);
  const StudySpec spec = load_study(o.file, registry);
  StudyOptions so;
  so.output = o.output;
  so.jobs = o.jobs;
  so.resume = o.resume;
  if (!o.shard.empty()) {
    long long i = -1, n = 0;
    const std::string problem = shard_problem(o.shard, i, n);
    if (!problem.empty())
      throw InputError("'" + o.shard + "' is not I/N (" + problem + ")",
                       "give e.g. --shard 0/4 (0 <= I < N <= " + std::to_string(kMaxShards) + ")", {"--shard"});
    so.shard = static_cast<int>(i);
    so.shards = static_cast<int>(n);
  }
  so.progress = progress_printer(quiet);
  const StudySummary s = run_study(spec, registry, so);
  if (!quiet)
    std::cout << "study " << spec.name << ": " << s.ok << " cells ok, " << s.failed << " failed"
              << (s.skipped ? ", " + std::to_string(s.skipped) + " resumed" : "") << " in " << s.wall_s << " s\n"
              << "wrote " << o.output << "/{results.sqlite, results.csv, manifest.json, figures/, report.md}\n";
  // a study (or shard) with cells and not one of them ok produced no result
  if (s.stored_ok == 0 && s.ok + s.failed + s.skipped > 0)
    throw RuntimeError("every cell of study '" + spec.name + "' failed (" + std::to_string(s.failed + s.skipped) +
                       " cells); the reasons are under `failures` in " + o.output + "/manifest.json");
  return 0;
}

int cmd_merge(const Global& g, bool quiet) {
  const auto& o = study_options;
  const Registry registry = Registry::with_default_paths(g.plugin_paths);
  const StudySummary s = merge_studies(o.merge_inputs, o.merge_output, registry);
  if (!quiet)
    std::cout << "merged " << o.merge_inputs.size() << " outputs: " << s.cells << " cells (" << s.ok << " ok, "
              << s.failed << " failed) into " << o.merge_output << "\n";
  if (s.ok == 0)
    throw RuntimeError("the merge holds no successful cell (" + std::to_string(s.cells) + " cells, " +
                       std::to_string(s.failed) + " failed): there is nothing to report");
  return 0;
}

}  // namespace reglab::cli
