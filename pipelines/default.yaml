reglab: 1
name: default
# reglab's default (what `reglab run` uses without a pipeline file). Multi-scale:
# FPFH and sample consensus on a 4 cm copy of the cloud (coarse_preprocess), with
# key points on a uniform 5 cm grid rather than ISS3D's salient points (on 30-50 %
# overlap ISS3D left 40-60 key points on the scanned-room views and RANSAC landed
# 180 degrees off); point-to-plane ICP on the 2 cm cloud. Radii are multiples of
# the measured resolution of the cloud each stage sees (about 2.7 cm for the
# coarse stages, 1.5 cm for the refiner).
#
# Chosen on bench/partial_overlap.py (21 simulated and real pairs against Open3D's
# fastest configuration that recovers each; issue 20) for speed at no loss of
# pairs: 0.42x the computation of pipelines/accurate.yaml (this file at 1 / 2 cm,
# the default before), the same 19 of 21 pairs recovered, and with RANSAC seeds
# 1-4 as well as 42. The price is accuracy, still within Open3D's on every room
# pair: RTE 0.03-0.26 cm on the simulated room pairs (accurate.yaml 0.01-0.08 cm,
# Open3D 0.11-0.55 cm). RANSAC pairs each key point with its nearest descriptor
# (correspondence_randomness 1, as Open3D), so its confidence test can stop early,
# and draws at most 25 000 hypotheses.
preprocess:
  - voxel_grid: {leaf: 2cm}
  - normals: {radius: 3res}
coarse_preprocess:
  - voxel_grid: {leaf: 4cm}
detector:   {uniform: {leaf: 5cm}}
descriptor: {fpfh: {radius: 5res}}
aligner:    {ransac: {max_iterations: 25000, inlier_threshold: 2.5res, correspondence_randomness: 1, seed: 42}}
refiner:    {icp_point_to_plane: {max_correspondence_distance: 3res, max_iterations: 50}}
