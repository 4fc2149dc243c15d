reglab_add_plugin(fpfh KIND descriptor SOURCES fpfh.cpp LIBS reglab_plugin_support)
