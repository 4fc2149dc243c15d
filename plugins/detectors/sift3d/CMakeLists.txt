reglab_add_plugin(sift3d KIND detector SOURCES sift3d.cpp LIBS reglab_plugin_support)
