reglab_add_plugin(normals KIND filter SOURCES normals.cpp)
