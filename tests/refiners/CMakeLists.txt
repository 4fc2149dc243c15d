reglab_add_test_suite(refiners_tests test_icp.cpp test_icp_golden.cpp test_icp_strategy.cpp test_icp_point_to_point.cpp
                      test_gicp.cpp test_colored_icp.cpp test_settings.cpp)
target_link_libraries(refiners_tests PRIVATE reglab_plugin_support)
target_compile_definitions(refiners_tests PRIVATE REGLAB_ICP_GOLDEN="${CMAKE_CURRENT_SOURCE_DIR}/icp_golden.txt"
                                                  REGLAB_ICP_GOLDEN_VIEWS="${CMAKE_CURRENT_SOURCE_DIR}/golden_views")
