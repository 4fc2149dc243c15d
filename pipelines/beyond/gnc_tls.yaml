reglab: 1
name: beyond-gnc_tls
# pipelines/accurate.yaml (the default before 2026-12) with GNC-TLS (Yang 2020) as the aligner in place of
# sample consensus: the same 1 cm preprocessing, the same 2 cm coarse copy with
# FPFH on a uniform 5 cm grid of key points, and the same point-to-plane ICP.
# The mutual feature matches are pre-filtered by a maximum clique of their
# pairwise-distance consistency graph (TEASER++), bounded in size and time; over
# a bound the pair is reported not converged with the reason.
preprocess:
  - voxel_grid: {leaf: 1cm}
  - normals: {radius: 3res}
coarse_preprocess:
  - voxel_grid: {leaf: 2cm}
detector:   {uniform: {leaf: 5cm}}
descriptor: {fpfh: {radius: 5res}}
aligner:    {gnc_tls: {noise_bound: 2.5res, max_clique: true, max_clique_correspondences: 8000, max_clique_time_s: 2}}
refiner:    {icp_point_to_plane: {max_correspondence_distance: 3res, max_iterations: 50}}
