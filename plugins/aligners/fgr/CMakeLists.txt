reglab_add_plugin(fgr KIND aligner SOURCES fgr.cpp)
