reglab_add_plugin(susan KIND detector SOURCES susan.cpp)
