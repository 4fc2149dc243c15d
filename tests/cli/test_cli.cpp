// The reglab command as users meet it: help, listings, JSON, exit codes and
// one clear message (file:line:column and a fix) for every kind of bad input.
#include <algorithm>
#include <sstream>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "reglab/cloud.hpp"
#include "reglab/synthetic.hpp"
#include "test_support.hpp"

using namespace reglab;
using Catch::Matchers::Contains;

namespace {
const std::string kRefineOnly = "reglab: 1\nrefiner: {icp_point_to_plane: {max_correspondence_distance: 5cm}}\n";

struct Files {
  std::string dir, pipeline, source, target;
};

// Each test case gets its own folder: ctest runs the cases in parallel processes,
// and a shared folder let one case wipe another's files (a symbolic link vanished).
Files small_pair(const std::string& name) {
  Files f;
  f.dir = test::temp_dir("cli_pair_" + name);
  f.pipeline = f.dir + "/refine.yaml";
  test::write_file(f.pipeline, kRefineOnly);
  auto scene = make_synthetic_scene({0.03});
  f.source = f.dir + "/source.pcd";
  f.target = f.dir + "/target.ply";
  save_cloud(f.source, *scene);
  save_cloud(f.target, *transformed(*scene, make_transform(1, Eigen::Vector3d::UnitZ(), {0.01, 0, 0})));
  test::write_file(f.dir + "/truth.txt", "0.9998477 -0.0174524 0 0.01\n0.0174524 0.9998477 0 0\n0 0 1 0\n0 0 0 1\n");
  return f;
}
}  // namespace

TEST_CASE("every command has --help and exits 0") {
  // the commands as `reglab --help` lists them: a new subcommand is covered here
  const auto top = test::run_cli({"--help"});
  REQUIRE(top.exit_code == 0);
  const std::string list = top.out.substr(top.out.find("Subcommands:"));
  std::vector<std::string> commands;
  std::istringstream lines(list);
  for (std::string line; std::getline(lines, line);)
    if (line.size() > 2 && line[0] == ' ' && line[1] == ' ' && line[2] != ' ')
      commands.push_back(line.substr(2, line.find(' ', 2) - 2));
  INFO(list);
  CHECK(commands.size() >= 8);  // plugins validate run simulate reconstruct study merge check-plugin
  for (const char* c : {"plugins", "validate", "run", "simulate", "reconstruct", "study", "merge", "check-plugin"})
    CHECK(std::find(commands.begin(), commands.end(), c) != commands.end());
  for (const auto& c : commands) {
    const auto r = test::run_cli({c, "--help"});
    INFO(c << ": " << r.err);
    CHECK(r.exit_code == 0);
    CHECK_THAT(r.out, Contains("Usage"));
    CHECK_THAT(r.out, Contains(c));
  }
}

TEST_CASE("bad arguments exit 2") {
  CHECK(test::run_cli({}).exit_code == 2);
  CHECK(test::run_cli({"frobnicate"}).exit_code == 2);
  CHECK(test::run_cli({"run", "x.yaml"}).exit_code == 2);  // --source/--target missing
  const auto k = test::run_cli({"plugins", "--kind", "detecter"});
  CHECK(k.exit_code == 2);
  CHECK_THAT(k.err, Contains("unknown plugin kind 'detecter'"));
}

TEST_CASE("plugins lists, describes and prints JSON") {
  const auto list = test::run_cli({"plugins"});
  CHECK(list.exit_code == 0);
  CHECK_THAT(list.out, Contains("iss3d"));
  CHECK_THAT(list.out, Contains("icp_point_to_plane"));
  const auto one = test::run_cli({"plugins", "ransac"});
  CHECK(one.exit_code == 0);
  CHECK_THAT(one.out, Contains("correspondence_randomness"));
  CHECK_THAT(one.out, Contains("2.5res"));
  const auto js = test::run_cli({"plugins", "--kind", "detector", "--json"});
  REQUIRE(js.exit_code == 0);
  const auto j = nlohmann::json::parse(js.out);
  REQUIRE(j.is_array());
  bool iss = false;
  for (const auto& p : j) {
    CHECK(p["kind"] == "detector");
    for (const char* key : {"name", "kind", "version", "library", "summary", "params"}) CHECK(p.contains(key));
    if (p["name"] == "iss3d") {
      iss = true;
      CHECK_THAT(p["library"].get<std::string>(), Contains("libreglab_detector_iss3d.so"));
    }
  }
  CHECK(iss);
  const auto missing = test::run_cli({"plugins", "isss3d"});
  CHECK(missing.exit_code == 2);
  CHECK_THAT(missing.err, Contains("did you mean 'iss3d'"));
}

TEST_CASE("validate: a good file exits 0, YAML errors exit 2 with file:line:column") {
  const std::string dir = test::temp_dir("cli_validate");
  test::write_file(dir + "/good.yaml", kRefineOnly);
  CHECK(test::run_cli({"validate", dir + "/good.yaml"}).exit_code == 0);
  const std::vector<std::tuple<std::string, std::string, std::string>> cases = {
      {"syntax.yaml", "reglab: 1\nrefiner: {icp_point_to_plane: {max_iterations: 5}\n", "YAML syntax error"},
      {"key.yaml", "reglab: 1\nrefiner: icp_point_to_plane\nrefinr: x\n", "did you mean 'refiner'"},
      {"plugin.yaml", "reglab: 1\nrefiner:\n  icp: {}\n", "unknown refiner plugin 'icp'"},
      {"type.yaml", "reglab: 1\nrefiner:\n  icp_point_to_plane: {max_iterations: lots}\n", "expects int"},
      {"range.yaml", "reglab: 1\nrefiner:\n  icp_point_to_plane: {max_iterations: 0}\n", "out of range"},
  };
  for (const auto& [file, text, expected] : cases) {
    INFO(file);
    test::write_file(dir + "/" + file, text);
    const auto r = test::run_cli({"validate", dir + "/" + file});
    CHECK(r.exit_code == 2);
    CHECK_THAT(r.err, Contains(dir + "/" + file + ":"));  // file:line(:column)
    CHECK_THAT(r.err, Contains(expected));
    CHECK(r.out.empty());
  }
  const auto key = test::run_cli({"validate", dir + "/key.yaml"});
  CHECK_THAT(key.err, Contains("key.yaml:3:1: unknown pipeline key 'refinr'"));
  const auto range = test::run_cli({"validate", dir + "/range.yaml"});
  CHECK_THAT(range.err, Contains("range.yaml:3:40"));
  const auto none = test::run_cli({"validate", dir + "/nope.yaml"});
  CHECK(none.exit_code == 2);
  CHECK_THAT(none.err, Contains("no such file"));
  CHECK(test::run_cli({"validate", dir}).exit_code == 2);  // a directory
}

TEST_CASE("run registers, prints JSON and writes the outputs") {
  const Files f = small_pair("1");
  const auto r = test::run_cli({"run", f.pipeline, "--source", f.source, "--target", f.target, "--truth",
                                f.dir + "/truth.txt", "--json", "-o", f.dir + "/out"});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  const auto j = nlohmann::json::parse(r.out);
  for (const char* key : {"T_target_source", "fitness", "inlier_rmse", "converged", "timings_s",
                          "rotation_error_deg", "translation_error_m"})
    CHECK(j.contains(key));
  CHECK(j["T_target_source"].size() == 4);
  CHECK(j["T_target_source"][0].size() == 4);
  CHECK(j["converged"] == true);
  CHECK(j["verdict"] == "ok");
  CHECK_FALSE(j.contains("weak_motion"));
  CHECK_FALSE(j.contains("reason"));
  CHECK(j["timings_s"].contains("refine"));
  CHECK(j["rotation_error_deg"].get<double>() < 0.2);     // a 1 degree, 1 cm offset refined by ICP
  CHECK(j["translation_error_m"].get<double>() < 0.005);
  CHECK(j["fitness"].get<double>() > 0.9);
  namespace fs = std::filesystem;
  // the written clouds are the source moved by the result, and target + that
  const auto source = load_cloud(f.source), target = load_cloud(f.target);
  const auto aligned = load_cloud(f.dir + "/out/aligned_source.ply");
  REQUIRE(aligned->size() == count_finite(*source));
  Eigen::Matrix4d T;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) T(r, c) = j["T_target_source"][r][c].get<double>();
  for (size_t i = 0; i < aligned->size(); i += 97) {
    const Eigen::Vector3d moved = (T * (*source)[i].getVector3fMap().cast<double>().homogeneous()).head<3>();
    CHECK((moved - (*aligned)[i].getVector3fMap().cast<double>()).norm() < 1e-5);
  }
  CHECK(load_cloud(f.dir + "/out/merged.ply")->size() == aligned->size() + count_finite(*target));
  CHECK(nlohmann::json::parse(std::ifstream(f.dir + "/out/result.json"))["fitness"] == j["fitness"]);
  // atomic writes leave no temporary file behind
  for (const auto& e : fs::directory_iterator(f.dir + "/out")) CHECK(e.path().filename().string()[0] != '.');
  const auto human = test::run_cli({"run", f.pipeline, "--source", f.source, "--target", f.target});
  CHECK(human.exit_code == 0);
  CHECK_THAT(human.out, Contains("T_target_source"));
  CHECK_THAT(human.out, Contains("inlier_rmse"));
  CHECK_THAT(human.out, Contains("refine"));
  // lengths print with their own precision, never a fixed "0.000000 m" (this
  // pair's exact fit has an RMSE of ~1e-8 m, which `std::fixed` printed so)
  CHECK_THAT(human.out, Contains("inlier_rmse: ") && !Contains("0.000000 m"));
  CHECK_THAT(human.out, Contains("verdict:     ok\n"));
  CHECK(human.err.find("weak") == std::string::npos);
}

TEST_CASE("run: a weak verdict exits 0 with one warning naming the motion, 1 with --strict, and failed exits 1") {
  // a floor and a wall, the source 2 cm back along their common line: nothing
  // constrains that slide, the other five motions are fixed
  const std::string dir = test::temp_dir("cli_weak");
  const std::string pipeline = dir + "/refine.yaml", source = dir + "/corner.pcd", target = dir + "/target.pcd";
  test::write_file(pipeline, kRefineOnly);
  save_cloud(source, *test::floor_and_wall(-0.02, 1, false));
  save_cloud(target, *test::floor_and_wall(0, 2, false));
  const auto r = test::run_cli({"run", pipeline, "--source", source, "--target", target, "--json"});
  INFO(r.err);
  CHECK(r.exit_code == 0);
  const auto j = nlohmann::json::parse(r.out);
  CHECK(j["verdict"] == "weak");
  CHECK(j["converged"] == false);  // converged means ok
  const std::string words = j["weak_motion"]["words"];
  CHECK_THAT(words, Catch::StartsWith("translation along ("));
  REQUIRE(j["weak_motion"]["twist"].size() == 6);
  CHECK(j["weak_motion"]["count"] == 1);
  CHECK(std::abs(std::abs(j["weak_motion"]["twist"][4].get<double>()) - 1) < 1e-2);  // the slide along y
  CHECK_THAT(j["reason"].get<std::string>(), Contains(words));
  CHECK(j["degeneracy_ratio"].get<double>() < 1e-2);
  // one warning line on stderr, naming the motion and the way to make it fail
  size_t lines = 0;
  std::istringstream err(r.err);
  for (std::string line; std::getline(err, line);)
    if (line.find("weak") != std::string::npos) {
      ++lines;
      CHECK_THAT(line, Contains("[warning] weak registration") && Contains(words) && Contains("--strict"));
    }
  CHECK(lines == 1);

  const auto strict = test::run_cli({"run", pipeline, "--source", source, "--target", target, "--json", "--strict"});
  CHECK(strict.exit_code == 1);
  CHECK(nlohmann::json::parse(strict.out)["verdict"] == "weak");
  CHECK_THAT(strict.err, Contains("--strict: exit 1"));
  // every exit 1 ends in one "reglab: failed:" line, as study, merge and check-plugin do
  CHECK_THAT(strict.err, Contains("reglab: failed: the registration " + source + " -> " + target + " is weak (") &&
                             Contains(words + " hardly constrained), and --strict"));
  const auto quiet = test::run_cli({"-q", "run", pipeline, "--source", source, "--target", target});
  CHECK(quiet.exit_code == 0);
  CHECK(quiet.err.empty());  // -q keeps only errors; the verdict is in the output
  CHECK_THAT(quiet.out, Contains("verdict:     weak (refinement weak: degenerate geometry"));

  // failed: the source 1.5 m up, out of ICP's reach (no pair within 5 cm), exits 1 with --strict or without
  const std::string far = dir + "/far.pcd";
  save_cloud(far, *transformed(*test::floor_and_wall(0, 1, false), make_transform(0, Eigen::Vector3d::UnitZ(), {0, 0, 1.5})));
  for (const bool with_strict : {false, true}) {
    std::vector<std::string> args = {"run", pipeline, "--source", far, "--target", target, "--json"};
    if (with_strict) args.push_back("--strict");
    const auto failed = test::run_cli(args);
    INFO(failed.err);
    CHECK(failed.exit_code == 1);
    CHECK(nlohmann::json::parse(failed.out)["verdict"] == "failed");
    CHECK(failed.err.find("weak registration") == std::string::npos);
    CHECK_THAT(failed.err, Contains("reglab: failed: the registration " + far + " -> " + target + " failed: "));
  }
}

TEST_CASE("run -o: outputs are checked before the work and never written through links") {
  namespace fs = std::filesystem;
  const Files f = small_pair("2");
  const std::string out = f.dir + "/links";
  fs::create_directories(out);
  fs::create_symlink(f.source, out + "/aligned_source.ply");
  const auto before = fs::file_size(f.source);
  auto r = test::run_cli({"run", f.pipeline, "--source", f.source, "--target", f.target, "-o", out});
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains(out + "/aligned_source.ply: is a symbolic link") && Contains("fix:"));
  CHECK(fs::file_size(f.source) == before);  // the input the link points at is untouched
  CHECK_FALSE(fs::exists(out + "/result.json"));
  // a directory named result.json: exit 2 before the work (was: exit 0, "wrote", nothing written)
  const std::string out2 = f.dir + "/dir";
  fs::create_directories(out2 + "/result.json");
  r = test::run_cli({"run", f.pipeline, "--source", f.source, "--target", f.target, "-o", out2});
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains(out2 + "/result.json: is a directory"));
  CHECK_FALSE(fs::exists(out2 + "/aligned_source.ply"));
  // an unwritable -o fails with exit 2 and no work done (root can write anywhere but /proc)
  r = test::run_cli({"run", f.pipeline, "--source", f.source, "--target", f.target, "-o", "/proc/reglab-out"});
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains("/proc/reglab-out: cannot create the output folder"));
  CHECK_THAT(r.err, !Contains("T_target_source"));
  // a previous run's result.json goes before the new outputs are written
  const std::string out3 = f.dir + "/again";
  REQUIRE(test::run_cli({"run", f.pipeline, "--source", f.source, "--target", f.target, "-o", out3}).exit_code == 0);
  REQUIRE(fs::exists(out3 + "/result.json"));
  r = test::run_cli({"run", f.pipeline, "--source", f.source, "--target", f.target, "-o", out3, "--json"});
  REQUIRE(r.exit_code == 0);
  CHECK(nlohmann::json::parse(std::ifstream(out3 + "/result.json")) == nlohmann::json::parse(r.out));
}

TEST_CASE("run: a non-UTF-8 pipeline name or path still gives valid JSON") {
  const Files f = small_pair("3");
  const std::string pipeline = f.dir + "/latin1-\xe9.yaml";
  test::write_file(pipeline, "reglab: 1\nname: caf\xe9\nrefiner: {icp_point_to_plane: {max_correspondence_distance: 5cm}}\n");
  const auto r = test::run_cli({"run", pipeline, "--source", f.source, "--target", f.target, "--json", "-o",
                                f.dir + "/latin1"});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  const auto j = nlohmann::json::parse(r.out);
  CHECK(j["pipeline"] == "caf\xef\xbf\xbd");  // U+FFFD in place of the Latin-1 byte
  CHECK(nlohmann::json::parse(std::ifstream(f.dir + "/latin1/result.json")) == j);
}

TEST_CASE("run --init with a coarse pipeline is refused, not ignored") {
  const Files f = small_pair("4");
  const std::string coarse = f.dir + "/coarse.yaml";
  test::write_file(coarse, "reglab: 1\npreprocess:\n  - normals: {radius: 5cm}\ndetector: {iss3d: {}}\n"
                           "descriptor: {fpfh: {}}\naligner: {ransac: {}}\n");
  const auto r = test::run_cli({"run", coarse, "--source", f.source, "--target", f.target, "--init",
                                f.dir + "/truth.txt"});
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains("truth.txt: --init is ignored by this pipeline: its aligner 'ransac'") &&
                        Contains("fix: drop --init"));
}

TEST_CASE("command-line errors have reglab's shape: prefix, one line, a fix") {
  auto r = test::run_cli({"run", "--sorce", "x"});
  CHECK(r.exit_code == 2);
  CHECK(r.err.rfind("reglab: error: ", 0) == 0);
  CHECK_THAT(r.err, Contains("\n  fix: see `reglab run --help`"));
  r = test::run_cli({"simulate", "--views", "99999999999", "-o", test::temp_dir("cli_views")});
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains("99999999999"));
  // --plugin-path takes one directory: the next word is the plugin name again
  r = test::run_cli({"plugins", "--plugin-path", test::temp_dir("cli_empty_plugins"), "ransack"});
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains("no plugin named 'ransack'") && Contains("did you mean 'ransac'"));
  r = test::run_cli({"plugins", "--plugin-path", test::temp_dir("cli_empty_plugins"), "ransac"});
  CHECK(r.exit_code == 0);
  CHECK_THAT(r.out, Contains("inlier_threshold"));
  CHECK_THAT(r.out, !Contains("icp_point_to_plane"));
}

TEST_CASE("simulate -q prints nothing on success") {
  const std::string out = test::temp_dir("cli_quiet_sim");
  const auto r = test::run_cli({"-q", "simulate", "--views", "2", "-o", out});
  REQUIRE(r.exit_code == 0);
  CHECK(r.out.empty());
  CHECK(r.err.empty());
  CHECK(std::filesystem::exists(out + "/groundtruth.txt"));
}

TEST_CASE("simulate checks the free space before writing anything") {
  // 100000 views x 8 MB = 800 GB: more than this machine's disk (the test
  // assumes no test machine has 800 GB free in its build tree)
  const std::string out = test::temp_dir("cli_sim_space") + "/frames";
  const auto r = test::run_cli({"simulate", "--views", "100000", "-o", out});
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains(out + ": 100000 frames need about 800 GB") && Contains("fix: simulate fewer --views"));
  CHECK_FALSE(std::filesystem::exists(out));
}

TEST_CASE("run: bad cloud files get one clear message and exit 2") {
  const Files f = small_pair("5");
  const std::string dir = f.dir;
  test::write_file(dir + "/text.pcd", "hello, I am not a cloud\n");
  test::write_file(dir + "/empty.ply", "");
  auto nan = std::make_shared<Cloud>();
  nan->resize(5);
  for (auto& p : *nan) p.x = p.y = p.z = std::numeric_limits<float>::quiet_NaN();
  nan->is_dense = false;
  save_cloud(dir + "/nan.pcd", *nan);
  std::filesystem::copy_file(f.source, dir + "/cut.pcd");
  std::filesystem::resize_file(dir + "/cut.pcd", std::filesystem::file_size(f.source) / 3);
  for (const auto& [path, text] : std::vector<std::pair<std::string, std::string>>{
           {dir + "/missing.pcd", "no such file"},
           {dir, "is a directory"},
           {dir + "/text.pcd", "not a PCD file"},
           {dir + "/empty.ply", "empty"},
           {dir + "/nan.pcd", "no finite point"},
           {dir + "/cut.pcd", "truncated"}}) {
    INFO(path);
    const auto r = test::run_cli({"run", f.pipeline, "--source", path, "--target", f.target});
    CHECK(r.exit_code == 2);
    CHECK_THAT(r.err, Contains(path));
    CHECK_THAT(r.err, Contains(text));
    CHECK_THAT(r.err, Contains("fix:"));
    CHECK(r.out.empty());
  }
  const auto truth = test::run_cli({"run", f.pipeline, "--source", f.source, "--target", f.target, "--truth",
                                    dir + "/text.pcd"});
  CHECK(truth.exit_code == 2);
  const auto out = test::run_cli({"run", f.pipeline, "--source", f.source, "--target", f.target, "-o", f.source});
  CHECK(out.exit_code == 2);
  CHECK_THAT(out.err, Contains("not a directory"));
}

TEST_CASE("pipeline plugin paths need --allow-pipeline-plugin-paths") {
  const std::string dir = test::temp_dir("cli_plugin_paths");
  test::write_file(dir + "/p.yaml", "reglab: 1\nplugin_paths: [" + std::string(REGLAB_TEST_PLUGIN_DIR) +
                                        "]\nrefiner: icp_point_to_plane\n");
  const auto refused = test::run_cli({"validate", dir + "/p.yaml"});
  CHECK(refused.exit_code == 2);
  CHECK_THAT(refused.err, Contains("--allow-pipeline-plugin-paths"));
  CHECK(test::run_cli({"validate", dir + "/p.yaml", "--allow-pipeline-plugin-paths"}).exit_code == 0);
}

TEST_CASE("the command re-runs itself with malloc on transparent huge pages: the same result, the user's tunables kept") {
  // cli/huge_pages.cpp: on a kernel whose THP mode is "madvise" (Debian 12's
  // default) reglab execs itself once with glibc.malloc.hugetlb=1, top_pad and
  // mmap_threshold appended to GLIBC_TUNABLES, each unless the user's value
  // names it; -vv says what it did
  const Files f = small_pair("huge_pages");
  const std::vector<std::string> args = {"-vv", "run", f.pipeline, "--source", f.source, "--target", f.target, "--json"};
  const char* saved = std::getenv("GLIBC_TUNABLES");
  const std::string saved_value = saved ? saved : "";
  unsetenv("GLIBC_TUNABLES");
  unsetenv("REGLAB_HUGE_PAGES");
  const auto plain = test::run_cli(args);
  setenv("GLIBC_TUNABLES", "glibc.malloc.check=0", 1);
  const auto user = test::run_cli(args);
  setenv("GLIBC_TUNABLES", "glibc.malloc.top_pad=1048576", 1);
  const auto pad = test::run_cli(args);
  unsetenv("GLIBC_TUNABLES");
  setenv("REGLAB_HUGE_PAGES", "0", 1);
  const auto off = test::run_cli(args);
  unsetenv("REGLAB_HUGE_PAGES");
  if (saved) setenv("GLIBC_TUNABLES", saved_value.c_str(), 1);
  INFO(plain.err);
  REQUIRE(plain.exit_code == 0);
  REQUIRE(user.exit_code == 0);
  REQUIRE(pad.exit_code == 0);
  REQUIRE(off.exit_code == 0);
  std::string mode;
  std::getline(std::ifstream("/sys/kernel/mm/transparent_hugepage/enabled"), mode);
  const bool sanitized = plain.err.find("not used: a sanitizer build") != std::string::npos;
  if (!sanitized && mode.find("[madvise]") != std::string::npos) {
    const std::string added =
        "glibc.malloc.hugetlb=1:glibc.malloc.top_pad=67108864:glibc.malloc.mmap_threshold=33554432";
    CHECK_THAT(plain.err, Contains("heap on transparent huge pages: as GLIBC_TUNABLES=" + added + " sets"));
    CHECK_THAT(user.err, Contains("as GLIBC_TUNABLES=glibc.malloc.check=0:" + added + " sets"));
    // the user's own pad is kept, not doubled
    CHECK_THAT(pad.err, Contains("as GLIBC_TUNABLES=glibc.malloc.top_pad=1048576:glibc.malloc.hugetlb=1:"
                                 "glibc.malloc.mmap_threshold=33554432 sets"));
    // listing plugins is not worth a second start
    CHECK_THAT(test::run_cli({"-vv", "plugins"}).err, Contains("not asked for: this command allocates little"));
  }
  CHECK_THAT(off.err, Contains("heap on transparent huge pages: not used: REGLAB_HUGE_PAGES=0"));
  // the same registration, to the bit, whichever way the heap was backed
  auto result = [](const std::string& out) {
    auto j = nlohmann::json::parse(out);
    j.erase("timings_s");
    return j.dump();
  };
  CHECK(result(plain.out) == result(off.out));
  CHECK(result(user.out) == result(off.out));
  CHECK(result(pad.out) == result(off.out));
}
