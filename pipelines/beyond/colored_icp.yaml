reglab: 1
name: beyond-colored-icp
# accurate.yaml (the default before 2026-12) with coloured ICP (Park, Zhou, Koltun 2017) as the refiner: the
# same coarse stages, then the joint photometric and geometric objective
# (lambda_geometric 0.968, Open3D's) coarse to fine on voxel copies at 4res and
# 2res before the 1 cm cloud itself (Open3D's tutorial schedule, 4 / 2 / 1 cm).
# Needs coloured clouds: on clouds without colour the refiner stops with an input
# error naming icp_point_to_plane (pipelines/accurate.yaml) instead.
# Measured against Open3D's registration_colored_icp: bench/beyond_refiners.py.
preprocess:
  - voxel_grid: {leaf: 1cm}
  - normals: {radius: 3res}
coarse_preprocess:
  - voxel_grid: {leaf: 2cm}
detector:   {uniform: {leaf: 5cm}}
descriptor: {fpfh: {radius: 5res}}
aligner:    {ransac: {max_iterations: 50000, inlier_threshold: 2.5res, seed: 42}}
refiner:    {colored_icp: {lambda_geometric: 0.968, scales: 3, max_correspondence_distance: 3res, max_iterations: 50}}
