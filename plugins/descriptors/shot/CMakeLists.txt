reglab_add_plugin(shot KIND descriptor SOURCES shot.cpp)
