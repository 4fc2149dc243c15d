# The study engine: parsing, expansion, store, workers, crash isolation, resume after kill -9, report
# numbers, and (study_slurm) a real single-node SLURM running a sharded study.
set(study_plugin_dir "${CMAKE_BINARY_DIR}/test_plugins/study")
add_library(reglab_test_crash_detector MODULE crash_detector.cpp)
target_link_libraries(reglab_test_crash_detector PRIVATE reglab_core)
set_target_properties(reglab_test_crash_detector PROPERTIES LIBRARY_OUTPUT_DIRECTORY "${study_plugin_dir}"
                                                            CXX_VISIBILITY_PRESET hidden)
reglab_target_warnings(reglab_test_crash_detector)

reglab_add_test_suite(study_tests test_study.cpp)
add_dependencies(study_tests reglab_test_crash_detector)
target_compile_definitions(study_tests PRIVATE REGLAB_STUDY_PLUGIN_DIR="${study_plugin_dir}")
find_package(SQLite3 REQUIRED)
target_link_libraries(study_tests PRIVATE SQLite::SQLite3)

# Real SLURM: start a single-node cluster, a 4-shard job array of paper-quick.yaml,
# merge, compare with a single-process run. Fails (never skips) when SLURM cannot start.
add_test(NAME study_slurm_array
         COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/slurm_test.sh" "$<TARGET_FILE:reglab_cli>"
                 "${PROJECT_SOURCE_DIR}" "${CMAKE_BINARY_DIR}/test_tmp/study_slurm")
set_tests_properties(study_slurm_array
                     PROPERTIES TIMEOUT 1800 RUN_SERIAL TRUE)
