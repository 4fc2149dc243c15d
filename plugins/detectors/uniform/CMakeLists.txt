reglab_add_plugin(uniform KIND detector SOURCES uniform.cpp LIBS reglab_plugin_support)
