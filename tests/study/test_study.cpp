// The study engine: study files validated before anything runs, stable cell ids
// and seeds, the store's exactly-once commits, crash isolation in worker
// processes, kill -9 + --resume, and the numbers the report prints.
#include <signal.h>
#include <spawn.h>
#include <sqlite3.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <fstream>
#include <random>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>

#include "reglab/cloud.hpp"
#include "reglab/engine/sequence.hpp"
#include "reglab/engine/study.hpp"
#include "reglab/synthetic.hpp"
#include "test_support.hpp"

extern char** environ;

namespace fs = std::filesystem;
using namespace reglab;

namespace {

Registry study_registry() {
  Registry r;
  r.add_directory(REGLAB_STUDY_PLUGIN_DIR);
  r.add_directory(REGLAB_TEST_PLUGIN_DIR);
  return r;
}

// A fast base pipeline in dir/base.yaml (the test detector, every 20th point),
// with normals in preprocessing or without.
void write_fast_base(const std::string& dir, bool normals) {
  test::write_file(dir + "/base.yaml", std::string(R"(reglab: 1
name: base
preprocess:
  - voxel_grid: {leaf: 2cm}
)") + (normals ? "  - normals: {radius: 3res}\n" : "") + R"(detector:   {test_crash: {mode: ok, step: 20}}
descriptor: {fpfh: {radius: 8cm}}
aligner:    {ransac: {max_iterations: 10000, inlier_threshold: 3cm}}
refiner:    {icp_point_to_point: {max_correspondence_distance: 5cm, max_iterations: 20}}
)");
}

// A small generated scene as a PCD file and a fast base pipeline beside it.
std::string scene_dir(const std::string& name) {
  const std::string dir = test::temp_dir(name);
  SyntheticSceneOptions o;
  o.spacing = 0.02;
  o.extent = 1.5;
  save_cloud(dir + "/scene.pcd", *make_synthetic_scene(o));
  write_fast_base(dir, false);
  return dir;
}

// `reglab study FILE -o OUT --jobs N` with the study plugins: it must exit 0; the cells it stored.
std::vector<StoredCell> run_study(const std::string& file, const std::string& out, int jobs) {
  const auto r = test::run_cli(
      {"--plugin-path", REGLAB_STUDY_PLUGIN_DIR, "-q", "study", file, "-o", out, "--jobs", std::to_string(jobs)});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  return read_results(out + "/results.sqlite");
}

const char* kStudy = R"(reglab: 1
study: small
kind: repeatability
seed: 3
data:
  - {files: {paths: [scene.pcd]}, pairs: moved_copy}
transforms:
  - {rotate: {axis: [x, z], degrees: [5, 40]}}
matrix: {base: base.yaml}
)";

InputError parse_error(const std::string& dir, const std::string& text) {
  Registry r = study_registry();
  test::write_file(dir + "/bad.yaml", text);
  try {
    parse_study(text, dir + "/bad.yaml", r);
  } catch (const InputError& e) {
    return e;
  }
  FAIL("no InputError for:\n" << text);
  return InputError("");
}

std::string replace(std::string s, const std::string& from, const std::string& to) {
  const auto at = s.find(from);
  REQUIRE(at != std::string::npos);
  return s.replace(at, from.size(), to);
}

// (cell, metric, x, value) of every row, in a canonical order.
std::vector<std::string> rows_of(const std::string& dir) {
  std::vector<std::string> out;
  for (const StoredCell& c : read_results(dir + "/results.sqlite"))
    for (const ResultRow& r : c.result.rows) {
      std::ostringstream s;
      s.precision(17);
      s << c.cell.id << " " << c.result.ok << " " << r.metric << " " << (r.x ? *r.x : -1) << " " << r.value;
      out.push_back(s.str());
    }
  std::sort(out.begin(), out.end());
  return out;
}

size_t committed(const std::string& db) {
  if (!fs::exists(db)) return 0;
  sqlite3* h = nullptr;
  if (sqlite3_open_v2(db.c_str(), &h, SQLITE_OPEN_READONLY, nullptr) != SQLITE_OK) {
    sqlite3_close(h);
    return 0;
  }
  sqlite3_busy_timeout(h, 2000);
  size_t n = 0;
  sqlite3_stmt* st = nullptr;
  if (sqlite3_prepare_v2(h, "SELECT count(*) FROM cells", -1, &st, nullptr) == SQLITE_OK && sqlite3_step(st) == SQLITE_ROW)
    n = static_cast<size_t>(sqlite3_column_int64(st, 0));
  sqlite3_finalize(st);
  sqlite3_close(h);
  return n;
}

// Runs the study with one job, waits for the first cell's commit (the worker is
// then inside the cell blocked on `gate`), kills the process with SIGKILL, checks
// that exactly one cell was committed, then opens the gate for the resume.
void kill_after_first_commit(const std::string& study, const std::string& out, const std::string& gate) {
  std::vector<std::string> args = {REGLAB_CLI_PATH, "--plugin-path", REGLAB_STUDY_PLUGIN_DIR, "-q", "study",
                                   study, "-o", out, "--jobs", "1"};
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  pid_t pid = 0;
  REQUIRE(posix_spawn(&pid, REGLAB_CLI_PATH, nullptr, nullptr, argv.data(), environ) == 0);
  bool reached = false;
  for (int i = 0; i < 30000 && !reached; ++i) {  // a gate, not a timing: up to 10 minutes on a loaded machine
    reached = committed(out + "/results.sqlite") >= 1;
    if (!reached) ::usleep(20000);
  }
  REQUIRE(reached);
  REQUIRE(::kill(pid, SIGKILL) == 0);
  int status = 0;
  waitpid(pid, &status, 0);
  REQUIRE(WIFSIGNALED(status));
  CHECK(committed(out + "/results.sqlite") == 1);
  test::write_file(gate, "open\n");
}

// Finishes the killed study with --resume in `out`, runs it again uninterrupted
// in `whole`, and returns the rows of both (they must be equal).
std::pair<std::vector<std::string>, std::vector<std::string>> resumed_and_uninterrupted(const std::string& study,
                                                                                         const std::string& out,
                                                                                         const std::string& whole) {
  const auto resumed =
      test::run_cli({"--plugin-path", REGLAB_STUDY_PLUGIN_DIR, "-q", "study", study, "-o", out, "--resume"});
  INFO(resumed.err);
  REQUIRE(resumed.exit_code == 0);
  const auto uninterrupted = test::run_cli({"--plugin-path", REGLAB_STUDY_PLUGIN_DIR, "-q", "study", study, "-o", whole});
  INFO(uninterrupted.err);
  REQUIRE(uninterrupted.exit_code == 0);
  return {rows_of(out), rows_of(whole)};
}

}  // namespace

TEST_CASE("study files: bad input is an InputError at file:line:column, before anything runs") {
  const std::string dir = scene_dir("study_bad_input");
  SECTION("unknown key with a did-you-mean") {
    const InputError e = parse_error(dir, replace(kStudy, "transforms:", "transfroms:"));
    CHECK(e.message() == "unknown study key 'transfroms'");
    CHECK(e.fix().find("did you mean 'transforms'") != std::string::npos);
    CHECK(e.where().line == 7);
    CHECK(e.where().column == 1);
  }
  SECTION("a sweep over a parameter the plugin does not have") {
    const InputError e = parse_error(dir, replace(kStudy, "kind: repeatability", "kind: matching") +
                                              "sweep: {param: descriptor.radios, from: 4cm, to: 8cm, steps: 3}\n");
    CHECK(e.message() == "plugin 'fpfh' has no parameter 'radios' to sweep");
    CHECK(e.fix() == "did you mean 'descriptor.radius'?");
    CHECK(e.where().line == 10);
  }
  SECTION("a sweep written as {stage.parameter: {from, to}} is told the format, not a near key") {
    const InputError e = parse_error(dir, replace(kStudy, "kind: repeatability", "kind: matching") +
                                              "sweep: {descriptor.radius: {from: 4cm, to: 8cm, steps: 3}}\n");
    CHECK(e.message() == "the sweep names its parameter with `param:`, not as a key ('descriptor.radius')");
    CHECK_THAT(e.fix(), Catch::StartsWith("write `sweep: {param: descriptor.radius, from:"));
    CHECK(e.where().line == 10);
    CHECK(e.where().column == 9);
  }
  SECTION("an empty matrix list") {
    const InputError e = parse_error(dir, replace(kStudy, "{base: base.yaml}", "{base: base.yaml, detector: []}"));
    CHECK(e.message() == "the matrix list `detector` is empty");
    CHECK(e.where().line == 9);
  }
  SECTION("incompatible units in the sweep") {
    const InputError e = parse_error(dir, replace(kStudy, "kind: repeatability", "kind: matching") +
                                              "sweep: {param: descriptor.radius, from: 5deg, to: 8cm, steps: 3}\n");
    CHECK(e.message().find("unknown length unit 'deg'") != std::string::npos);
    CHECK(e.where().line == 10);
    const InputError mixed = parse_error(dir, replace(kStudy, "kind: repeatability", "kind: matching") +
                                                  "sweep: {param: descriptor.radius, from: 5res, to: 8cm, steps: 3}\n");
    CHECK(mixed.message().find("incompatible units") != std::string::npos);
  }
  SECTION("a sweep value outside the parameter's range") {
    const InputError e = parse_error(dir, replace(kStudy, "kind: repeatability", "kind: matching") +
                                              "sweep: {param: descriptor.radius, from: 0cm, to: 8cm, steps: 3}\n");
    CHECK(e.where().line == 10);
  }
  SECTION("an unknown kind, a misspelt transform, a scale in a rigid experiment") {
    CHECK(parse_error(dir, replace(kStudy, "kind: repeatability", "kind: repeatabilty")).fix() ==
          "did you mean 'repeatability'?");
    CHECK(parse_error(dir, replace(kStudy, "{rotate:", "{rotat:")).fix() == "did you mean 'rotate'?");
    const InputError s = parse_error(dir, replace(replace(kStudy, "kind: repeatability", "kind: alignment"),
                                                  "{rotate: {axis: [x, z], degrees: [5, 40]}}",
                                                  "{scale: {factor: [1.2]}}"));
    CHECK(s.message().find("scale") != std::string::npos);
    CHECK(s.where().line == 8);
  }
  SECTION("the CLI exits 2 and names the position") {
    test::write_file(dir + "/cli_bad.yaml", replace(kStudy, "transforms:", "transfroms:"));
    const auto r = test::run_cli({"--plugin-path", REGLAB_STUDY_PLUGIN_DIR, "validate", dir + "/cli_bad.yaml"});
    CHECK(r.exit_code == 2);
    CHECK(r.err.find("cli_bad.yaml:7:1") != std::string::npos);
    const auto s = test::run_cli({"--plugin-path", REGLAB_STUDY_PLUGIN_DIR, "study", dir + "/cli_bad.yaml", "-o",
                                  dir + "/out"});
    CHECK(s.exit_code == 2);
    CHECK_FALSE(fs::exists(dir + "/out/results.sqlite"));
  }
}

TEST_CASE("kinds: each kind reads its own options, another kind's option is refused where it is written") {
  const std::string dir = scene_dir("study_kind_options");
  Registry r = study_registry();
  SECTION("the kinds in their order, and an unknown one") {
    const InputError e = parse_error(dir, replace(kStudy, "kind: repeatability", "kind: zzz"));
    CHECK(e.message() == "unknown study kind 'zzz'");
    CHECK(e.fix() == "known kinds: repeatability, matching, alignment, sequence");
  }
  SECTION("another kind's option in the experiment") {
    const InputError e = parse_error(dir, replace(kStudy, "matrix:", "tau: 2cm\nmatrix:"));
    CHECK(e.message() == "`tau` is an option of the matching kind, not of 'repeatability'");
    CHECK(e.where().line == 9);
    const InputError m = parse_error(
        dir, "reglab: 1\nstudy: x\ndata:\n  - {files: {paths: [scene.pcd]}, pairs: moved_copy}\n"
             "experiments:\n  - {name: m, kind: matching, eps: {to: 2cm}, matrix: {base: base.yaml}}\n");
    CHECK(m.message() == "`eps` is an option of the repeatability kind, not of 'matching'");
    CHECK(m.where().line == 6);
  }
  SECTION("a top-level default serves the kinds that take it; one no experiment takes is refused") {
    const std::string two = "reglab: 1\nstudy: x\neps: {to: 2cm, steps: 4}\ndata:\n"
                            "  - {files: {paths: [scene.pcd]}, pairs: moved_copy}\nexperiments:\n"
                            "  - {name: r, kind: repeatability, matrix: {base: base.yaml}}\n"
                            "  - {name: m, kind: matching, matrix: {base: base.yaml}}\n";
    const auto cells = expand_cells(parse_study(two, dir + "/two.yaml", r));
    REQUIRE(cells.size() == 2);
    CHECK_THAT(cells[0].config, Catch::Contains("\"kind_params\":{\"eps_steps\":4,\"max_eps\":0.02}"));
    CHECK_THAT(cells[1].config, Catch::Contains("\"kind_params\":{\"tau\":0.0}"));
    const InputError e = parse_error(dir, replace(replace(two, "eps: {to: 2cm, steps: 4}", "coarse: [true]"),
                                                  "  - {name: m, kind: matching, matrix: {base: base.yaml}}\n", ""));
    CHECK(e.message() == "`coarse` is an option of the sequence kind, and no experiment here is one");
    CHECK(e.where().line == 3);
  }
}

TEST_CASE("expansion: the cross-product, stable ids, per-cell seeds, shards") {
  const std::string dir = scene_dir("study_expand");
  Registry r = study_registry();
  const std::string text = replace(kStudy, "{base: base.yaml}", "{base: base.yaml, refiner: [icp_point_to_point]}");
  const StudySpec a = parse_study(text, dir + "/s.yaml", r);
  const auto cells = expand_cells(a);
  // 1 frame x 4 transforms x 1 pipeline; a refiner list does not multiply repeatability cells' ids
  REQUIRE(cells.size() == 4);
  const auto again = expand_cells(parse_study(text, dir + "/s.yaml", r));
  std::set<std::string> ids;
  std::set<unsigned long long> seeds;
  for (size_t i = 0; i < cells.size(); ++i) {
    CHECK(cells[i].id == again[i].id);
    CHECK(cells[i].seed == again[i].seed);
    CHECK(cells[i].id.size() == 16);
    ids.insert(cells[i].id);
    seeds.insert(cells[i].seed);
  }
  CHECK(ids.size() == 4);
  CHECK(seeds.size() == 4);
  // another study seed is another study: other ids, other seeds
  const auto other = expand_cells(parse_study(replace(text, "seed: 3", "seed: 4"), dir + "/s.yaml", r));
  CHECK(other[0].id != cells[0].id);
  CHECK(study_hash(other) != study_hash(cells));
  // a matching sweep: one cell per value, x in metres
  const auto m = expand_cells(parse_study(replace(text, "kind: repeatability", "kind: matching") +
                                              "sweep: {param: descriptor.radius, from: 4cm, to: 8cm, steps: 3}\n",
                                          dir + "/s.yaml", r));
  REQUIRE(m.size() == 12);
  CHECK(m[0].parameter == "descriptor.radius");
  CHECK(*m[1].x == Approx(0.06).margin(1e-12));
  // shards partition the cells
  std::multiset<std::string> seen;
  for (int s = 0; s < 3; ++s)
    for (const Cell& c : shard_cells(m, s, 3)) seen.insert(c.id);
  CHECK(seen.size() == m.size());
  CHECK(std::set<std::string>(seen.begin(), seen.end()).size() == m.size());
  // a shard is a run of whole groups (data, pair, transform: the cells that share
  // a worker's cached frames and features), n/N cells each: 4 transforms x 3 radii
  // on 4 shards are one transform each, on 2 shards two whole transforms each
  std::set<std::string> labels;
  for (int s = 0; s < 4; ++s) {
    const auto part = shard_cells(m, s, 4);
    REQUIRE(part.size() == 3);
    for (const Cell& c : part) CHECK(c.transform_label == part[0].transform_label);
    labels.insert(part[0].transform_label);
  }
  CHECK(labels.size() == 4);
  for (int s = 0; s < 2; ++s) {
    std::set<std::string> in;
    for (const Cell& c : shard_cells(m, s, 2)) in.insert(c.transform_label);
    CHECK(in.size() == 2);
  }
  CHECK(shard_cells(m, 0, 3).size() == 4);
  // reglab validate tells a study from a pipeline and prints its size and an estimate
  test::write_file(dir + "/s.yaml", text);
  const auto v = test::run_cli({"--plugin-path", REGLAB_STUDY_PLUGIN_DIR, "validate", dir + "/s.yaml"});
  CHECK(v.exit_code == 0);
  CHECK(v.out.find("valid study 'small': 4 cells in 1 experiment(s); estimate") != std::string::npos);
}

TEST_CASE("aggregation: curves are means over pairs, the findings read them (hand-computed)") {
  auto cell = [](const std::string& id, const std::string& det, const std::string& tr) {
    StoredCell s;
    s.cell.id = id;
    s.cell.experiment_name = "rep";
    s.cell.kind = "repeatability";
    s.cell.dataset = "copies";
    s.cell.detector = det;
    s.cell.transform_label = tr;
    s.result.ok = true;
    return s;
  };
  std::vector<StoredCell> cells;
  // iss3d, two pairs under 5 deg: (0.4, 0.8) and (0.6, 1.0) at eps 0, 0.005 -> means 0.5, 0.9
  cells.push_back(cell("a", "iss3d", "rotate x 5deg"));
  cells.back().result.rows = {{"repeatability", 0.0, 0.4}, {"repeatability", 0.005, 0.8}, {"keypoints_source", {}, 7}};
  cells.push_back(cell("b", "iss3d", "rotate x 5deg"));
  cells.back().result.rows = {{"repeatability", 0.0, 0.6}, {"repeatability", 0.005, 1.0}};
  cells.push_back(cell("c", "susan", "rotate x 5deg"));
  cells.back().result.rows = {{"repeatability", 0.0, 0.1}, {"repeatability", 0.005, 0.3}};
  cells.push_back(cell("d", "susan", "rotate x 5deg"));  // failed cells never count
  cells.back().result.ok = false;
  cells.back().result.rows = {{"repeatability", 0.0, 1.0}};
  const auto curves = aggregate_curves(cells, "repeatability");
  REQUIRE(curves.size() == 2);
  CHECK(curves[0].series == "iss3d");
  REQUIRE(curves[0].x.size() == 2);
  CHECK(curves[0].mean[0] == Approx(0.5));
  CHECK(curves[0].mean[1] == Approx(0.9));
  CHECK(curves[0].n[1] == 2);
  CHECK(curves[1].series == "susan");
  CHECK(curves[1].mean[0] == Approx(0.1));
  const auto f = reference_findings(cells);
  REQUIRE(f.size() >= 3);
  CHECK(f[0].verdict == "holds");  // iss3d best: mean 0.7 against susan's 0.2
  CHECK(f[0].ours.find("iss3d best (mean 0.700") != std::string::npos);
  CHECK(f[1].verdict == "holds");  // susan worst
  CHECK(f[2].ours == "ISS3D 0.900 at 0.5 cm");
  CHECK(f[2].verdict == "holds");
  CHECK(f.back().verdict == "not measured");
}

TEST_CASE("workers: a detector that segfaults or aborts fails its cell with the signal, the study goes on") {
  const std::string dir = scene_dir("study_crash");
  test::write_file(dir + "/crash.yaml",
                   replace(kStudy, "{base: base.yaml}",
                           "{base: base.yaml, detector: [test_crash, {test_crash: {mode: segv}}, "
                           "{test_crash: {mode: abort}}]}"));
  const auto cells = run_study(dir + "/crash.yaml", dir + "/out", 2);
  REQUIRE(cells.size() == 12);
  size_t ok = 0, segv = 0, abrt = 0;
  for (const auto& c : cells) {
    if (c.result.ok) {
      ++ok;
      CHECK(c.result.rows.size() == 31 + 3);
    }
    if (c.result.reason == "worker killed by SIGSEGV") ++segv;
    if (c.result.reason == "worker killed by SIGABRT") ++abrt;
  }
  CHECK(ok == 4);
  CHECK(segv == 4);
  CHECK(abrt == 4);
  std::ifstream report(dir + "/out/report.md");
  std::stringstream ss;
  ss << report.rdbuf();
  CHECK(ss.str().find("SIGSEGV") != std::string::npos);
}

TEST_CASE("a swept or crossed Nres length is range-checked before the detector or descriptor runs") {
  // 900res passes the parse-time check (it is a multiple, not metres); at this
  // scene's ~2 cm resolution it is ~18 m, over fpfh's 10 m limit. Without the
  // check the cell would search a radius covering the scene for every key point.
  const std::string dir = scene_dir("study_res_range");
  test::write_file(dir + "/big.yaml",
                   replace(replace(kStudy, "kind: repeatability", "kind: matching"), "{base: base.yaml}",
                           "{base: base.yaml, descriptor: [{fpfh: {radius: 900res}}]}"));
  const auto r = test::run_cli({"--plugin-path", REGLAB_STUDY_PLUGIN_DIR, "-q", "study", dir + "/big.yaml", "-o",
                                dir + "/out", "--jobs", "1"});
  INFO(r.err);
  // failed cells are results, and the store holds them; but a study with not one
  // cell ok produced nothing: exit 1 saying so (issue 16; it was exit 0)
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.err, Catch::Contains("reglab: failed: every cell of study") && Catch::Contains("manifest.json"));
  const auto cells = read_results(dir + "/out/results.sqlite");
  REQUIRE(cells.size() == 4);  // rotations about x and z by 5 and 40 degrees
  for (const auto& c : cells) {
    CHECK_FALSE(c.result.ok);
    CHECK_THAT(c.result.reason, Catch::Contains("900res resolves to") && Catch::Contains("out of range"));
    CHECK_THAT(c.result.reason, Catch::Contains("big.yaml:"));
  }
}

TEST_CASE("resume: kill -9 in the middle, then --resume, gives exactly the rows of an uninterrupted run") {
  const std::string dir = scene_dir("study_kill");
  const std::string gate = dir + "/gate";
  // cells run in order with one job: (t0 ok), (t0 wait) blocks until the gate exists
  test::write_file(dir + "/kill.yaml",
                   replace(kStudy, "{base: base.yaml}",
                           "{base: base.yaml, detector: [test_crash, {test_crash: {mode: wait, file: " + gate + "}}]}"));
  const std::string out = dir + "/out";
  kill_after_first_commit(dir + "/kill.yaml", out, gate);
  const auto [a, b] = resumed_and_uninterrupted(dir + "/kill.yaml", out, dir + "/whole");
  CHECK(a.size() == 8 * 34);
  CHECK(a == b);
  // without --resume an existing output is refused
  const auto again = test::run_cli({"--plugin-path", REGLAB_STUDY_PLUGIN_DIR, "study", dir + "/kill.yaml", "-o", out});
  CHECK(again.exit_code == 2);
  CHECK(again.err.find("--resume") != std::string::npos);
}

TEST_CASE("jobs and threads do not change the numbers, shards merge, merge refuses what does not fit") {
  const std::string dir = scene_dir("study_jobs");
  // a real pipeline (FPFH, RANSAC, ICP) on the generated scene: alignment over a sweep
  test::write_file(dir + "/align.yaml", replace(replace(kStudy, "kind: repeatability", "kind: alignment"),
                                                "degrees: [5, 40]", "degrees: [10]") +
                                            "sweep: {param: descriptor.radius, from: 8cm, to: 10cm, steps: 2}\n");
  auto run = [&](const std::string& name, std::vector<std::string> extra) {
    std::vector<std::string> args = {"--plugin-path", REGLAB_STUDY_PLUGIN_DIR, "-q", "study", dir + "/align.yaml",
                                     "-o", dir + "/" + name};
    args.insert(args.end(), extra.begin(), extra.end());
    const auto r = test::run_cli(args);
    INFO(r.err);
    REQUIRE(r.exit_code == 0);
  };
  run("j1", {"--jobs", "1"});
  run("j2", {"--jobs", "2"});
  const auto one = rows_of(dir + "/j1");
  REQUIRE(one.size() == 4 * 9);
  CHECK(one == rows_of(dir + "/j2"));
  // every alignment of a 10 deg rotated copy succeeds within one voxel leaf
  for (const auto& c : read_results(dir + "/j1/results.sqlite"))
    for (const auto& r : c.result.rows)
      if (r.metric == "rmse") CHECK(r.value < 0.02);  // within one voxel leaf (2 cm)
  run("s0", {"--shard", "0/2"});
  run("s1", {"--shard", "1/2"});
  const auto missing = test::run_cli({"merge", dir + "/s0", "-o", dir + "/m0"});
  CHECK(missing.exit_code == 2);
  CHECK(missing.err.find("2 of 4 cells are missing") != std::string::npos);
  const auto merged = test::run_cli({"merge", dir + "/s0", dir + "/s1", "-o", dir + "/m"});
  INFO(merged.err);
  REQUIRE(merged.exit_code == 0);
  CHECK(rows_of(dir + "/m") == one);
  CHECK(fs::exists(dir + "/m/results.csv"));
  CHECK(fs::exists(dir + "/m/report.md"));
  // one figure per experiment and dataset, in both formats, plus the timing bars
  for (const char* f : {"small-files-moved-copy.svg", "small-files-moved-copy.png", "small-timings.png"}) {
    INFO(f);
    CHECK(fs::exists(dir + "/m/figures/" + f));
    CHECK((fs::exists(dir + "/m/figures/" + f) && fs::file_size(dir + "/m/figures/" + f) > 1000));
  }
  // a duplicate cell with other numbers is refused, naming the cell
  fs::copy(dir + "/s0", dir + "/s0b", fs::copy_options::recursive);
  {
    sqlite3* h = nullptr;
    REQUIRE(sqlite3_open((dir + "/s0b/results.sqlite").c_str(), &h) == SQLITE_OK);
    REQUIRE(sqlite3_exec(h, "UPDATE rows SET value = value + 1 WHERE n = 0", nullptr, nullptr, nullptr) == SQLITE_OK);
    sqlite3_close(h);
  }
  const auto conflict = test::run_cli({"merge", dir + "/s0", dir + "/s0b", dir + "/s1", "-o", dir + "/m3"});
  CHECK(conflict.exit_code == 2);
  CHECK(conflict.err.find("with different results") != std::string::npos);
  // another study is refused by its hash
  test::write_file(dir + "/other.yaml", replace(kStudy, "seed: 3", "seed: 9"));
  const auto o = test::run_cli({"--plugin-path", REGLAB_STUDY_PLUGIN_DIR, "-q", "study", dir + "/other.yaml", "-o",
                                dir + "/other"});
  REQUIRE(o.exit_code == 0);
  const auto refused = test::run_cli({"merge", dir + "/s0", dir + "/other", "-o", dir + "/m2"});
  CHECK(refused.exit_code == 2);
  CHECK(refused.err.find("another study") != std::string::npos);
  // the tidy CSV has the columns of DESIGN 6
  std::ifstream csv(dir + "/j1/results.csv");
  std::string header;
  std::getline(csv, header);
  CHECK(header.rfind("study,cell,dataset,frame,transform,detector,descriptor,aligner,refiner,parameter,x,metric,value,"
                     "seconds",
                     0) == 0);
}

namespace {
std::string slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void sql(const std::string& db, const std::string& statement) {
  sqlite3* h = nullptr;
  REQUIRE(sqlite3_open(db.c_str(), &h) == SQLITE_OK);
  char* err = nullptr;
  const int rc = sqlite3_exec(h, statement.c_str(), nullptr, nullptr, &err);
  INFO(statement << ": " << (err ? err : ""));
  sqlite3_free(err);
  sqlite3_close(h);
  REQUIRE(rc == SQLITE_OK);
}
}  // namespace

TEST_CASE("alignment cells record the verdict, and a store written before verdicts resumes, its cells unrecorded") {
  const std::string dir = scene_dir("study_verdict");
  // two alignments of a 10 degree rotated copy (about x and about z): both recovered
  test::write_file(dir + "/align.yaml",
                   replace(replace(kStudy, "kind: repeatability", "kind: alignment"), "degrees: [5, 40]", "degrees: [10]"));
  const std::vector<std::string> base = {"--plugin-path", REGLAB_STUDY_PLUGIN_DIR, "-q", "study", dir + "/align.yaml",
                                         "-o", dir + "/out"};
  const auto first = test::run_cli(base);
  INFO(first.err);
  REQUIRE(first.exit_code == 0);
  const auto whole = rows_of(dir + "/out");
  const auto cells = read_results(dir + "/out/results.sqlite");
  REQUIRE(cells.size() == 2);
  for (const auto& c : cells) {
    INFO(c.cell.transform_label);
    CHECK(c.result.verdict == "ok");
  }
  // overall, and per pipeline and transform (one cell each)
  CHECK_THAT(slurp(dir + "/out/report.md"), Catch::Contains("registration verdicts") &&
                                                Catch::Contains("2 ok, 0 weak, 0 failed") &&
                                                Catch::Contains("| 1 / 0 / 0 |"));
  const auto manifest = nlohmann::json::parse(slurp(dir + "/out/manifest.json"));
  CHECK(manifest["verdicts"]["ok"] == 2);
  CHECK(manifest["verdicts"]["unrecorded"] == 0);
  {
    std::ifstream csv(dir + "/out/results.csv");
    std::string line;
    std::getline(csv, line);
    CHECK_THAT(line, Catch::EndsWith(",verdict"));
    std::getline(csv, line);
    CHECK_THAT(line, Catch::EndsWith(",ok"));
  }

  // the store as reglab wrote it before verdicts: no verdict column; and
  // interrupted, the second cell not committed
  const std::string db = dir + "/out/results.sqlite";
  sql(db, "ALTER TABLE cells DROP COLUMN verdict");
  const std::string second = cells[1].cell.id;
  sql(db, "DELETE FROM rows WHERE cell = '" + second + "'; DELETE FROM timings WHERE cell = '" + second +
              "'; DELETE FROM cells WHERE id = '" + second + "'");
  auto resume = base;
  resume.push_back("--resume");
  const auto resumed = test::run_cli(resume);
  INFO(resumed.err);
  REQUIRE(resumed.exit_code == 0);
  CHECK(rows_of(dir + "/out") == whole);  // nothing lost, nothing twice
  const auto after = read_results(db);
  REQUIRE(after.size() == 2);
  for (const auto& c : after) CHECK(c.result.verdict == (c.cell.id == second ? "ok" : ""));
  CHECK_THAT(slurp(dir + "/out/report.md"),
             Catch::Contains("1 ok, 0 weak, 0 failed (1 stored before verdicts were recorded)"));
  const auto manifest2 = nlohmann::json::parse(slurp(dir + "/out/manifest.json"));
  CHECK(manifest2["verdicts"]["ok"] == 1);
  CHECK(manifest2["verdicts"]["unrecorded"] == 1);
  // and a merge with the old cell takes it as it is
  const auto merged = test::run_cli({"merge", dir + "/out", "-o", dir + "/merged"});
  INFO(merged.err);
  REQUIRE(merged.exit_code == 0);
  CHECK(rows_of(dir + "/merged") == whole);
}

namespace {

// Experiment 4 on a short stretch of the simulated room pan (views 10 degrees
// apart, every noise term on): the paper's 2 x 2 of refiners x coarse alignment.
const char* kSequenceStudy = R"(reglab: 1
study: seq
kind: sequence
seed: 5
data:
  - {kinect2: {mode: simulate, trajectory: pan360, views: 36, seed: 1}, pairs: sequence, max_pairs: 3, label: pan}
matrix: {base: base.yaml, refiner: [icp_point_to_point, icp_point_to_plane]}
coarse: [true, false]
)";

// The study pipeline at a 2 cm voxel on the simulated views: paper-best's stages.
std::string sequence_dir(const std::string& name) {
  const std::string dir = test::temp_dir(name);
  test::write_file(dir + "/base.yaml", R"(reglab: 1
name: base
preprocess:
  - voxel_grid: {leaf: 2cm}
  - normals: {radius: 3res}
detector:   {iss3d: {salient_radius: 6res, non_max_radius: 4res}}
descriptor: {shot: {radius: 10res}}
aligner:    {ransac: {max_iterations: 20000, inlier_threshold: 2.5res}}
refiner:    {icp_point_to_plane: {max_correspondence_distance: 3res, max_iterations: 30}}
)");
  return dir;
}

double row_value(const CellResult& r, const std::string& metric, std::optional<double> x = std::nullopt) {
  for (const auto& row : r.rows)
    if (row.metric == metric && row.x == x) return row.value;
  FAIL("no row " << metric << (x ? " at x = " + std::to_string(*x) : std::string()));
  return 0;
}

}  // namespace

TEST_CASE("sequence kind: bad input is an InputError at its line, before anything runs") {
  const std::string dir = sequence_dir("study_sequence_bad");
  SECTION("a sequence option in another kind") {
    const InputError e =
        parse_error(scene_dir("study_sequence_bad_kind"), replace(kStudy, "matrix:", "coarse: [true, false]\nmatrix:"));
    CHECK(e.message() == "`coarse` is an option of the sequence kind, not of 'repeatability'");
    CHECK(e.where().line == 9);
  }
  SECTION("a transform on a sequence") {
    const InputError e =
        parse_error(dir, replace(kSequenceStudy, "matrix:", "transforms:\n  - {rotate: {axis: [z], degrees: [5]}}\nmatrix:"));
    CHECK(e.message().find("takes no transforms") != std::string::npos);
    CHECK(e.where().line == 8);
  }
  SECTION("a non-boolean coarse, an unknown odometry") {
    const InputError b = parse_error(dir, replace(kSequenceStudy, "coarse: [true, false]", "coarse: [true, maybe]"));
    CHECK(b.message() == "`coarse` must be true or false, not 'maybe'");
    CHECK(b.where().line == 8);
    const InputError o = parse_error(dir, kSequenceStudy + std::string("odometry: frame-to-modl\n"));
    CHECK(o.fix() == "did you mean 'frame-to-model'?");
    CHECK(o.where().line == 9);
  }
  SECTION("pair data for the sequence kind, sequence data for a pair kind") {
    const InputError e = parse_error(dir, replace(kSequenceStudy, "pairs: sequence", "pairs: neighbours"));
    CHECK(e.message().find("no `pairs: sequence` data") != std::string::npos);
    const InputError f = parse_error(
        dir, "reglab: 1\nstudy: x\ndata:\n  - {kinect2: {mode: simulate, views: 4}, pairs: sequence}\n"
             "experiments:\n  - {name: rep, kind: repeatability, data: [0], matrix: {base: base.yaml}}\n");
    CHECK(f.message().find("only the sequence kind runs") != std::string::npos);
    CHECK(f.where().line == 6);
  }
}

TEST_CASE("sequence kind: the paper's 2 x 2 on a short pan, rows are the sequence module's, checked by hand") {
  const std::string dir = sequence_dir("study_sequence");
  Registry registry = study_registry();
  const StudySpec spec = parse_study(kSequenceStudy, dir + "/seq.yaml", registry);
  const auto cells = expand_cells(spec);
  // 2 refiners x coarse on/off, one cell per sequence
  REQUIRE(cells.size() == 4);
  std::set<std::string> series;
  for (const Cell& c : cells) series.insert(series_of(c));
  CHECK(series == std::set<std::string>{"iss3d-shot-icp_point_to_point coarse", "iss3d-shot-icp_point_to_point no coarse",
                                        "iss3d-shot-icp_point_to_plane coarse", "iss3d-shot-icp_point_to_plane no coarse"});
  const Cell& best = *std::find_if(cells.begin(), cells.end(), [](const Cell& c) {
    return series_of(c) == "iss3d-shot-icp_point_to_plane coarse";
  });
  CHECK(best.frame == "0..3");

  StudyCache cache;
  const CellResult r = run_cell(spec, best, registry, cache);
  INFO(r.reason);
  REQUIRE(r.ok);
  CHECK(row_value(r, "views") == 4);

  // The same sequence through the sequence module directly: the kinect2 source read
  // raw, the cell's pipeline (its seed) with its own preprocessing.
  auto source = registry.create<Source>(spec.data[0].source.plugin, spec.data[0].source.params);
  const Pipeline pipeline(cell_pipeline(spec, best, registry), registry);
  SequenceOptions so;
  so.max_frames = 4;
  const SequenceResult direct = run_sequence(so, *source, pipeline, registry);
  REQUIRE(direct.views.size() == 4);
  // cumulative error by hand (DESIGN 6): the estimate aligned on the first pose,
  // est'_k = gt_0 est_0^-1 est_k, and ||t(est'_k) - t(gt_k)||
  const Eigen::Isometry3d gt0 = *direct.views[0].truth;
  for (size_t k = 0; k < 4; ++k) {
    INFO("view " << k);
    const auto& v = direct.views[k];
    const Eigen::Isometry3d a_odo = gt0 * direct.views[0].odometry.inverse() * v.odometry;
    const Eigen::Isometry3d a_pose = gt0 * direct.views[0].pose.inverse() * v.pose;
    const double e_odo = (a_odo.translation() - v.truth->translation()).norm();
    const double e_pose = (a_pose.translation() - v.truth->translation()).norm();
    CHECK(row_value(r, "cumulative_error", static_cast<double>(k)) == Approx(e_odo).margin(1e-9));
    CHECK(row_value(r, "cumulative_error_loop", static_cast<double>(k)) == Approx(e_pose).margin(1e-9));
  }
  CHECK(row_value(r, "cumulative_error", 0.0) == Approx(0).margin(1e-12));
  CHECK(row_value(r, "final_drift_m") == row_value(r, "cumulative_error", 3.0));
  // paper-best's stages at 2 cm register views 10 degrees apart: 3 views of odometry
  // stay within 3 cm of the ground truth, no view fails
  CHECK(row_value(r, "final_drift_m") < 0.03);
  CHECK(row_value(r, "failures") == 0);

  // the refiner alone from the previous pose also runs, and is its own cell
  const Cell& nocoarse = *std::find_if(cells.begin(), cells.end(), [](const Cell& c) {
    return series_of(c) == "iss3d-shot-icp_point_to_plane no coarse";
  });
  CHECK(nocoarse.id != best.id);
  const CellResult n = run_cell(spec, nocoarse, registry, cache);
  INFO(n.reason);
  REQUIRE(n.ok);
  CHECK(row_value(n, "views") == 4);
  CHECK(std::isfinite(row_value(n, "final_drift_m")));
}

TEST_CASE("sequence kind: kill -9 in the middle, then --resume, gives exactly the rows of an uninterrupted run") {
  const std::string dir = sequence_dir("study_sequence_kill");
  const std::string gate = dir + "/gate";
  // two cells with one job, in order: iss3d, then a detector that blocks until the gate exists
  test::write_file(dir + "/kill.yaml",
                   replace(replace(replace(kSequenceStudy, "max_pairs: 3", "max_pairs: 2"),
                                   "refiner: [icp_point_to_point, icp_point_to_plane]",
                                   "detector: [iss3d, {test_crash: {mode: wait, file: " + gate + "}}]"),
                           "coarse: [true, false]", "coarse: [true]"));
  const std::string out = dir + "/out";
  kill_after_first_commit(dir + "/kill.yaml", out, gate);
  const auto [a, b] = resumed_and_uninterrupted(dir + "/kill.yaml", out, dir + "/whole");
  // per cell: 3 views x (cumulative error, rotation error) x (odometry, loop) + 2 x 6 scalars + 4 counts
  CHECK(a.size() == 2 * (3 * 2 * 2 + 2 * 6 + 4));
  CHECK(a == b);
  const auto cells = read_results(out + "/results.sqlite");
  REQUIRE(cells.size() == 2);
  for (const auto& c : cells) CHECK(c.result.ok);
  // the report draws the cumulative error and prints the paper's numbers beside ours
  std::ifstream report(out + "/report.md");
  std::stringstream ss;
  ss << report.rdbuf();
  CHECK(ss.str().find("## seq (sequence)") != std::string::npos);
  CHECK(ss.str().find("figures/seq-pan.png") != std::string::npos);
  CHECK(ss.str().find("| 18 cm |") != std::string::npos);
  CHECK(fs::exists(out + "/figures/seq-pan.png"));
}

namespace {

// 20000 seeded random points in a 0.5 m cube (every neighbourhood different, so
// no two key points share a descriptor) and a base pipeline beside it: a 2 cm
// voxel grid, normals, every 20th point a key point, FPFH.
std::string random_cloud_dir(const std::string& name) {
  const std::string dir = test::temp_dir(name);
  Cloud cloud;
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> u(0.0f, 0.5f);
  for (int i = 0; i < 20000; ++i) {
    Point p;
    p.x = u(rng);
    p.y = u(rng);
    p.z = 1.0f + u(rng);
    cloud.push_back(p);
  }
  save_cloud(dir + "/cloud.pcd", cloud);
  write_fast_base(dir, true);
  return dir;
}

const char* kProtocols = R"(reglab: 1
study: protocols
kind: matching
seed: 3
data:
  - {files: {paths: [cloud.pcd]}, pairs: exact_copy, label: copies exact}
  - {files: {paths: [cloud.pcd]}, pairs: moved_copy, label: copies moved}
transforms:
  - {translate: {random: [0.5m]}}
matrix: {base: base.yaml, descriptor: [fpfh, shot]}
sweep: {param: descriptor.radius, values: [8cm]}
)";

}  // namespace

TEST_CASE("exact_copy: under a pure translation every key point matches its own image, the resampled copy does not") {
  const std::string dir = random_cloud_dir("study_exact_copy");
  test::write_file(dir + "/protocols.yaml", kProtocols);
  Registry registry = study_registry();
  const StudySpec spec = parse_study(kProtocols, dir + "/protocols.yaml", registry);
  const auto cells = expand_cells(spec);
  REQUIRE(cells.size() == 4);  // 2 protocols x 2 descriptors
  // the protocol is part of the configuration: other ids, the moved copy's as before the exact copy existed
  std::set<std::string> exact, moved;
  for (const Cell& c : cells) (c.dataset == "copies exact" ? exact : moved).insert(c.id);
  CHECK(exact.size() == 2);
  CHECK(moved.size() == 2);
  for (const auto& id : exact) CHECK_FALSE(moved.count(id));
  const auto moved_alone =
      expand_cells(parse_study(replace(kProtocols, "  - {files: {paths: [cloud.pcd]}, pairs: exact_copy, label: copies exact}\n", ""),
                               dir + "/protocols.yaml", registry));
  REQUIRE(moved_alone.size() == 2);
  for (const Cell& c : moved_alone) CHECK(moved.count(c.id));

  for (const StoredCell& s : run_study(dir + "/protocols.yaml", dir + "/out", 1)) {
    INFO(s.cell.dataset << " " << s.cell.descriptor << ": " << s.result.reason);
    REQUIRE(s.result.ok);
    const double rate = row_value(s.result, "success_rate", s.cell.x);
    const double correspondences = row_value(s.result, "correspondences", s.cell.x);
    const double keypoints = row_value(s.result, "keypoints_source");
    if (s.cell.dataset == "copies exact") {
      // by hand: the copy is the voxelised cloud moved by 0.5 m, point for point; key
      // point i of the copy is source key point i moved; FPFH and SHOT see the same
      // neighbourhood translated, so each source descriptor's nearest is its own image
      CHECK(row_value(s.result, "keypoints_target") == keypoints);
      CHECK(keypoints > 100);
      CHECK(correspondences > 0.9 * keypoints);  // every key point with a valid descriptor
      CHECK(rate == 1.0);
      CHECK(row_value(s.result, "correct", s.cell.x) == correspondences);
    } else {
      // the copy voxelised after the move: other points, other key points
      CHECK(rate < 1.0);
    }
  }
  // the report puts both protocols side by side, and counts per curve point
  const std::string report = slurp(dir + "/out/report.md");
  CHECK_THAT(report, Catch::Contains("## The paper's protocol beside ours") &&
                         Catch::Contains("| copies exact / copies moved | best descriptor radius for test_crash-fpfh |") &&
                         Catch::Contains("| dataset | transform | series | x | cells | success_rate | keypoints_source |"));
}

TEST_CASE("one cell id, one motion: a random translation does not depend on where its data entry is written") {
  // the direction of `translate: {random: ...}` is drawn from what the cell id
  // hashes; it was drawn from the entry's position, so the moved copy below (entry
  // 1 in one file, entry 0 in the other) had one id and two motions
  const std::string dir = random_cloud_dir("study_motion_seed");
  const std::string exact = "  - {files: {paths: [cloud.pcd]}, pairs: exact_copy, label: copies exact}\n";
  const std::string moved = "  - {files: {paths: [cloud.pcd]}, pairs: moved_copy, label: copies moved}\n";
  const std::string swapped = replace(replace(kProtocols, exact + moved, moved + exact), "descriptor: [fpfh, shot]",
                                      "descriptor: [fpfh]");
  const std::string first = replace(kProtocols, "descriptor: [fpfh, shot]", "descriptor: [fpfh]");
  REQUIRE(swapped != first);
  std::map<std::string, std::vector<ResultRow>> rows[2];
  int k = 0;
  for (const std::string& text : {first, swapped}) {
    const std::string file = dir + "/s" + std::to_string(k) + ".yaml";
    test::write_file(file, text);
    for (const StoredCell& s : run_study(file, dir + "/out" + std::to_string(k), 1)) rows[k][s.cell.id] = s.result.rows;
    ++k;
  }
  REQUIRE(rows[0].size() == 2);
  for (const auto& [id, r0] : rows[0]) {
    REQUIRE(rows[1].count(id));
    const auto& r1 = rows[1].at(id);
    REQUIRE(r0.size() == r1.size());
    for (size_t i = 0; i < r0.size(); ++i) {
      INFO(id << " " << r0[i].metric);
      CHECK(r0[i].metric == r1[i].metric);
      CHECK(r0[i].value == r1[i].value);  // bit for bit: the same copy, moved the same way
    }
  }
}

TEST_CASE("free space in studies: each camera moves with its frame, so right answers keep their ok") {
  // capture0001 (an organized Kinect capture) against copies of itself, resampled
  // after the move and moved point for point: the target camera is the capture's
  // moved by the cell's transform. Were it left where the capture was taken, the
  // registered source would stand in front of it (a false failure), or the copy
  // would have no view at all (no row).
  const std::string dir = test::temp_dir("study_free_space");
  const std::string capture = test::data_file("pcl-pairwise/capture0001.pcd");
  test::write_file(dir + "/free.yaml", "reglab: 1\nstudy: free\nkind: alignment\nseed: 3\ndata:\n"
                                       "  - {files: {paths: [" + capture + "]}, pairs: moved_copy, label: moved}\n"
                                       "  - {files: {paths: [" + capture + "]}, pairs: exact_copy, label: exact}\n"
                                       "transforms:\n  - {rotate: {axis: [z], degrees: [40]}}\n"
                                       "  - {translate: {random: [1m]}}\n"
                                       "matrix: {base: " + std::string(REGLAB_SOURCE_DIR) +
                                       "/pipelines/studies/base-2cm.yaml}\n");
  const auto cells = run_study(dir + "/free.yaml", dir + "/out", 1);
  REQUIRE(cells.size() == 4);
  for (const StoredCell& c : cells) {
    INFO(c.cell.dataset << " " << c.cell.transform_label << ": " << c.result.reason);
    CHECK(c.result.verdict == "ok");
    CHECK(row_value(c.result, "rte_m") < 0.01);
    CHECK(row_value(c.result, "free_space_violation") < 0.01);  // a row: both cameras were there
  }
}

TEST_CASE("which wins: the highest recall, then the lowest mean RTE, with the runner-up (hand-computed)") {
  auto cell = [](const std::string& refiner, const std::string& transform, double success, double rte) {
    StoredCell s;
    s.cell.id = refiner + transform + std::to_string(success) + std::to_string(rte);
    s.cell.experiment_name = "refiners";
    s.cell.kind = "alignment";
    s.cell.dataset = "copies";
    s.cell.detector = "iss3d";
    s.cell.descriptor = "fpfh";
    s.cell.refiner = refiner;
    s.cell.transform_label = transform;
    s.result.ok = true;
    s.result.rows = {{"success", {}, success}, {"rte_m", {}, rte}};
    return s;
  };
  // under "rotate z 5deg": gicp recovers 2 of 2 (RTE 0.01, 0.03: mean 0.02), point-to-plane
  // 2 of 2 (0.01, 0.05: mean 0.03), colored_icp 1 of 2 (0.001 and 0.9): gicp wins on
  // RTE at equal recall. Under "translate 1m": colored_icp 2 of 2 wins on recall over
  // gicp 1 of 2, although gicp's one pair is closer. A failed cell never counts.
  std::vector<StoredCell> cells = {
      cell("gicp", "rotate z 5deg", 1, 0.01),        cell("gicp", "rotate z 5deg", 1, 0.03),
      cell("icp_point_to_plane", "rotate z 5deg", 1, 0.01), cell("icp_point_to_plane", "rotate z 5deg", 1, 0.05),
      cell("colored_icp", "rotate z 5deg", 1, 0.001), cell("colored_icp", "rotate z 5deg", 0, 0.9),
      cell("colored_icp", "translate 1m", 1, 0.02),  cell("colored_icp", "translate 1m", 1, 0.04),
      cell("gicp", "translate 1m", 1, 0.001),        cell("gicp", "translate 1m", 0, 0.5)};
  cells.push_back(cell("icp_point_to_plane", "translate 1m", 1, 0.0));
  cells.back().result.ok = false;  // failed: not a third series under translation
  // under "rotate z 40deg": 1.00 and 1.05 mm at recall 1 are a tie (under 0.1 mm apart)
  cells.push_back(cell("gicp", "rotate z 40deg", 1, 0.00105));
  cells.push_back(cell("icp_point_to_plane", "rotate z 40deg", 1, 0.001));
  const auto w = alignment_winners(cells);
  // ordered by experiment, dataset, transform label ("rotate z 40deg" < "rotate z 5deg")
  REQUIRE(w.size() == 3);
  CHECK(w[0].transform == "rotate z 40deg");
  CHECK(w[0].series == "iss3d-fpfh-icp_point_to_plane");
  CHECK(w[0].tie);
  CHECK(w[1].transform == "rotate z 5deg");
  CHECK(w[1].series == "iss3d-fpfh-gicp");
  CHECK(w[1].recall == 1.0);
  CHECK(w[1].rte_m == Approx(0.02));
  CHECK(w[1].runner_up == "iss3d-fpfh-icp_point_to_plane");
  CHECK(w[1].runner_up_rte_m == Approx(0.03));
  CHECK(w[1].series_compared == 3);
  CHECK_FALSE(w[1].tie);  // 10 mm apart
  CHECK(w[2].transform == "translate 1m");
  CHECK(w[2].series == "iss3d-fpfh-colored_icp");
  CHECK(w[2].recall == 1.0);
  CHECK(w[2].runner_up == "iss3d-fpfh-gicp");
  CHECK(w[2].runner_up_recall == Approx(0.5));
  CHECK(w[2].series_compared == 2);
  CHECK_FALSE(w[2].tie);
  // the aligner is named unless it is ransac
  Cell c;
  c.detector = "iss3d", c.descriptor = "fpfh", c.refiner = "gicp", c.aligner = "fgr";
  CHECK(series_of(c) == "iss3d-fpfh-fgr-gicp");
  c.aligner = "ransac";
  CHECK(series_of(c) == "iss3d-fpfh-gicp");
}

TEST_CASE("which wins a sequence: the fewest failed views, then the lowest mean ATE, by odometry and with loop closure (hand-computed)") {
  auto cell = [](const std::string& dataset, const std::string& refiner, double failures, double ate, double ate_loop) {
    StoredCell s;
    s.cell.id = dataset + refiner + std::to_string(failures) + std::to_string(ate) + std::to_string(ate_loop);
    s.cell.experiment_name = "sequence";
    s.cell.kind = "sequence";
    s.cell.dataset = dataset;
    s.cell.detector = "iss3d";
    s.cell.descriptor = "fpfh";
    s.cell.refiner = refiner;
    s.result.ok = true;
    s.result.rows = {{"failures", {}, failures}, {"ate_rmse_m", {}, ate}};
    if (ate_loop >= 0) s.result.rows.push_back({"ate_rmse_m_loop", {}, ate_loop});
    return s;
  };
  // pan, two seeds each: gicp 0 failed views, ATE 0.3 and 0.5 mm (mean 0.4); point-to-plane
  // 0 and 0 failed, ATE 0.8 and 0.6 mm (mean 0.7); colored_icp the lowest ATE (0.1 mm)
  // but 1 failed view in one run (mean 0.5): gicp wins, point-to-plane is the runner-up.
  // With loop closure only gicp (0.2, 0.2 mm) and point-to-plane (0.25, 0.27 mm) ran it:
  // means 0.2 and 0.26 mm, under 0.1 mm apart, a tie. orbit: one series, no sentence.
  std::vector<StoredCell> cells = {
      cell("pan", "gicp", 0, 0.0003, 0.0002),          cell("pan", "gicp", 0, 0.0005, 0.0002),
      cell("pan", "icp_point_to_plane", 0, 0.0008, 0.00025), cell("pan", "icp_point_to_plane", 0, 0.0006, 0.00027),
      cell("pan", "colored_icp", 1, 0.0001, -1),        cell("pan", "colored_icp", 0, 0.0001, -1),
      cell("orbit", "gicp", 0, 0.001, -1)};
  cells.push_back(cell("pan", "symmetric_icp", 0, 0.0, 0.0));
  cells.back().result.ok = false;  // failed: never counts
  const auto odometry = sequence_winners(cells, false);
  REQUIRE(odometry.size() == 1);
  CHECK(odometry[0].dataset == "pan");
  CHECK(odometry[0].series == "iss3d-fpfh-gicp");
  CHECK(odometry[0].ate_m == Approx(0.0004));
  CHECK(odometry[0].failures == 0);
  CHECK(odometry[0].runner_up == "iss3d-fpfh-icp_point_to_plane");
  CHECK(odometry[0].runner_up_ate_m == Approx(0.0007));
  CHECK(odometry[0].series_compared == 3);
  CHECK_FALSE(odometry[0].tie);  // 0.3 mm apart
  const auto loop = sequence_winners(cells, true);
  REQUIRE(loop.size() == 1);
  CHECK(loop[0].series == "iss3d-fpfh-gicp");
  CHECK(loop[0].runner_up == "iss3d-fpfh-icp_point_to_plane");
  CHECK(loop[0].runner_up_ate_m == Approx(0.00026));
  CHECK(loop[0].series_compared == 2);
  CHECK(loop[0].tie);
  // colored_icp's lower ATE does not beat fewer failures: swap its failed run and it leads
  cells[4].result.rows[0].value = 0;
  CHECK(sequence_winners(cells, false)[0].series == "iss3d-fpfh-colored_icp");
}

TEST_CASE("the protocol table: the paper's number, ours under each protocol, a verdict each, why (hand-computed)") {
  auto cell = [](const std::string& dataset, const std::string& pairs, double x, double rate) {
    StoredCell s;
    s.cell.id = dataset + std::to_string(x) + std::to_string(rate);
    s.cell.experiment_name = "matching";
    s.cell.kind = "matching";
    s.cell.dataset = dataset;
    s.cell.detector = "iss3d";
    s.cell.descriptor = "shot";
    s.cell.transform_label = "translate 0.5m";
    s.cell.parameter = "descriptor.radius";
    s.cell.x = x;
    s.cell.config = nlohmann::json{{"data", {{"pairs", pairs}, {"source", {{"plugin", "files"}, {"params", {{"paths", "a.pcd"}}}}}}}}.dump();
    s.result.ok = true;
    s.result.rows = {{"success_rate", x, rate}};
    return s;
  };
  // two frames per point: exact 1.0, 1.0 at 4 cm and 0.98, 1.0 at 6 cm (means 1.00, 0.99);
  // moved 0.2, 0.4 at 4 cm and 0.31, 0.33 at 6 cm (means 0.30, 0.32)
  std::vector<StoredCell> cells = {cell("copies exact", "exact_copy", 0.04, 1.0), cell("copies exact", "exact_copy", 0.04, 1.0),
                                   cell("copies exact", "exact_copy", 0.06, 0.98), cell("copies exact", "exact_copy", 0.06, 1.0),
                                   cell("copies moved", "moved_copy", 0.04, 0.2), cell("copies moved", "moved_copy", 0.04, 0.4),
                                   cell("copies moved", "moved_copy", 0.06, 0.31), cell("copies moved", "moved_copy", 0.06, 0.33)};
  const auto rows = protocol_findings(cells);
  REQUIRE(rows.size() == 2);
  CHECK(rows[0].source == "copies exact / copies moved");
  CHECK(rows[0].what == "iss3d-shot success rate under translation");
  CHECK(rows[0].paper == "> 0.99");
  CHECK(rows[0].exact == "1.000 (best, at radius 4.0 cm)");
  CHECK(rows[0].exact_verdict == "holds");
  CHECK(rows[0].moved == "0.320 (best, at radius 6.0 cm)");
  CHECK(rows[0].moved_verdict == "does not hold");
  CHECK_THAT(rows[0].why, Catch::Contains("resampled"));
  CHECK(rows[1].what == "best descriptor radius for iss3d-shot");
  CHECK(rows[1].paper == "3.5-4.5 cm");
  CHECK(rows[1].exact == "4.0 cm");
  CHECK(rows[1].exact_verdict == "holds");
  CHECK(rows[1].moved == "6.0 cm");
  CHECK(rows[1].moved_verdict == "does not hold");
  // the spread behind a curve point: 0.2 and 0.4, sample standard deviation 0.1 sqrt(2)
  const auto curves = aggregate_curves(cells, "success_rate");
  REQUIRE(curves.size() == 2);
  CHECK(curves[1].dataset == "copies moved");
  CHECK(curves[1].mean[0] == Approx(0.3));
  CHECK(curves[1].sd[0] == Approx(0.1 * std::sqrt(2.0)));
  CHECK(curves[0].sd[0] == 0.0);
  // radii tied at the best value show no optimum: 1.0 at 4 and at 6 cm
  std::vector<StoredCell> tied = {cell("copies exact", "exact_copy", 0.04, 1.0), cell("copies exact", "exact_copy", 0.06, 1.0),
                                  cell("copies moved", "moved_copy", 0.04, 0.5)};
  const auto t = protocol_findings(tied);
  REQUIRE(t.size() == 2);
  CHECK(t[1].exact == "4.0-6.0 cm, tied at 1.000");
  CHECK(t[1].exact_verdict == "does not hold");
  CHECK(t[1].moved == "4.0 cm");
  CHECK(t[1].moved_verdict == "holds");
  // without a moved copy of the same source there is nothing to put beside it
  cells.resize(4);
  CHECK(protocol_findings(cells).empty());
}

TEST_CASE("paper-full.yaml: the paper's ranges at the captures' resolution under both protocols, valid") {
  Registry registry = study_registry();
  const StudySpec spec = load_study(REGLAB_SOURCE_DIR "/pipelines/studies/paper-full.yaml", registry);
  std::set<std::string> pairs;
  for (const auto& d : spec.data) pairs.insert(d.pairs == DataEntry::Pairs::ExactCopy ? "exact" : d.pairs == DataEntry::Pairs::MovedCopy ? "moved" : "other");
  CHECK(pairs.count("exact"));
  CHECK(pairs.count("moved"));
  bool matching = false;
  for (const auto& e : spec.experiments) {
    for (const auto& p : e.pipelines)
      for (const auto& f : p.preprocess) CHECK(f.plugin != "voxel_grid");  // the captures' own resolution
    if (e.kind != "matching") continue;
    matching = true;
    REQUIRE(e.sweep);
    CHECK(e.sweep->path() == "descriptor.radius");
    // 0-5 cm fine enough to show 3.5, 4.0 and 4.5 cm
    for (const double r : {0.035, 0.04, 0.045})
      CHECK(std::any_of(e.sweep->xs.begin(), e.sweep->xs.end(), [&](double x) { return std::abs(x - r) < 1e-9; }));
    CHECK(e.sweep->xs.back() == Approx(0.05));
  }
  CHECK(matching);
  // repeatability: eps 0-3 cm in 30 steps (the default), in every cell's id
  const auto cells = expand_cells(spec);
  size_t rep = 0;
  for (const Cell& c : cells)
    if (c.kind == "repeatability") {
      ++rep;
      CHECK_THAT(c.config, Catch::Contains("\"kind_params\":{\"eps_steps\":30,\"max_eps\":0.03}"));
    }
  CHECK(rep > 0);
}

TEST_CASE("beyond.yaml: the paper's best beside every new aligner and refiner, on coloured data, valid") {
  Registry registry = study_registry();
  const StudySpec spec = load_study(REGLAB_SOURCE_DIR "/pipelines/studies/beyond.yaml", registry);
  const auto cells = expand_cells(spec);
  std::set<std::string> aligners, refiners, kinds, series;
  for (const Cell& c : cells) {
    kinds.insert(c.kind);
    if (c.kind != "alignment") continue;
    aligners.insert(c.aligner), refiners.insert(c.refiner), series.insert(series_of(c));
  }
  CHECK(kinds == std::set<std::string>{"alignment", "sequence"});
  CHECK(aligners == std::set<std::string>{"ransac", "fgr", "gnc_tls"});
  CHECK(refiners == std::set<std::string>{"icp_point_to_plane", "gicp", "colored_icp", "symmetric_icp"});
  // every aligner x refiner is its own series: ransac (the paper's) unnamed
  CHECK(series.size() == 12);
  CHECK(series.count("iss3d-shot-icp_point_to_plane"));
  CHECK(series.count("iss3d-shot-fgr-colored_icp"));
  CHECK(series.count("iss3d-shot-gnc_tls-symmetric_icp"));
}

TEST_CASE("cell ids: paper-quick.yaml expands to the cells main (1c53082) stored where the plugins kept their defaults") {
  // the cells main's binary stored running `reglab study
  // pipelines/studies/paper-quick.yaml` from the repository root; the paths in
  // the cell configs are relative to it
  const fs::path cwd = fs::current_path();
  fs::current_path(REGLAB_SOURCE_DIR);
  Registry registry = study_registry();
  const auto cells = expand_cells(load_study("pipelines/studies/paper-quick.yaml", registry));
  fs::current_path(cwd);
  CHECK(cells.size() == 68);
  // The ids of the 60 cells whose plugins kept their defaults: main's store at
  // 1c53082 (study hash 74c9f012c2ae224e), in order. The 8 harris3d and susan
  // cells have other ids since those detectors' defaults became relative to the
  // cloud (issue 22): other parameters, another computation, so not resumed.
  const std::vector<std::string> kept = {
      "9e8c3e5e4656cfd7", "332e4da6cdf6e2b1", "f39176789afa0ae2", "94eab05e062ac410", "ca409d01865a3f5c", "3f5bfe12264c6732",
      "11a8758cb7955959", "f75a1cac11435b9f", "85a82a5cebc6cc73", "fc7ef1f6c81cf435", "2da15816677993f6", "ac65eddd582a78dc",
      "42a1f25e3ad2e3d0", "138b7e2179c566ae", "f01b4145f0cf11ed", "91618b48b340550b", "461f96980cf6b59a", "9e5c401d907e1290",
      "7faab5641d84b7e8", "bf81f265ae970450", "941fcc8a7e4f3736", "f538c8b5f302d41e", "3554ff265e1ec0cd", "46f4a063a6d65b0f",
      "c069c0cb2c32ef27", "81a687e499f135cf", "0d658081376e8df9", "903eb5879e2518e1", "eee1082f955dab96", "76e6feea5407234c",
      "2dfe7ba200ca10b4", "b0118afa70f1e15c", "aceb3e8107849302", "db10bddcdb14c15a", "551daa3667225ad9", "fba189b831cf9beb",
      "95525a2f64e2a3d3", "684165b5f713023b", "1786a442ee0f1575", "f53c116e20bc978d", "a4ea2089fc7f793c", "1ad44b947290fed4",
      "bc5ca5e7385521ce", "fc1a58b75ff00ed6", "d165ae6efe048b7b", "b0e73ea1ff87ec93", "ab860565104c19f1", "4f3598d47e56ed79",
      "5d492e36200585f8", "7c0bd0aa22670b20", "dcb943213fdac2f2", "cacedde51c4784ea", "b229905f74c1f8cf", "860b4116b41c3ed7",
      "39fd17950a0428bd", "e8905a516926a7f5", "1c6bf5d30752418b", "02dea5fd7d006baa", "f30f12d60c68390d", "ec20d58233148324",
  };
  std::vector<std::string> now;
  size_t changed = 0;
  for (const Cell& c : cells)
    if (c.config.find("harris3d") == std::string::npos && c.config.find("susan") == std::string::npos)
      now.push_back(c.id);
    else
      ++changed;
  CHECK(changed == 8);
  CHECK(now == kept);
}
