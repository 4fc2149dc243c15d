// reglab.study (the study engine, as `reglab study`) and the tidy rows of a
// finished study (reglab.load_results; the package makes them a DataFrame).
#include <cmath>
#include <filesystem>

#include "bindings.hpp"
#include "reglab/engine/study.hpp"

namespace fs = std::filesystem;

namespace reglab::python {

using namespace pybind11::literals;

namespace {

constexpr long long kMaxShards = 100000;  // the CLI's --shard limit

std::pair<int, int> shard_argument(py::handle shard) {
  if (shard.is_none()) return {0, 1};
  long long i = -1, n = 0;
  if (py::isinstance<py::str>(shard)) {
    const std::string text = shard.cast<std::string>();
    const auto slash = text.find('/');
    try {
      if (slash == std::string::npos) throw std::invalid_argument("no /");
      size_t used_i = 0, used_n = 0;
      i = std::stoll(text.substr(0, slash), &used_i);
      n = std::stoll(text.substr(slash + 1), &used_n);
      if (used_i != slash || used_n != text.size() - slash - 1) throw std::invalid_argument("trailing");
    } catch (const std::exception&) {
      throw py::value_error("shard: '" + text + "' is not I/N; give e.g. '0/4' or (0, 4)");
    }
  } else if (py::isinstance<py::tuple>(shard) && py::len(shard) == 2) {
    const auto t = py::reinterpret_borrow<py::tuple>(shard);
    if (!py::isinstance<py::int_>(t[0]) || !py::isinstance<py::int_>(t[1]))
      throw py::type_error("shard: give two ints (I, N)");
    i = t[0].cast<long long>();
    n = t[1].cast<long long>();
  } else {
    throw py::type_error("shard: expected 'I/N' or a tuple (I, N)");
  }
  if (n < 1 || n > kMaxShards || i < 0 || i >= n)
    throw py::value_error("shard: " + std::to_string(i) + "/" + std::to_string(n) +
                          " is not a slice; give I/N with 0 <= I < N <= " + std::to_string(kMaxShards));
  return {static_cast<int>(i), static_cast<int>(n)};
}

py::dict progress_dict(const StudyProgress& p) {
  return py::dict("done"_a = p.done, "failed"_a = p.failed, "total"_a = p.total, "skipped"_a = p.skipped,
                  "elapsed_s"_a = p.elapsed_s, "eta_s"_a = p.eta_s, "last"_a = p.last,
                  "last_failed"_a = p.last_failed);
}

py::dict study(py::handle path, py::handle output, py::handle jobs, bool resume, py::handle shard,
               py::handle progress, py::handle plugin_paths) {
  const std::string file = path_argument(path, "path");
  StudyOptions so;
  so.output = path_argument(output, "output");
  if (py::isinstance<py::bool_>(jobs) || !py::isinstance<py::int_>(jobs))
    throw py::type_error("jobs: expected an int (worker processes)");
  const long long j = jobs.cast<long long>();
  if (j < 1 || j > 4096) throw py::value_error("jobs: " + std::to_string(j) + " is outside [1, 4096]");
  so.jobs = static_cast<int>(j);
  so.resume = resume;
  std::tie(so.shard, so.shards) = shard_argument(shard);
  Registry registry = *registry_for(path_list(plugin_paths, "plugin_paths"));

  Interruption interruption;
  so.progress = [&](const StudyProgress& p) {
    if (progress.is_none()) return;
    py::gil_scoped_acquire gil;
    try {
      progress(progress_dict(p));
    } catch (py::error_already_set& e) {
      interruption.keep(std::move(e));
    }
  };
  so.stop = [&] { return interruption.check(); };
  StudySummary s;
  std::string name;
  try {
    py::gil_scoped_release release;
    const StudySpec spec = load_study(file, registry);
    name = spec.name;
    s = run_study(spec, registry, so);
  } catch (const StudyStopped&) {
    interruption.rethrow();
    throw;
  }
  interruption.rethrow();  // a progress callback that raised at the last cell
  // a study (or shard) with cells and not one of them ok produced no result (the CLI's exit 1)
  if (s.stored_ok == 0 && s.ok + s.failed + s.skipped > 0)
    throw RuntimeError("every cell of study '" + name + "' failed (" + std::to_string(s.failed + s.skipped) +
                       " cells); the reasons are under `failures` in " + so.output + "/manifest.json");
  return py::dict("study"_a = name, "cells"_a = s.cells, "ok"_a = s.ok, "failed"_a = s.failed,
                  "skipped"_a = s.skipped, "stored_ok"_a = s.stored_ok, "wall_s"_a = s.wall_s,
                  "output"_a = so.output);
}

py::object finite_or_none(double v) { return std::isfinite(v) ? py::object(py::float_(v)) : py::object(py::none()); }

py::list result_rows(py::handle path) {
  const std::string given = path_argument(path, "path");
  std::error_code ec;
  const std::string db = fs::is_directory(given, ec) ? (fs::path(given) / "results.sqlite").string() : given;
  if (!fs::exists(db, ec))
    throw InputError(fs::is_directory(given, ec) ? "no results.sqlite in '" + given + "'" : "no such file",
                     "give a folder written by reglab.study() or `reglab study -o`", {given});
  std::vector<TidyRow> rows;
  {
    py::gil_scoped_release release;
    rows = tidy_rows(read_results(db), read_study_name(db));
  }
  py::list out;
  for (const TidyRow& t : rows)
    out.append(py::dict("study"_a = t.study, "cell"_a = t.cell, "dataset"_a = t.dataset, "frame"_a = t.frame,
                        "transform"_a = t.transform, "detector"_a = t.detector, "descriptor"_a = t.descriptor,
                        "aligner"_a = t.aligner, "refiner"_a = t.refiner, "parameter"_a = t.parameter,
                        "x"_a = t.x ? finite_or_none(*t.x) : py::object(py::none()), "metric"_a = t.metric,
                        "value"_a = finite_or_none(t.value), "seconds"_a = finite_or_none(t.seconds),
                        "experiment"_a = t.experiment, "kind"_a = t.kind, "repeat"_a = t.repeat,
                        "verdict"_a = t.verdict));
  return out;
}

}  // namespace

void bind_studies(py::module_& m) {
  m.def("study", &study, "path"_a, "output"_a, "jobs"_a = 1, "resume"_a = false, "shard"_a = py::none(),
        "progress"_a = py::none(), "plugin_paths"_a = py::none(), R"doc(Runs a study file, as `reglab study`.

Writes results.sqlite, results.csv, manifest.json, figures/ and report.md into
`output` and returns a summary dict (cells, ok, failed, skipped, stored_ok,
wall_s). jobs: worker processes; resume: continue an interrupted study in the
same folder; shard: 'I/N' or (I, N), one slice of the cells.
progress(dict) is called after each cell with done, failed, total, skipped,
elapsed_s, eta_s, last. Ctrl-C (or an exception from progress) stops the
workers and keeps the finished cells in results.sqlite, as after a kill:
resume=True continues. Raises reglab.ReglabError when every cell failed.)doc");
  m.def("_result_rows", &result_rows, "path"_a,
        "The tidy rows of a study folder (or its results.sqlite) as dicts, in results.csv's order.");
}

}  // namespace reglab::python
