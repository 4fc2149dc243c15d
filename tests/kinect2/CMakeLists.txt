find_package(PNG REQUIRED)
find_package(JPEG REQUIRED)
reglab_add_test_suite(kinect2_tests test_kinect2.cpp)
target_link_libraries(kinect2_tests PRIVATE PNG::PNG JPEG::JPEG)
