reglab: 1
name: paper-best
# The paper's conclusion (Amamra & Boumaza): ISS3D key points, SHOT descriptors,
# sample consensus with pre-rejection, point-to-plane ICP. Radii are in
# multiples of the measured cloud resolution (about 0.75 cm after the 1 cm voxel grid),
# so the file works at any voxel size. SHOT's radius is 10res (about 7.5 cm): the
# paper's best 3.5-4.5 cm (5-6res here) fails on PCL's real Kinect pairs
# (see plugins/descriptors/shot/README.md).
preprocess:
  - voxel_grid: {leaf: 1cm}
  - normals: {radius: 3res}
detector:   {iss3d: {salient_radius: 6res, non_max_radius: 4res}}
descriptor: {shot: {radius: 10res}}
aligner:    {ransac: {max_iterations: 50000, inlier_threshold: 2.5res, seed: 42}}
refiner:    {icp_point_to_plane: {max_correspondence_distance: 3res, max_iterations: 50}}
