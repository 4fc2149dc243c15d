#include <cmath>

#include "reglab/params.hpp"
#include "test_support.hpp"

using namespace reglab;
using Catch::Matchers::Contains;

TEST_CASE("lengths parse metres, cm, mm and resolution multiples") {
  CHECK(parse_length("0.03").value == Approx(0.03));
  CHECK_FALSE(parse_length("0.03").in_resolution);
  CHECK(parse_length("3cm").value == Approx(0.03));
  CHECK(parse_length("30mm").value == Approx(0.03));
  CHECK(parse_length("0.03m").value == Approx(0.03));
  CHECK(parse_length(" 2.5 cm ").value == Approx(0.025));
  const Length r = parse_length("6res");
  CHECK(r.in_resolution);
  CHECK(r.value == Approx(6));
  CHECK(r.metres(0.005) == Approx(0.03));
  CHECK(parse_length("3cm").metres(0.005) == Approx(0.03));  // absolute lengths ignore the resolution
}

TEST_CASE("bad length units are input errors naming the fix") {
  for (const char* bad : {"3km", "abc", "", "3 inches", "cm"}) {
    INFO(bad);
    try {
      parse_length(bad, {"f.yaml", 3, 7});
      FAIL("no error");
    } catch (const InputError& e) {
      CHECK_THAT(e.what(), Contains("f.yaml:3:7"));
      CHECK_THAT(e.what(), Contains("6res"));
    }
  }
}

TEST_CASE("angles parse degrees and radians, bare numbers are degrees") {
  CHECK(parse_angle("90deg") == Approx(M_PI / 2));
  CHECK(parse_angle("90") == Approx(M_PI / 2));
  CHECK(parse_angle("0.5rad") == Approx(0.5));
  CHECK_THROWS_AS(parse_angle("5grad"), InputError);
}

static ParamTable table() {
  return {p_int("iterations", 10, 1, 100, "iterations"), p_double("ratio", 0.5, 0.0, 1.0, "ratio"),
          p_length("radius", "6res", 0.001, 1.0, "radius"), p_bool("mutual", false, "mutual"),
          p_enum("method", "HARRIS", {"HARRIS", "NOBLE", "LOWE"}, "method"), p_angle("angle", "30deg", 0, 90, "a"),
          p_list("paths", {}, "files"), p_string("name", "x", "name")};
}

TEST_CASE("defaults come from the table") {
  const Params p = table().defaults();
  CHECK(p.integer("iterations") == 10);
  CHECK(p.real("ratio") == Approx(0.5));
  CHECK(p.length("radius").in_resolution);
  CHECK(p.length("radius").value == Approx(6));
  CHECK_FALSE(p.boolean("mutual"));
  CHECK(p.str("method") == "HARRIS");
  CHECK(p.angle("angle") == Approx(M_PI / 6));
  CHECK(p.list("paths").empty());
  CHECK_FALSE(p.given("ratio"));
}

TEST_CASE("values override defaults and are validated") {
  const ParamTable t = table();
  const Params p = t.with({{"iterations", "42"}, {"radius", "3cm"}, {"mutual", "true"}, {"paths", "a.pcd, b.pcd"}});
  CHECK(p.integer("iterations") == 42);
  CHECK(p.given("iterations"));
  CHECK(p.length("radius").value == Approx(0.03));
  CHECK(p.boolean("mutual"));
  CHECK(p.list("paths") == std::vector<std::string>{"a.pcd", "b.pcd"});
}

TEST_CASE("out of range values name the range") {
  const ParamTable t = table();
  try {
    t.with({{"iterations", "1000"}});
    FAIL("no error");
  } catch (const InputError& e) {
    CHECK_THAT(e.what(), Contains("out of range [1, 100]"));
  }
  CHECK_THROWS_AS(t.with({{"ratio", "-0.1"}}), InputError);
  CHECK_THROWS_AS(t.with({{"radius", "5m"}}), InputError);       // above 1 m
  CHECK_THROWS_AS(t.with({{"radius", "0.1mm"}}), InputError);    // below 1 mm
  CHECK_THROWS_AS(t.with({{"radius", "-2res"}}), InputError);    // resolution multiples must be positive
  CHECK_THROWS_AS(t.with({{"angle", "120deg"}}), InputError);
}

TEST_CASE("wrong types are input errors") {
  const ParamTable t = table();
  CHECK_THROWS_AS(t.with({{"iterations", "ten"}}), InputError);
  CHECK_THROWS_AS(t.with({{"iterations", "1.5"}}), InputError);
  CHECK_THROWS_AS(t.with({{"ratio", "half"}}), InputError);
  CHECK_THROWS_AS(t.with({{"ratio", "nan"}}), InputError);
  CHECK_THROWS_AS(t.with({{"mutual", "maybe"}}), InputError);
}

TEST_CASE("unknown keys and enum values get a did-you-mean") {
  const ParamTable t = table();
  try {
    t.with({{"iteratons", "5"}}, "iss3d");
    FAIL("no error");
  } catch (const InputError& e) {
    CHECK_THAT(e.what(), Contains("unknown parameter 'iteratons' for iss3d"));
    CHECK_THAT(e.what(), Contains("did you mean 'iterations'"));
  }
  try {
    t.with({{"method", "NOBEL"}});
    FAIL("no error");
  } catch (const InputError& e) {
    CHECK_THAT(e.what(), Contains("did you mean 'NOBLE'"));
  }
}

TEST_CASE("did_you_mean only suggests close words") {
  CHECK(did_you_mean("radiu", {"radius", "threads"}) == "radius");
  CHECK(did_you_mean("salient", {"salient_radius", "non_max_radius"}) == "salient_radius");
  CHECK(did_you_mean("zzzzzz", {"radius", "threads"}).empty());
}

TEST_CASE("Params accessors refuse undeclared names and wrong types") {
  const Params p = table().defaults();
  CHECK_THROWS_AS(p.integer("nope"), RuntimeError);
  CHECK_THROWS_AS(p.boolean("iterations"), RuntimeError);
  CHECK(p.real("iterations") == Approx(10));  // ints read as doubles are fine
}
