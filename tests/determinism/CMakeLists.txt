reglab_add_test_suite(determinism_tests test_determinism.cpp test_pipeline_determinism.cpp)
target_include_directories(determinism_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../refiners)
