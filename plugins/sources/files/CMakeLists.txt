reglab_add_plugin(files KIND source SOURCES files.cpp)
