reglab_add_plugin(range_crop KIND filter SOURCES range_crop.cpp)
