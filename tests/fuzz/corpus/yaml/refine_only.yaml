reglab: 1
name: "refine"
preprocess:
  - voxel_grid: {leaf: 1cm}
  - normals: {radius: 3res}
refiner:
  icp_point_to_plane: {max_correspondence_distance: 1e9res, max_iterations: 30}
