#pragma once
// Kinect V2 depth simulation by ray casting (Embree 3) with the noise model of
// Fankhauser et al. 2015 (axial, lateral), flying pixels and grazing dropout.
#include <cstdint>
#include <memory>
#include <vector>

#include "reglab/types.hpp"
#include "scene.hpp"

namespace reglab::kinect2 {

// Open3D's Kinect V2 default, at depth resolution.
CameraIntrinsics kinect2_intrinsics();
CameraIntrinsics primesense_intrinsics();

// Every term can be switched off (0) or scaled.
struct NoiseModel {
  double axial_scale = 1.0;        // multiplies sigma_z(z, theta)
  double lateral_px = 1.6;         // std of the lateral (edge position) noise, pixels
  double flying_probability = 0.5;  // chance that a pixel on a depth edge returns a mixed depth
  double edge_threshold = 0.05;    // depth jump (m) between neighbours that makes a depth edge
  double dropout_scale = 1.0;      // multiplies the grazing-angle dropout probability
  double grazing_start = 1.2217;   // incidence angle (rad) where dropout begins (70 deg)
  double grazing_end = 1.4835;     // ... and reaches probability 1 (85 deg)
  double random_dropout = 0.0;     // extra dropout probability for any pixel
  double colour_sigma = 0.01;      // std of colour noise per channel (0..1 units)
  static NoiseModel none();
};

// Axial noise std in metres: Fankhauser 2015, z in metres, theta the incidence angle (rad).
double sigma_z(double z, double theta);

class Simulator {
 public:
  Simulator(Scene scene, int threads);
  ~Simulator();
  Simulator(const Simulator&) = delete;
  Simulator& operator=(const Simulator&) = delete;
  const Scene& scene() const { return scene_; }

  // An organized cloud (width x height) in the camera frame (x right, y down,
  // z forward); invalid pixels are NaN. Normals are NaN (a sensor does not
  // measure them). Deterministic in `seed` whatever the thread count.
  Cloud::Ptr render(const Eigen::Isometry3d& T_world_camera, const CameraIntrinsics& K, const NoiseModel& noise,
                    uint64_t seed) const;

 private:
  struct Embree;
  struct Rays;
  // the first pass: one ray per pixel (lateral noise moves where it samples): the
  // exact depth, incidence and colour of what each pixel sees
  Rays cast(const Eigen::Isometry3d& T_world_camera, const CameraIntrinsics& K, const NoiseModel& noise,
            const std::vector<uint64_t>& row_seed) const;
  // the second pass: the sensor's noise on each pixel (flying pixels, dropout,
  // axial noise, range limits, colour noise), back-projected to a point
  Cloud::Ptr measure(const Rays& rays, const CameraIntrinsics& K, const NoiseModel& noise,
                     const std::vector<uint64_t>& row_seed) const;
  Scene scene_;
  int threads_;
  std::unique_ptr<Embree> rt_;
};

}  // namespace reglab::kinect2
