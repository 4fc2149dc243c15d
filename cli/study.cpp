// `reglab study` and `reglab merge`: thin wrappers over reglab/study.hpp. The
// progress line is the CLI's: live (\r) on a terminal, plain lines otherwise.
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <cstdio>
#include <iostream>

#include "commands.hpp"
#include "reglab/study.hpp"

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
  study->add_option("--jobs", o.jobs, "worker processes (each gets cores / jobs threads)")->capture_default_str();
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
    int i = -1, n = 0;
    char tail = 0;
    if (std::sscanf(o.shard.c_str(), "%d/%d%c", &i, &n, &tail) != 2 || n < 1 || i < 0 || i >= n)
      throw InputError("--shard '" + o.shard + "' is not I/N", "give e.g. --shard 0/4 (0 <= I < N)");
    so.shard = i;
    so.shards = n;
  }
  so.progress = progress_printer(quiet);
  const StudySummary s = run_study(spec, registry, so);
  if (!quiet)
    std::cout << "study " << spec.name << ": " << s.ok << " cells ok, " << s.failed << " failed"
              << (s.skipped ? ", " + std::to_string(s.skipped) + " resumed" : "") << " in " << s.wall_s << " s\n"
              << "wrote " << o.output << "/{results.sqlite, results.csv, manifest.json, figures/, report.md}\n";
  return 0;
}

int cmd_merge(const Global& g, bool quiet) {
  const auto& o = study_options;
  const Registry registry = Registry::with_default_paths(g.plugin_paths);
  const StudySummary s = merge_studies(o.merge_inputs, o.merge_output, registry);
  if (!quiet)
    std::cout << "merged " << o.merge_inputs.size() << " outputs: " << s.cells << " cells (" << s.ok << " ok, "
              << s.failed << " failed) into " << o.merge_output << "\n";
  return 0;
}

}  // namespace reglab::cli
