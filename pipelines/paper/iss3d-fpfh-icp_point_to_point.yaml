reglab: 1
name: iss3d-fpfh-icp_point_to_point
# One of the paper's sixteen combinations (Amamra & Boumaza): detector x descriptor x
# refiner, with the same preprocessing and coarse alignment for all of them.
#   detector:   ISS3D (PCL ISSKeypoint3D)
#   descriptor: FPFH, 33 bins; 10res = about 7.5 cm: with 5res (3.75 cm) RANSAC found
#               2-5 inliers on PCL's consecutive captures 3->2, 4->3, 5->4 with every
#               detector, ISS3D included (tests/matrix/paper_pairs.py, issue 22)
#   aligner:    sample consensus with pre-rejection
#   refiner:    point-to-point ICP (PCL IterativeClosestPoint, SVD)
# Radii are multiples of the measured cloud resolution (about 0.75 cm after the
# 1 cm voxel grid on a Kinect frame).
preprocess:
  - voxel_grid: {leaf: 1cm}
  - normals: {radius: 3res}
detector:   {iss3d: {salient_radius: 6res, non_max_radius: 4res}}
descriptor: {fpfh: {radius: 10res}}
aligner:    {ransac: {max_iterations: 50000, inlier_threshold: 2.5res, seed: 42}}
refiner:    {icp_point_to_point: {max_correspondence_distance: 3res, max_iterations: 50}}
