reglab_add_plugin(voxel_grid KIND filter SOURCES voxel_grid.cpp)
