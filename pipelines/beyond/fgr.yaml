reglab: 1
name: beyond-fgr
# pipelines/accurate.yaml (the default before 2026-12) with Fast Global Registration (Zhou 2016) as the
# aligner in place of sample consensus: the same 1 cm preprocessing, the same
# 2 cm coarse copy with FPFH on a uniform 5 cm grid of key points, and the same
# point-to-plane ICP. FGR matches the features once (mutual nearest neighbours,
# tuple test) and solves a Geman-McClure objective with graduated non-convexity:
# no sampling, so it is one deterministic optimisation rather than 50000 draws.
preprocess:
  - voxel_grid: {leaf: 1cm}
  - normals: {radius: 3res}
coarse_preprocess:
  - voxel_grid: {leaf: 2cm}
detector:   {uniform: {leaf: 5cm}}
descriptor: {fpfh: {radius: 5res}}
aligner:    {fgr: {maximum_correspondence_distance: 2.5res, iteration_number: 64, seed: 42}}
refiner:    {icp_point_to_plane: {max_correspondence_distance: 3res, max_iterations: 50}}
