reglab: 1
name: default
# reglab's default (what `reglab run` uses without a pipeline file): measured best
# on partial overlap (bench/partial_overlap.sh, tests/matrix "shipped"). Multi-scale:
# FPFH and sample consensus on a 2 cm copy of the cloud (coarse_preprocess), with
# key points on a uniform 5 cm grid rather than ISS3D's salient points (on 30-50 %
# overlap ISS3D left 40-60 key points on the scanned-room views and RANSAC landed
# 180 degrees off); point-to-plane ICP on the 1 cm cloud. Radii are multiples of
# the measured resolution of the cloud each stage sees (about 1.5 cm for the
# coarse stages, 0.75-0.95 cm for the refiner).
preprocess:
  - voxel_grid: {leaf: 1cm}
  - normals: {radius: 3res}
coarse_preprocess:
  - voxel_grid: {leaf: 2cm}
detector:   {uniform: {leaf: 5cm}}
descriptor: {fpfh: {radius: 5res}}
aligner:    {ransac: {max_iterations: 50000, inlier_threshold: 2.5res, seed: 42}}
refiner:    {icp_point_to_plane: {max_correspondence_distance: 3res, max_iterations: 50}}
