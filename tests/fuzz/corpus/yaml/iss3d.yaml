reglab: 1
name: iss3d-fpfh-ransac-icp_plane
# The core issue's reference pipeline: ISS3D key points, FPFH, sample consensus
# with pre-rejection, point-to-plane ICP. Radii are in multiples of the
# measured cloud resolution, so the file works at any voxel size.
preprocess:
  - voxel_grid: {leaf: 1cm}
  - normals: {radius: 3res}
detector:   {iss3d: {salient_radius: 6res, non_max_radius: 4res}}
descriptor: {fpfh: {radius: 5res}}
aligner:    {ransac: {max_iterations: 50000, inlier_threshold: 2.5res, seed: 42}}
refiner:    {icp_point_to_plane: {max_correspondence_distance: 3res, max_iterations: 50}}
