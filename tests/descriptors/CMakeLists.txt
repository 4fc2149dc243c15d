reglab_add_test_suite(descriptors_tests test_shot.cpp test_fpfh.cpp)
# test_fpfh compares with PCL's FPFHEstimation on the plugin kit's surface
target_link_libraries(descriptors_tests PRIVATE reglab_plugin_support)
