reglab_add_plugin(ransac KIND aligner SOURCES ransac.cpp)
