reglab: 1
name: paper-best
# The paper's conclusion (Amamra & Boumaza): ISS3D key points, SHOT descriptors,
# sample consensus with pre-rejection, point-to-plane ICP. Radii are in multiples
# of the measured resolution of the cloud each stage sees (about 2.2 cm on the 3 cm
# coarse copy for the coarse stages, 1.5 cm for the refiner), so the file works at
# any voxel size.
#
# Tuned on partial overlap (bench/partial_overlap.sh, tests/matrix "shipped"). The
# paper's settings at a 1 cm voxel (SHOT 3.5-4.5 cm, geometry only) recovered 3 of 7
# partial-overlap / moved tabletop pairs: neighbouring views of the scanned room
# frag_115 30-45 degrees apart and the tabletop scenes moved by 40 degrees landed
# 50-180 degrees off (too few repeatable ISS3D points in the overlap, and a
# symmetric scene's flip explains as many key points). What fixed it, measured:
#  - the coarse stages on a 2 cm copy (coarse_preprocess) with denser ISS3D points
#    (non_max_radius 2res) and SHOT at 6res (about 9 cm; 13 cm on the 3 cm copy);
#  - SHOT-colour where the frames have colour (color: auto; plain SHOT on the
#    colourless PCL captures): geometry-only SHOT missed the 30/45-degree frag_115
#    pairs under every radius and key-point density tried;
#  - 5 candidate matches per key point and RANSAC's dense verification (default).
# Then (issue 20) the voxels went from 1 / 2 cm (fine / coarse) to 2 / 3 cm: 0.4x
# the computation, the same 18 of 21 pairs of bench/partial_overlap.py recovered
# (with RANSAC seeds 1 and 2 as well as 42), RTE on the simulated room pairs
# 0.03-0.24 cm where it was 0.01-0.07 cm (the note of 2026-12-24).
preprocess:
  - voxel_grid: {leaf: 2cm}
  - normals: {radius: 3res}
coarse_preprocess:
  - voxel_grid: {leaf: 3cm}
detector:   {iss3d: {salient_radius: 4res, non_max_radius: 2res}}
descriptor: {shot: {radius: 6res, color: auto}}
aligner:    {ransac: {max_iterations: 50000, inlier_threshold: 2.5res, correspondence_randomness: 5, seed: 42}}
refiner:    {icp_point_to_plane: {max_correspondence_distance: 3res, max_iterations: 50}}
