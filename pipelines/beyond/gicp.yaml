reglab: 1
name: beyond-gicp
# accurate.yaml (the default before 2026-12) with Generalized ICP (Segal 2009) as the refiner: the same coarse
# stages (FPFH and sample consensus on a 2 cm copy, key points on a 5 cm grid),
# then plane-to-plane ICP on the 1 cm cloud, at accurate.yaml's correspondence
# distance and iteration cap, each point's covariance from its normal (the
# normals filter's 3res neighbourhood; `covariance_from: neighbours` takes its
# 20 nearest neighbours instead, as Open3D does).
# Measured against Open3D's registration_generalized_icp: bench/beyond_refiners.py.
preprocess:
  - voxel_grid: {leaf: 1cm}
  - normals: {radius: 3res}
coarse_preprocess:
  - voxel_grid: {leaf: 2cm}
detector:   {uniform: {leaf: 5cm}}
descriptor: {fpfh: {radius: 5res}}
aligner:    {ransac: {max_iterations: 50000, inlier_threshold: 2.5res, seed: 42}}
refiner:    {gicp: {covariance_neighbours: 20, max_correspondence_distance: 3res, max_iterations: 50}}
