reglab_add_plugin(gnc_tls KIND aligner SOURCES gnc_tls.cpp max_clique.cpp)
