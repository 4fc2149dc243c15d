reglab_add_plugin(susan KIND detector SOURCES susan.cpp LIBS reglab_plugin_support)
