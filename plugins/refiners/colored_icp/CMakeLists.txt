reglab_add_plugin(colored_icp KIND refiner SOURCES colored_icp.cpp)
