reglab_add_plugin(iss3d KIND detector SOURCES iss3d.cpp LIBS reglab_plugin_support)
