reglab_add_plugin(symmetric_icp KIND refiner SOURCES symmetric_icp.cpp)
