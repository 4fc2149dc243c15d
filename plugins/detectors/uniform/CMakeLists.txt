reglab_add_plugin(uniform KIND detector SOURCES uniform.cpp)
