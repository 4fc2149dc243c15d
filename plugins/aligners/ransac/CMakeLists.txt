reglab_add_plugin(ransac KIND aligner SOURCES ransac.cpp LIBS reglab_plugin_support)
