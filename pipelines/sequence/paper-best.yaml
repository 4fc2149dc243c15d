reglab: 1
name: paper-best-sequence
# paper-best (ISS3D + SHOT + RANSAC + point-to-plane ICP at a 1 cm voxel) tuned
# for `reglab reconstruct`: the pipeline to run on a sequence.
#
#   reglab reconstruct pipelines/sequence/paper-best.yaml --data pipelines/sequence/room-pan36.yaml -o out
#
# paper-best is tuned for single pairs up to 45 degrees apart with partial overlap;
# in a sequence the pairs are neighbouring views (10 degrees apart on the 36-view
# pans) and each view's coarse result is checked against a constant-velocity
# guess, so the coarse stages can be lighter. What changed, and what it bought on
# the 36-view room pan (bench/sequence.sh, mean per view):
#  - ISS3D non_max_radius 4res (paper-best: 2res): about 1100 key points per view
#    instead of 3700, so SHOT-colour matching (1344 floats) and RANSAC's scoring
#    cost a third;
#  - RANSAC: 2 candidates per key point (paper-best: 5) and at most 20000 iterations
#    (50000): its confidence stop can end the search;
#  - ICP stops at a 0.1 mm / 0.006 degree step or a 1e-4 relative RMSE change
#    (defaults: 1e-10 and 1e-6, which run to tens of iterations for sub-micron steps).
# Measured on the 36-view room pan with loop closure (bench/sequence.sh, 2 threads,
# shared machine at load 2.2-4.5; mean per view), against paper-best.yaml:
#   align 3.15 -> 0.11 s, describe 0.38 -> 0.05 s, refine 0.65 -> 0.26 s, loop
#   closure 2.33 -> 0.21 s (each candidate is a lighter coarse registration);
#   all of a view 8.6 -> 1.5 s wall, 8.3 -> 2.6 s CPU (1.4 s / 2.2 s CPU when
#   the next view is prepared while one registers, the default);
#   ATE with loop closure 0.21 -> 0.23 cm, odometry drift 0.39 -> 0.42 cm.
#   (preprocess 1.29 -> 0.42 s came from the
#   normals filter's batched neighbour search, which every pipeline now has.)
preprocess:
  - voxel_grid: {leaf: 1cm}
  - normals: {radius: 3res}
coarse_preprocess:
  - voxel_grid: {leaf: 2cm}
detector:   {iss3d: {salient_radius: 4res, non_max_radius: 4res}}
descriptor: {shot: {radius: 6res, color: auto}}
aligner:    {ransac: {max_iterations: 20000, inlier_threshold: 2.5res, correspondence_randomness: 2, seed: 42}}
refiner:    {icp_point_to_plane: {max_correspondence_distance: 3res, max_iterations: 50, transformation_epsilon: 1e-8, relative_rmse: 1e-4}}
