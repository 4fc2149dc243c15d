reglab: 1
name: accurate
# reglab's default until 2026-12 (pipelines/default.yaml is now its faster
# sibling): the same stages, point-to-plane ICP on the 1 cm cloud. Use it when a
# tenth of a millimetre matters more than time. Multi-scale: FPFH and sample
# consensus on a 2 cm copy of the cloud (coarse_preprocess), with key points on a
# uniform 5 cm grid rather than ISS3D's salient points (on 30-50 % overlap ISS3D
# left 40-60 key points on the scanned-room views and RANSAC landed 180 degrees
# off). Radii are multiples of the measured resolution of the cloud each stage
# sees (about 1.5 cm for the coarse stages, 0.75-0.95 cm for the refiner).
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
