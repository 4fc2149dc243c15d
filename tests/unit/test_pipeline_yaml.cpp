// Pipeline YAML validation: every error names file:line:column and a fix.
#include <filesystem>

#include "reglab/engine/pipeline.hpp"
#include "test_support.hpp"

using namespace reglab;
using Catch::Matchers::Contains;

namespace {

PipelineSpec parse(const std::string& text) {
  Registry r = test::registry();
  return parse_pipeline(text, "p.yaml", r);
}

std::string error_of(const std::string& text) {
  try {
    parse(text);
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no error)";
}

const char* kGood = R"(reglab: 1
name: good
preprocess:
  - voxel_grid: {leaf: 1cm}
  - normals: {radius: 3res}
detector:   {iss3d: {salient_radius: 6res, non_max_radius: 4res}}
descriptor: {fpfh: {radius: 5res}}
aligner:    {ransac: {max_iterations: 1000, seed: 7}}
refiner:    {icp_point_to_plane: {max_correspondence_distance: 3cm}}
)";

}  // namespace

TEST_CASE("a valid pipeline parses into stages with resolved parameters") {
  const PipelineSpec s = parse(kGood);
  CHECK(s.name == "good");
  REQUIRE(s.preprocess.size() == 2);
  CHECK(s.preprocess[0].plugin == "voxel_grid");
  CHECK(s.preprocess[0].params.length("leaf").value == Approx(0.01));
  REQUIRE(s.detector);
  CHECK(s.detector->params.length("salient_radius").in_resolution);
  CHECK(s.aligner->params.integer("max_iterations") == 1000);
  CHECK(s.aligner->params.integer("correspondence_randomness") == 2);  // default kept
  CHECK(s.refiner->params.length("max_correspondence_distance").value == Approx(0.03));
}

TEST_CASE("refine-only pipelines are valid, half coarse stages are not") {
  CHECK_NOTHROW(parse("reglab: 1\nrefiner: icp_point_to_plane\n"));
  CHECK_THAT(error_of("reglab: 1\ndetector: iss3d\nrefiner: icp_point_to_plane\n"), Contains("`descriptor` is missing"));
  CHECK_THAT(error_of("reglab: 1\nname: nothing\n"), Contains("neither coarse alignment nor a refiner"));
}

TEST_CASE("YAML syntax errors carry the position") {
  const std::string e = error_of("reglab: 1\ndetector: {iss3d: {salient_radius: 6res}\nrefiner: x\n");
  CHECK_THAT(e, Contains("p.yaml:"));
  CHECK_THAT(e, Contains("YAML syntax error"));
  CHECK_THAT(error_of("reglab: 1\n  bad: [\n"), Contains("p.yaml:"));
}

TEST_CASE("unknown top-level key: did-you-mean at its line and column") {
  const std::string e = error_of("reglab: 1\nrefiner: icp_point_to_plane\ndetecter: iss3d\n");
  CHECK_THAT(e, Contains("p.yaml:3:1"));
  CHECK_THAT(e, Contains("unknown pipeline key 'detecter'"));
  CHECK_THAT(e, Contains("did you mean 'detector'"));
}

TEST_CASE("unknown parameter key: did-you-mean at its position") {
  const std::string e = error_of("reglab: 1\nrefiner:\n  icp_point_to_plane: {max_iteratons: 5}\n");
  CHECK_THAT(e, Contains("p.yaml:3:"));
  CHECK_THAT(e, Contains("unknown parameter 'max_iteratons' for icp_point_to_plane"));
  CHECK_THAT(e, Contains("did you mean 'max_iterations'"));
}

TEST_CASE("unknown plugin lists the known ones of that kind") {
  const std::string e = error_of("reglab: 1\nrefiner:\n  icp_point_to_plain: {}\n");
  CHECK_THAT(e, Contains("p.yaml:3:3"));
  CHECK_THAT(e, Contains("unknown refiner plugin 'icp_point_to_plain'"));
  CHECK_THAT(e, Contains("icp_point_to_plane"));
  const std::string f = error_of("reglab: 1\npreprocess:\n  - voxel: {leaf: 1cm}\nrefiner: icp_point_to_plane\n");
  CHECK_THAT(f, Contains("p.yaml:3:5"));
  CHECK_THAT(f, Contains("known filter plugins: "));
  CHECK_THAT(f, Contains("voxel_grid"));
}

TEST_CASE("wrong type and out of range values carry file:line:column") {
  const std::string t = error_of("reglab: 1\nrefiner:\n  icp_point_to_plane: {max_iterations: many}\n");
  CHECK_THAT(t, Contains("p.yaml:3:40"));
  CHECK_THAT(t, Contains("expects int"));
  const std::string r = error_of("reglab: 1\nrefiner:\n  icp_point_to_plane:\n    max_iterations: -3\n");
  CHECK_THAT(r, Contains("p.yaml:4:21"));
  CHECK_THAT(r, Contains("out of range"));
  const std::string l = error_of("reglab: 1\npreprocess:\n  - voxel_grid: {leaf: 1km}\nrefiner: icp_point_to_plane\n");
  CHECK_THAT(l, Contains("p.yaml:3:24"));
  CHECK_THAT(l, Contains("unknown length unit"));
  const std::string m = error_of("reglab: 1\nrefiner:\n  icp_point_to_plane: {max_iterations: {a: 1}}\n");
  CHECK_THAT(m, Contains("must be a single value"));
}

TEST_CASE("plugin paths in a pipeline need explicit permission") {
  Registry r = test::registry();
  const std::string text = "reglab: 1\nplugin_paths: [plugins]\nrefiner: icp_point_to_plane\n";
  try {
    parse_pipeline(text, "p.yaml", r);
    FAIL("no error");
  } catch (const InputError& e) {
    CHECK_THAT(e.what(), Contains("p.yaml:2:15"));
    CHECK_THAT(e.what(), Contains("--allow-pipeline-plugin-paths"));
  }
  const PipelineSpec s = parse_pipeline(text, "/some/dir/p.yaml", r, {true});
  REQUIRE(s.plugin_paths.size() == 1);
  CHECK(s.plugin_paths[0] == "/some/dir/plugins");  // relative to the pipeline file
}

TEST_CASE("every pipeline shipped in pipelines/ validates") {
  namespace fs = std::filesystem;
  int n = 0;
  for (const auto& e : fs::recursive_directory_iterator(fs::path(REGLAB_SOURCE_DIR) / "pipelines")) {
    // studies/ and sequence/ hold study files and data blocks, validated by their own suites
    const std::string path = e.path().string();
    if (e.path().extension() != ".yaml" || path.find("/studies/") != std::string::npos ||
        path.find("/sequence/") != std::string::npos)
      continue;
    Registry r = test::registry();
    INFO(e.path());
    CHECK_NOTHROW(load_pipeline(e.path().string(), r));
    ++n;
  }
  CHECK(n >= 19);  // the sixteen paper combinations, paper-best, default and the core pipeline
}
