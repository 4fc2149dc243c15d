#pragma once
// Helpers for reglab's tests. Data comes from generators or ../shared/data
// (tests that use it skip when it is absent).
#include <catch2/catch.hpp>
#include <optional>
#include <string>
#include <vector>

#include "reglab/registry.hpp"
#include "reglab/types.hpp"

namespace reglab::test {

// Registry over the build tree's plugin folder only (not the user's environment).
const Registry& registry();

struct CliResult {
  int exit_code = -1;
  std::string out, err;
};
// Runs the built `reglab` with `args` (each quoted for the shell); never throws.
CliResult run_cli(const std::vector<std::string>& args);

// A fresh empty directory under the build tree's test area.
std::string temp_dir(const std::string& name);
void write_file(const std::string& path, const std::string& text);

// Path of a file in ../shared/data (or $REGLAB_SHARED_DATA), when present.
std::optional<std::string> shared_data(const std::string& relative);

// A frame around a cloud.
Frame frame_of(Cloud::Ptr cloud, const std::string& id = "test");

}  // namespace reglab::test

namespace reglab::test {
// True when REGLAB_REQUIRE_SHARED_DATA=1 (.ci/run sets it): a test that would
// skip for want of ../shared/data fails instead.
bool shared_data_required();
}  // namespace reglab::test

// Skips the rest of a test case because ../shared/data (or a file in it) is
// absent (Catch2 v2 has no SKIP). ctest shows the test as skipped: the suites
// set SKIP_REGULAR_EXPRESSION on the marker printed here (tests/CMakeLists.txt).
// Under REGLAB_REQUIRE_SHARED_DATA=1 the test fails instead.
#define REGLAB_SKIP_MARKER "reglab-test-skipped:"
#define REGLAB_SKIP(msg)                                                         \
  do {                                                                           \
    if (reglab::test::shared_data_required())                                    \
      FAIL("REGLAB_REQUIRE_SHARED_DATA=1 but " << msg);                          \
    WARN(REGLAB_SKIP_MARKER " " << msg);                                         \
    return;                                                                      \
  } while (0)
