reglab: 1
name: paper-best-full
# base-2cm.yaml's stages at the resolution of the captures (no voxel grid): the
# base of paper-full.yaml. range_crop keeps the Kinect's valid range and drops the
# capture's invalid (NaN) pixels; radii stay in resolution units, except the ones a
# study sweeps.
preprocess:
  - range_crop: {min: 0.3, max: 4.5}
  - normals: {radius: 3res}
detector:   {iss3d: {salient_radius: 6res, non_max_radius: 4res}}
descriptor: {shot: {radius: 10res}}
aligner:    {ransac: {max_iterations: 20000, inlier_threshold: 2.5res}}
refiner:    {icp_point_to_plane: {max_correspondence_distance: 3res, max_iterations: 30}}
