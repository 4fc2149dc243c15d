#include <filesystem>
#include <optional>
#include <thread>

#include "reglab/plugin.hpp"
#include "reglab/registry.hpp"
#include "test_support.hpp"

using namespace reglab;
using Catch::Matchers::Contains;

TEST_CASE("the registry loads every in-tree plugin: one per folder plugins/<kind>s/<name>/") {
  const Registry& r = test::registry();
  // the folders are the list: a plugin added by adding a folder is checked here
  std::vector<std::pair<Kind, std::string>> expected;
  for (const auto& kind_dir : std::filesystem::directory_iterator(REGLAB_PLUGIN_SOURCE_DIR)) {
    const std::string k = kind_dir.path().filename().string();
    if (k == "common" || !kind_dir.is_directory()) continue;
    const std::optional<Kind> kind = kind_from_string(k.substr(0, k.size() - 1));  // "detectors" -> detector
    REQUIRE(kind);
    for (const auto& dir : std::filesystem::directory_iterator(kind_dir.path()))
      if (std::filesystem::exists(dir.path() / "CMakeLists.txt")) expected.emplace_back(*kind, dir.path().filename().string());
  }
  CHECK(expected.size() >= 16);
  CHECK(r.entries().size() == expected.size());
  for (const auto& [kind, name] : expected) {
    INFO(to_string(kind) << " " << name);
    const PluginEntry* e = r.find(kind, name);
    REQUIRE(e != nullptr);
    CHECK(e->info->abi.version == kAbiVersion);
    CHECK(abi_key_difference(e->info->abi, this_build_abi_key()).empty());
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
  REQUIRE(d.size() == 4);
  std::string all;
  for (const auto& line : d) all += line + "\n";
  CHECK_THAT(all, Contains("libgarbage.so: skipped: cannot be loaded"));
  CHECK_THAT(all, Contains("libreglab_test_not_a_plugin.so: skipped: not a reglab plugin"));
  CHECK_THAT(all, Contains("libreglab_test_wrong_abi.so: skipped: built for plugin ABI " + std::to_string(reglab::kAbiVersion + 100)));
  CHECK_THAT(all, Contains("rebuild it against this reglab"));
  // the same ABI number built with other Eigen alignment: the key names what differs
  CHECK_THAT(all, Contains("libreglab_test_other_key.so: skipped: built with another ABI key (plugin vs this reglab: "
                           "EIGEN_MAX_STATIC_ALIGN_BYTES 0 vs " + std::to_string(EIGEN_MAX_STATIC_ALIGN_BYTES)));
  CHECK_THAT(all, Contains("type layout "));
}

TEST_CASE("the ABI key names each part that differs, with both values") {
  const AbiKey host = this_build_abi_key();
  CHECK(abi_key_difference(host, host).empty());
  AbiKey k = host;
  k.pcl_version = 101201;  // 1.12.1
  k.eigen_version = 30309;
  k.compiler = 2;
  k.compiler_major = 99;
  k.cxx11_abi = 0;
  k.layout = 0x12ab;
  const std::string d = abi_key_difference(k, host);
  CHECK_THAT(d, Contains("compiler clang 99 vs "));
  CHECK_THAT(d, Contains("_GLIBCXX_USE_CXX11_ABI 0 vs 1"));
  CHECK_THAT(d, Contains("PCL 1.12.1 vs " + std::to_string(PCL_MAJOR_VERSION) + "." + std::to_string(PCL_MINOR_VERSION) + "." +
                         std::to_string(PCL_REVISION_VERSION)));
  CHECK_THAT(d, Contains("Eigen 3.3.9 vs " + std::to_string(EIGEN_WORLD_VERSION) + "." +
                         std::to_string(EIGEN_MAJOR_VERSION) + "." + std::to_string(EIGEN_MINOR_VERSION)));
  CHECK_THAT(d, Contains("type layout 000012ab vs "));
}

// The layout signature of ABI kAbiVersion, as measured on x86_64 Linux (GCC and
// Clang agree). When this fails, a type that crosses the plugin boundary changed
// size or alignment: bump kAbiVersion (core/include/reglab/plugin.hpp), then set
// both numbers here to the new ones this test prints.
TEST_CASE("a layout change without an ABI bump fails here") {
  INFO("kAbiVersion " << kAbiVersion << ", abi_layout_signature() 0x" << std::hex << abi_layout_signature());
  CHECK(kAbiVersion == 6);
  CHECK(abi_layout_signature() == 0x581526ddu);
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

TEST_CASE("a lookup loads only the libraries that may hold the plugin") {
  Registry r;
  r.add_directory(REGLAB_TEST_PLUGIN_DIR);
  CHECK(r.loaded_libraries() == 0);  // listed, not loaded
  const PluginEntry* vg = r.find(Kind::Filter, "voxel_grid");
  REQUIRE(vg);
  CHECK(r.loaded_libraries() == 1);  // every in-tree library is named for what it holds
  CHECK(r.find(Kind::Refiner, "icp_point_to_plane"));
  CHECK(r.loaded_libraries() == 2);
  CHECK(r.find(Kind::Filter, "no_such_filter") == nullptr);
  CHECK(r.loaded_libraries() == 2);
  CHECK(r.entries().size() == test::registry().entries().size());  // entries() loads them all
  CHECK(r.loaded_libraries() == r.entries().size());
  CHECK(r.find(Kind::Filter, "voxel_grid") == vg);  // addresses stay valid as libraries load
}

TEST_CASE("the first library in search order wins whichever was loaded first, and a misnamed one is reported") {
  const std::string first = test::temp_dir("lazy_first"), second = test::temp_dir("lazy_second");
  const std::string vg = test::registry().find(Kind::Filter, "voxel_grid")->library;
  std::filesystem::copy_file(vg, first + "/libreglab_filter_voxel_grid.so");
  std::filesystem::copy_file(vg, second + "/custom.so");  // its name says nothing: loaded by every lookup
  Registry r;
  r.add_directory(first);
  r.add_directory(second);
  CHECK(r.find(Kind::Filter, "normals") == nullptr);  // loads custom.so only
  CHECK(r.loaded_libraries() == 1);
  const PluginEntry* e = r.find(Kind::Filter, "voxel_grid");
  REQUIRE(e);
  CHECK(e->library == first + "/libreglab_filter_voxel_grid.so");
  REQUIRE(r.entries().size() == 1);
  CHECK(r.entries()[0].library == e->library);
  bool duplicate = false;
  for (const auto& d : r.diagnostics())
    duplicate |= d.find(second + "/custom.so: filter 'voxel_grid' already loaded from " + first) == 0;
  CHECK(duplicate);

  Registry m;
  const std::string misnamed = test::temp_dir("lazy_misnamed");
  std::filesystem::copy_file(vg, misnamed + "/libreglab_filter_other.so");
  m.add_directory(misnamed);
  REQUIRE(m.entries().size() == 1);
  REQUIRE(m.diagnostics().size() == 1);
  CHECK_THAT(m.diagnostics()[0], Contains("named for filter 'other' but holds filter 'voxel_grid'; rename it "
                                          "libreglab_filter_voxel_grid.so"));
}

TEST_CASE("lookups from several threads at once load each library once") {
  Registry r;
  r.add_directory(REGLAB_TEST_PLUGIN_DIR);
  const std::vector<std::pair<Kind, std::string>> wanted = {
      {Kind::Filter, "voxel_grid"}, {Kind::Filter, "normals"}, {Kind::Detector, "iss3d"}, {Kind::Descriptor, "fpfh"}};
  std::vector<const PluginEntry*> got(wanted.size() * 4);
  std::vector<std::thread> threads;
  for (size_t i = 0; i < got.size(); ++i)
    threads.emplace_back([&, i] { got[i] = r.find(wanted[i % wanted.size()].first, wanted[i % wanted.size()].second); });
  for (auto& t : threads) t.join();
  for (size_t i = 0; i < got.size(); ++i) {
    REQUIRE(got[i]);
    CHECK(got[i] == got[i % wanted.size()]);
  }
  CHECK(r.loaded_libraries() == wanted.size());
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
