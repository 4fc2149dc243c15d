// Typed settings (issue 18.4): the aligners read each parameter their table
// declares once, when they are built: built from the defaults with one declared
// name missing (what a reader asking for a misspelt name sees), each throws at
// construction, naming that parameter, not only on the branch of `align` that
// would read it.
#include "test_support.hpp"

using namespace reglab;

TEST_CASE("every aligner reads its parameters when it is built: a missing or misspelt name fails there") {
  const std::string aligner = GENERATE(as<std::string>(), "ransac", "fgr", "gnc_tls");
  INFO("aligner " << aligner);
  const PluginEntry& e = test::registry().require(Kind::Aligner, aligner);
  const Params defaults = e.info->params.defaults();
  CHECK_NOTHROW(test::registry().create<Aligner>(aligner, defaults));
  REQUIRE(e.info->params.specs().size() >= 10);
  for (const auto& spec : e.info->params.specs()) {
    INFO("parameter " << spec.name);
    Params missing;
    for (const auto& [n, v] : defaults.values())
      if (n != spec.name) missing.set_value(n, v, false);
    CHECK_THROWS_WITH(test::registry().create<Aligner>(aligner, missing), Catch::Contains("'" + spec.name + "'"));
  }
}
