reglab_add_plugin(sift3d KIND detector SOURCES sift3d.cpp)
