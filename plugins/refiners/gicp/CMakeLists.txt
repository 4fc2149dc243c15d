reglab_add_plugin(gicp KIND refiner SOURCES gicp.cpp)
