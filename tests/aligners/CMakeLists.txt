reglab_add_test_suite(aligners_tests test_ransac.cpp test_fgr.cpp test_gnc_tls.cpp test_stage_floor.cpp test_settings.cpp)
target_link_libraries(aligners_tests PRIVATE reglab_plugin_support)
# test_stage_floor: the iteration count ransac stops on and the arithmetic of bench/stage_floor
target_include_directories(aligners_tests PRIVATE ${PROJECT_SOURCE_DIR}/plugins/aligners/ransac ${PROJECT_SOURCE_DIR}/bench)
