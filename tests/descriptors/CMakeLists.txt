reglab_add_test_suite(descriptors_tests test_shot.cpp test_fpfh.cpp)
# test_fpfh compares with PCL's FPFHEstimation on the plugin kit's surface
target_link_libraries(descriptors_tests PRIVATE reglab_plugin_support)
# test_fpfh compares fpfh's pair features in lanes with one pair at a time; test_shot shot's
# acos and atan2 with the library's
target_include_directories(descriptors_tests PRIVATE ${PROJECT_SOURCE_DIR}/plugins/descriptors/fpfh
                                                   ${PROJECT_SOURCE_DIR}/plugins/descriptors/shot)
