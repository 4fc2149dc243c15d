#include <filesystem>

#include "reglab/registry.hpp"
#include "test_support.hpp"

using namespace reglab;
using Catch::Matchers::Contains;

TEST_CASE("the registry loads every in-tree plugin") {
  const Registry& r = test::registry();
  for (const auto& [kind, name] : std::vector<std::pair<Kind, std::string>>{
           {Kind::Filter, "voxel_grid"},
           {Kind::Filter, "normals"},
           {Kind::Filter, "range_crop"},
           {Kind::Filter, "statistical_outlier"},
           {Kind::Source, "files"},
           {Kind::Detector, "iss3d"},
           {Kind::Descriptor, "fpfh"},
           {Kind::Aligner, "ransac"},
           {Kind::Refiner, "icp_point_to_plane"}}) {
    INFO(name);
    const PluginEntry* e = r.find(kind, name);
    REQUIRE(e != nullptr);
    CHECK(e->info->abi == kAbiVersion);
    CHECK_FALSE(e->info->version.empty());
    CHECK_FALSE(e->info->summary.empty());
    CHECK(std::filesystem::exists(e->library));
  }
  // every library in the plugin folder loaded: nothing skipped
  CHECK(r.diagnostics().empty());
}

TEST_CASE("bad libraries are skipped with the file and the reason, without crashing") {
  Registry r;
  r.add_directory(REGLAB_MIXED_PLUGIN_DIR);
  REQUIRE(r.entries().size() == 1);
  CHECK(r.entries()[0].info->name == "test_pass_through");
  const auto& d = r.diagnostics();
  REQUIRE(d.size() == 3);
  std::string all;
  for (const auto& line : d) all += line + "\n";
  CHECK_THAT(all, Contains("libgarbage.so: skipped: cannot be loaded"));
  CHECK_THAT(all, Contains("libreglab_test_not_a_plugin.so: skipped: not a reglab plugin"));
  CHECK_THAT(all, Contains("libreglab_test_wrong_abi.so: skipped: built for plugin ABI " + std::to_string(reglab::kAbiVersion + 100)));
  CHECK_THAT(all, Contains("rebuild it against this reglab"));
}

TEST_CASE("search order: the first directory wins, duplicates are reported") {
  Registry r;
  r.add_directory(REGLAB_MIXED_PLUGIN_DIR);
  r.add_directory(REGLAB_TEST_PLUGIN_DIR);
  const std::string copy_dir = test::temp_dir("duplicate_plugins");
  const PluginEntry* vg = r.find(Kind::Filter, "voxel_grid");
  REQUIRE(vg);
  std::filesystem::copy_file(vg->library, copy_dir + "/libreglab_filter_voxel_grid.so");
  r.add_directory(copy_dir);
  CHECK(r.find(Kind::Filter, "voxel_grid")->library == vg->library);
  bool reported = false;
  for (const auto& d : r.diagnostics())
    if (d.find("already loaded from") != std::string::npos && d.find(copy_dir) != std::string::npos) reported = true;
  CHECK(reported);
}

TEST_CASE("REGLAB_PLUGIN_PATH adds directories before the build tree") {
  ::setenv("REGLAB_PLUGIN_PATH", REGLAB_MIXED_PLUGIN_DIR, 1);
  const Registry r = Registry::with_default_paths();
  ::unsetenv("REGLAB_PLUGIN_PATH");
  CHECK(r.find(Kind::Filter, "test_pass_through") != nullptr);
  CHECK(r.find(Kind::Filter, "voxel_grid") != nullptr);
  REQUIRE(r.directories().size() >= 2);
  CHECK(r.directories()[0] == std::filesystem::weakly_canonical(REGLAB_MIXED_PLUGIN_DIR).string());
}

TEST_CASE("unknown plugin names list the known ones") {
  const Registry& r = test::registry();
  try {
    r.require(Kind::Detector, "iss");
    FAIL("no error");
  } catch (const InputError& e) {
    CHECK_THAT(e.what(), Contains("unknown detector plugin 'iss'"));
    CHECK_THAT(e.what(), Contains("did you mean 'iss3d'"));
  }
}

// Libraries are also loaded with RTLD_NODELETE (data a plugin allocated may outlive
// its objects), so this checks the behaviour users rely on, not which of the two
// mechanisms provides it.
TEST_CASE("objects keep their library loaded after the registry is gone") {
  std::shared_ptr<Filter> filter;
  {
    Registry r;
    r.add_directory(REGLAB_MIXED_PLUGIN_DIR);
    filter = r.create<Filter>("test_pass_through", r.find(Kind::Filter, "test_pass_through")->info->params.defaults());
  }
  Frame f;
  f.id = "x";
  f.cloud = std::make_shared<Cloud>();
  CHECK(filter->apply(f).id == "x+pass");
}

TEST_CASE("asking for the wrong kind is an input error") {
  const Registry& r = test::registry();
  CHECK_THROWS_AS(r.create<Detector>("voxel_grid", Params{}), InputError);
}
