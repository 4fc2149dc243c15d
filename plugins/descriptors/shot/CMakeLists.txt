reglab_add_plugin(shot KIND descriptor SOURCES shot.cpp LIBS reglab_plugin_support)
