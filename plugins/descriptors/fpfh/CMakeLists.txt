reglab_add_plugin(fpfh KIND descriptor SOURCES fpfh.cpp)
