#pragma once
// Helpers for reglab's tests. Data comes from generators or the repository's
// data/ folder (always there: no test skips for want of it).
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

// Path of `relative` under the repository's data/ folder; throws (the test
// fails) when the checkout lacks it.
std::string data_file(const std::string& relative);

// A frame around a cloud.
Frame frame_of(Cloud::Ptr cloud, const std::string& id = "test");

// A floor (z = 0) and a wall (x = 0), 1 m wide along y, moved `shift_y` along y,
// with normals. Nothing but `ridge` constrains a slide along y: a ridge 10 cm
// long, 5 cm wide and 3 cm high on the floor at y = 0.5-0.55, whose two 10 x 3 cm
// faces (normals +-y) pull weakly. Points are drawn at random, about one per
// square centimetre (`seed`: source and target are different samples, as two
// scans are; a regular grid would give point-to-point false minima at every grid
// step).
Cloud::Ptr floor_and_wall(double shift_y, unsigned seed, bool ridge);

}  // namespace reglab::test
