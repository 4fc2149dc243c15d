# The plugin kit: helpers every plugin may use (normals on demand, lengths, key
# point helpers, the one ICP loop and its parts, parallel reductions), installed
# and exported as reglab::plugin_support. Static and PIC: each plugin carries its
# own copy, the ABI stays core's types only.
add_library(reglab_plugin_support STATIC
  src/support.cpp src/detector_support.cpp
  src/icp.cpp src/icp_estimator.cpp src/robust_kernel.cpp src/icp_correspondences.cpp
  src/icp_iteration.cpp src/icp_evaluation.cpp src/icp_credibility.cpp)
target_include_directories(reglab_plugin_support PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                                                         $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(reglab_plugin_support PUBLIC reglab_core)
set_target_properties(reglab_plugin_support PROPERTIES CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
reglab_target_warnings(reglab_plugin_support)
reglab_unity_build(reglab_plugin_support)
add_library(reglab::plugin_support ALIAS reglab_plugin_support)
set_target_properties(reglab_plugin_support PROPERTIES EXPORT_NAME plugin_support)
install(TARGETS reglab_plugin_support EXPORT reglabTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/reglab/support DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/reglab)
