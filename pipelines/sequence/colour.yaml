reglab: 1
name: colour-sequence
# The sequence pipeline of paper-best.yaml (ISS3D + SHOT-colour + RANSAC, tuned
# for `reglab reconstruct`) with coloured ICP (Park 2017) as the refiner: the
# photometric term pins what geometry leaves free between neighbouring views (a
# slide along a textured wall), and its information matrix, which weights the
# pose graph's edges, includes that term. Coloured frames only (the kinect2
# simulator's, Redwood / TUM RGB-D replays).
#
#   reglab reconstruct pipelines/sequence/colour.yaml --data pipelines/sequence/room-pan36.yaml -o out
#
# Neighbouring views are close (10 degrees on the 36-view pans), so one coarser
# scale (2res) before the 1 cm cloud is enough; ICP stops at the criteria of
# paper-best.yaml's sequence pipeline.
#
# Measured by odometry alone (`WORK=DIR VIEWS=8 SEQUENCES=frag115
# bench/sequence_odometry.py build/bin/reglab`: the first 8 views of the coloured
# frag_115 orbit, 10 degrees apart): ATE 3.0 mm, against 7.2 mm with
# paper-best.yaml's point-to-plane and 30.8 mm with Open3D 0.16's
# compute_rgbd_odometry (hybrid term, its default depth_diff_max 3 cm; 72.7 mm
# at 7 cm).
preprocess:
  - voxel_grid: {leaf: 1cm}
  - normals: {radius: 3res}
coarse_preprocess:
  - voxel_grid: {leaf: 2cm}
detector:   {iss3d: {salient_radius: 4res, non_max_radius: 4res}}
descriptor: {shot: {radius: 6res, color: auto}}
aligner:    {ransac: {max_iterations: 20000, inlier_threshold: 2.5res, correspondence_randomness: 2, seed: 42}}
refiner:    {colored_icp: {scales: 2, max_correspondence_distance: 3res, max_iterations: 50, transformation_epsilon: 1e-8, relative_rmse: 1e-4}}
