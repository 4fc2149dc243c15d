reglab_add_test_suite(detectors_tests test_detectors.cpp)

# The measurement tool behind the key point counts in the detectors' READMEs (not a test).
add_executable(detector_counts detector_counts.cpp)
target_link_libraries(detector_counts PRIVATE reglab)
target_compile_definitions(detector_counts PRIVATE
  REGLAB_PLUGIN_DIR="${PROJECT_BINARY_DIR}/${CMAKE_INSTALL_LIBDIR}/reglab/plugins")
reglab_target_warnings(detector_counts)
# the plugins it loads are built with them (reglab_plugins); it does not force them
