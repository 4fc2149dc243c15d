reglab: 1
name: iss3d-shot-icp_point_to_plane
# One of the paper's sixteen combinations (Amamra & Boumaza): detector x descriptor x
# refiner, with the same preprocessing and coarse alignment for all of them.
#   detector:   ISS3D (PCL ISSKeypoint3D)
#   descriptor: SHOT, 352 floats; 15res = about 11 cm (the paper's best, 3.5-4.5 cm,
#               is 5-6res here and fails on PCL's real Kinect pairs: see plugins/descriptors/shot;
#               10res left Harris3D and SIFT3D 2-4 RANSAC inliers on consecutive captures:
#               tests/matrix/paper_pairs.py, issue 22)
#   aligner:    sample consensus with pre-rejection
#   refiner:    point-to-plane ICP
# Radii are multiples of the measured cloud resolution (about 0.75 cm after the
# 1 cm voxel grid on a Kinect frame).
preprocess:
  - voxel_grid: {leaf: 1cm}
  - normals: {radius: 3res}
detector:   {iss3d: {salient_radius: 6res, non_max_radius: 4res}}
descriptor: {shot: {radius: 15res}}
aligner:    {ransac: {max_iterations: 50000, inlier_threshold: 2.5res, seed: 42}}
refiner:    {icp_point_to_plane: {max_correspondence_distance: 3res, max_iterations: 50}}
