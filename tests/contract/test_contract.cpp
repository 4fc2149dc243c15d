// The contract every plugin the registry finds must keep: the table and the
// checks are reglab::check_plugin_contract (core/include/reglab/contract.hpp),
// the code `reglab check-plugin` runs on any plugin library. Here it runs on
// every in-tree plugin, and the in-tree sources' default outcomes are checked
// on top (the generic contract cannot know what a source's defaults give).
#include <map>

#include "reglab/cloud.hpp"
#include "reglab/contract.hpp"
#include "reglab/registry.hpp"
#include "test_support.hpp"

using namespace reglab;

namespace {

std::vector<std::string> all_plugins() {
  std::vector<std::string> keys;
  for (const auto& e : test::registry().entries()) keys.push_back(std::string(to_string(e.info->kind)) + "/" + e.info->name);
  return keys;
}

// `body` must throw an InputError whose message names `plugin` and which has a fix.
template <class F>
void require_input_error(const std::string& plugin, const std::string& input, F body) {
  INFO("input: " << input << " (documented outcome: InputError)");
  try {
    body();
    FAIL_CHECK("no InputError");
  } catch (const InputError& e) {
    INFO("InputError: " << e.what());
    CHECK(e.message().find(plugin) != std::string::npos);
    CHECK_FALSE(e.fix().empty());
  }
}

// Sources need data. Their defaults' documented outcomes:
// files: no paths and no glob is an InputError naming what to give;
// kinect2: simulates the built-in room: a frame with finite points and its pose.
void source_defaults(const std::string& name, const Params& defaults) {
  if (name == "files") {
    require_input_error(name, "defaults (no paths, no glob)", [&] {
      auto src = test::registry().create<Source>(name, defaults);
      src->next();
    });
  } else if (name == "kinect2") {
    auto src = test::registry().create<Source>(name, defaults);
    REQUIRE(src->size() == std::optional<size_t>(24));
    const auto f = src->next();
    REQUIRE(f);
    REQUIRE(f->cloud != nullptr);
    CHECK(count_finite(*f->cloud) > 1000);
    CHECK(f->T_world_frame.has_value());
  } else {
    FAIL("in-tree source " << name << " has no documented default outcome: add it to source_defaults()");
  }
}

}  // namespace

TEST_CASE("plugin contract") {
  const auto key = GENERATE(from_range(all_plugins()));
  const auto slash = key.find('/');
  const Kind kind = *kind_from_string(key.substr(0, slash));
  const std::string name = key.substr(slash + 1);
  INFO("plugin " << key);
  const PluginEntry& e = test::registry().require(kind, name);
  const ContractReport report = check_plugin_contract(test::registry(), e);
  // describes itself, rejects a bad key, accepts its defaults; per kind at least
  // the degenerate inputs and the small scene, and the thread check
  CHECK(report.checks.size() >= (kind == Kind::Source ? 3u : 6u));
  for (const auto& c : report.checks) {
    INFO(c.name << ": " << c.detail);
    CHECK(c.passed);
  }
  if (kind == Kind::Source) source_defaults(name, e.info->params.defaults());
}

TEST_CASE("the contract fails a plugin that breaks it, naming the check") {
  // the third-party test plugins: test_pass_through returns its input, which the
  // filter contract accepts; a refiner contract on it cannot be run (another kind)
  Registry r;
  r.add_directory(REGLAB_MIXED_PLUGIN_DIR);
  const PluginEntry& pass = r.require(Kind::Filter, "test_pass_through");
  const ContractReport report = check_plugin_contract(r, pass);
  size_t failed = 0;
  std::string names;
  for (const auto& c : report.checks)
    if (!c.passed) ++failed, names += c.name + ": " + c.detail + "\n";
  INFO(names);
  // it returns empty and all-NaN input unchanged instead of refusing it
  CHECK(failed == 2);
  CHECK(report.failed() == failed);
  CHECK_THAT(names, Catch::Matchers::Contains("empty frame: InputError naming the plugin, with a fix: no InputError"));
  CHECK_THAT(names, Catch::Matchers::Contains("all-NaN frame: InputError naming the plugin, with a fix: no InputError"));
}

TEST_CASE("reglab check-plugin: the table, a pass/fail line per check, exit 0 / 1 / 2") {
  const PluginEntry& vg = test::registry().require(Kind::Filter, "voxel_grid");
  const auto ok = test::run_cli({"check-plugin", vg.library});
  INFO(ok.out << ok.err);
  CHECK(ok.exit_code == 0);
  CHECK_THAT(ok.out, Catch::Matchers::Contains("leaf"));  // its parameter table
  CHECK_THAT(ok.out, Catch::Matchers::Contains("pass  small scene with 1 and 2 threads: bit-identical output"));
  CHECK_THAT(ok.out, Catch::Matchers::Contains("filter voxel_grid: "));
  CHECK_THAT(ok.out, Catch::Matchers::Contains(" passed, 0 failed"));

  const auto bad = test::run_cli({"check-plugin", std::string(REGLAB_MIXED_PLUGIN_DIR) + "/libreglab_test_good.so"});
  INFO(bad.out << bad.err);
  CHECK(bad.exit_code == 1);
  CHECK_THAT(bad.out, Catch::Matchers::Contains("FAIL  empty frame: InputError naming the plugin, with a fix"));
  CHECK_THAT(bad.out, Catch::Matchers::Contains(", 2 failed"));

  const auto json = test::run_cli({"check-plugin", "--json", vg.library});
  CHECK(json.exit_code == 0);
  CHECK_THAT(json.out, Catch::Matchers::Contains("\"failed\": 0"));

  for (const std::string& lib : {std::string(REGLAB_MIXED_PLUGIN_DIR) + "/libgarbage.so",
                                 std::string(REGLAB_MIXED_PLUGIN_DIR) + "/libreglab_test_wrong_abi.so",
                                 std::string(REGLAB_MIXED_PLUGIN_DIR) + "/libreglab_test_other_key.so",
                                 std::string(REGLAB_MIXED_PLUGIN_DIR) + "/no_such.so"}) {
    const auto r = test::run_cli({"check-plugin", lib});
    INFO(lib << ": " << r.err);
    CHECK(r.exit_code == 2);
    CHECK_THAT(r.err, Catch::Matchers::Contains(lib));
    CHECK_THAT(r.err, Catch::Matchers::Contains("fix: "));
  }
}
