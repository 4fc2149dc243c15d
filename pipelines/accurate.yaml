reglab: 1
name: accurate
# reglab's default until 2026-12: the stages of pipelines/default.yaml (whose
# comment says why each), at half its voxel sizes: FPFH and sample consensus on a
# 2 cm copy, point-to-plane ICP on the 1 cm cloud (radii in res: about 1.5 cm for
# the coarse stages, 0.75-0.95 cm for the refiner), RANSAC with PCL's two
# candidate descriptors per key point and 50 000 draws. Use it when a tenth of a
# millimetre matters more than time.
#
# Against the default, on bench/partial_overlap.py (21 pairs, one command; the
# figures in the note of 2026-12-24): 2.4x its computation time; the same pairs
# recovered; on the simulated room pairs RTE 0.01-0.08 cm (default 0.03-0.26 cm),
# on the recovered frag_115 pairs 0.04-0.46 cm (default 0.03-1.40 cm).
preprocess:
  - voxel_grid: {leaf: 1cm}
  - normals: {radius: 3res}
coarse_preprocess:
  - voxel_grid: {leaf: 2cm}
detector:   {uniform: {leaf: 5cm}}
descriptor: {fpfh: {radius: 5res}}
aligner:    {ransac: {max_iterations: 50000, inlier_threshold: 2.5res, seed: 42}}
refiner:    {icp_point_to_plane: {max_correspondence_distance: 3res, max_iterations: 50}}
