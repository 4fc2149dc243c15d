reglab_add_plugin(iss3d KIND detector SOURCES iss3d.cpp)
