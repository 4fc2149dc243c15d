// A shared library without the reglab_plugin_info symbol.
extern "C" __attribute__((visibility("default"))) int some_function() { return 42; }
