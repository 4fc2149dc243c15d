reglab: 1
name: paper-best-2cm
# paper-best (ISS3D, SHOT, sample consensus, point-to-plane ICP) on a 2 cm voxel
# grid: the studies' base. A 1 cm grid keeps about 4x the points and made one
# cell of paper-quick take 5-20 s on the shared 2-core machine (measured), which
# a study of hundreds of cells cannot afford. Radii stay in resolution units.
preprocess:
  - voxel_grid: {leaf: 2cm}
  - normals: {radius: 3res}
detector:   {iss3d: {salient_radius: 6res, non_max_radius: 4res}}
descriptor: {shot: {radius: 10res}}
aligner:    {ransac: {max_iterations: 20000, inlier_threshold: 2.5res}}
refiner:    {icp_point_to_plane: {max_correspondence_distance: 3res, max_iterations: 30}}
