// Typed settings (issue 18.4): every refiner reads each parameter its table
// declares once, when it is built, so a name misspelt in the reading code fails
// there, with the defaults the contract suite builds every plugin with, and not
// only on the branch of `refine` that reads it. The proof: built from its
// defaults with one declared name missing (what a reader asking for a misspelt
// name sees), every refiner throws at construction, naming that parameter.
#include "reglab/support/icp_refiner.hpp"
#include "test_support.hpp"

using namespace reglab;

namespace {

Params without(const Params& p, const std::string& name) {
  Params out;
  for (const auto& [n, v] : p.values())
    if (n != name) out.set_value(n, v, false);
  return out;
}

}  // namespace

TEST_CASE("every refiner reads its parameters when it is built: a missing or misspelt name fails there") {
  const std::string refiner =
      GENERATE(as<std::string>(), "icp_point_to_point", "icp_point_to_plane", "gicp", "colored_icp", "symmetric_icp");
  INFO("refiner " << refiner);
  const PluginEntry& e = test::registry().require(Kind::Refiner, refiner);
  const Params defaults = e.info->params.defaults();
  // what the sequence engine pairs its information matrices at: the table's 3res
  CHECK(test::registry().create<Refiner>(refiner, defaults)->correspondence_distance_m(0.01) == 3 * 0.01);
  REQUIRE(e.info->params.specs().size() >= 13);  // the shared ICP table at least
  for (const auto& spec : e.info->params.specs()) {
    INFO("parameter " << spec.name);
    CHECK_THROWS_WITH(test::registry().create<Refiner>(refiner, without(defaults, spec.name)),
                      Catch::Contains("'" + spec.name + "'"));
  }
}

TEST_CASE("the shared ICP settings: one reader for every refiner, lengths resolved per registration") {
  const ParamTable table = support::icp_param_table();
  const Params defaults = table.defaults();
  const support::IcpSettings s(defaults);
  CHECK(s.max_correspondence_distance.in_resolution);
  CHECK(s.max_correspondence_distance.value == 3);
  Frame f;
  f.resolution = 0.01;
  const support::IcpOptions o = s.options(f, "test");
  CHECK(o.max_correspondence_distance == 3 * 0.01);
  CHECK(o.kernel_scale == 0.01);
  CHECK(o.degeneracy_probe == 0);
  CHECK(o.criteria.max_iterations == 50);
  const support::IcpRefiner<support::PointToPointEstimator> refiner(defaults, "test");
  CHECK(refiner.correspondence_distance_m(0.02) == 3 * 0.02);
  for (const auto& spec : table.specs()) {
    INFO("parameter " << spec.name);
    CHECK_THROWS_WITH(support::IcpSettings(without(defaults, spec.name)), Catch::Contains("'" + spec.name + "'"));
  }
}
