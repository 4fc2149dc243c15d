reglab_add_test_suite(unit_tests test_free_space.cpp test_params.cpp test_pipeline_yaml.cpp test_matching.cpp test_cloud.cpp test_loaders.cpp
                      test_io_formats.cpp test_nearest.cpp)
