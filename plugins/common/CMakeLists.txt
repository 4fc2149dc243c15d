# Helpers the in-tree plugins share (normals on demand, key point clouds, threads,
# the one ICP loop). Static and PIC: each plugin carries its own copy, the ABI
# stays core's types only.
add_library(reglab_plugin_support STATIC
  src/support.cpp src/detector_support.cpp
  src/icp.cpp src/icp_estimator.cpp src/robust_kernel.cpp src/icp_correspondences.cpp
  src/icp_iteration.cpp src/icp_evaluation.cpp src/icp_credibility.cpp)
target_include_directories(reglab_plugin_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(reglab_plugin_support PUBLIC reglab)
set_target_properties(reglab_plugin_support PROPERTIES CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
reglab_target_warnings(reglab_plugin_support)
