reglab_add_plugin(voxel_grid KIND filter SOURCES voxel_grid.cpp LIBS reglab_plugin_support)
