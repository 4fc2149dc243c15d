#pragma once
// A generated indoor scene with known geometry, for the tests and the plugin
// contract's small-scene check (core/src/contract.cpp): floor, two walls, a
// table, boxes, a sphere and a cylinder, densely sampled with exact normals and
// colour patterns. Test-only: not installed, not part of reglab's API (the
// functions are in libreglab_core because the contract uses them).
#include <cstdint>

#include "reglab/types.hpp"

namespace reglab {

struct SyntheticSceneOptions {
  double spacing = 0.005;  // sample spacing on every surface, metres
  double noise = 0.0;      // Gaussian noise on positions (sigma, metres)
  uint64_t seed = 1;
  double extent = 2.0;     // room edge length, metres
};

Cloud::Ptr make_synthetic_scene(const SyntheticSceneOptions& options = {});

// T = translation(t) * rotation(angle about axis); the usual "moved by" transform.
Eigen::Isometry3d make_transform(double angle_deg, const Eigen::Vector3d& axis, const Eigen::Vector3d& translation);

}  // namespace reglab
