#pragma once
// Shared by the tests of the refiners beyond the paper (gicp, colored_icp):
// a textured wall, the validate CLI on a bad parameter (a start near the truth
// and the recovery checks are views.hpp's, shared with the paper refiners').
#include <cmath>
#include <nlohmann/json.hpp>
#include <random>

#include "reglab/metrics.hpp"
#include "views.hpp"

namespace reglab::test {

// A flat wall z = 2 m, `width` x `height` from the origin, sampled at random
// about one point per square centimetre (`seed`: two scans are two samples),
// with 0.5 mm of noise along its normal and the normal (0, 0, -1). Its colour is
// a smooth texture I(x, y) = 0.5 + 0.35 sin(2 pi x / 0.4) cos(2 pi y / 0.3) in
// grey, painted at the wall point (x + shift_x, y + shift_y): the wall seen from
// a camera moved by -shift, so that T_target_source = translation(shift) when
// this is the source and a wall with shift 0 the target.
inline Cloud::Ptr textured_wall(double width, double height, double shift_x, double shift_y, unsigned seed) {
  auto c = std::make_shared<Cloud>();
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  std::normal_distribution<double> noise(0, 0.0005);
  const auto n = static_cast<int>(width * height * 1e4);
  for (int i = 0; i < n; ++i) {
    const double x = width * u(rng), y = height * u(rng);
    const double wx = x + shift_x, wy = y + shift_y;
    const double I = 0.5 + 0.35 * std::sin(2 * M_PI * wx / 0.4) * std::cos(2 * M_PI * wy / 0.3);
    Point p;
    p.x = static_cast<float>(x), p.y = static_cast<float>(y), p.z = static_cast<float>(2 + noise(rng));
    p.normal_x = 0, p.normal_y = 0, p.normal_z = -1;
    p.r = p.g = p.b = static_cast<uint8_t>(std::lround(255 * I));
    c->push_back(p);
  }
  c->width = static_cast<uint32_t>(c->size());
  c->height = 1;
  return c;
}

// A copy of the frame with every point black (no colour).
inline Frame without_colour(const Frame& f) {
  auto c = std::make_shared<Cloud>(*f.cloud);
  for (auto& p : *c) p.r = p.g = p.b = 0;
  Frame out = f;
  out.cloud = c;
  return out;
}

// `reglab validate` on a refine-only pipeline with `refiner_yaml` as its refiner
// line: the CLI's stderr and exit code.
inline CliResult validate_refiner(const std::string& name, const std::string& refiner_yaml) {
  const std::string dir = temp_dir("beyond_validate_" + name);
  write_file(dir + "/p.yaml", "reglab: 1\nrefiner:\n  " + refiner_yaml + "\n");
  return run_cli({"validate", dir + "/p.yaml"});
}

}  // namespace reglab::test
