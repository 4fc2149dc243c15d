reglab_add_plugin(harris3d KIND detector SOURCES harris3d.cpp)
