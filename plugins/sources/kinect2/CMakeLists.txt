find_package(embree 3 REQUIRED CONFIG)
find_package(PNG REQUIRED)
find_package(JPEG REQUIRED)
reglab_add_plugin(kinect2 KIND source
  SOURCES kinect2.cpp sim.cpp scene.cpp replay.cpp trajectory_io.cpp image_io.cpp live.cpp
  LIBS embree PNG::PNG JPEG::JPEG)
# its seven files in batches, as the core's (REGLAB_UNITY_BUILD): the demo builds it
reglab_unity_build(reglab_source_kinect2)

# Live capture only when libfreenect2 is there (REGLAB_WITH_FREENECT2 = auto | ON | OFF).
string(TOUPPER "${REGLAB_WITH_FREENECT2}" _k2_fn2)
if(NOT _k2_fn2 STREQUAL "OFF")
  find_package(freenect2 QUIET)
  if(freenect2_FOUND)
    message(STATUS "kinect2: live mode with libfreenect2 ${freenect2_VERSION}")
    target_compile_definitions(reglab_source_kinect2 PRIVATE REGLAB_HAVE_FREENECT2)
    target_include_directories(reglab_source_kinect2 SYSTEM PRIVATE ${freenect2_INCLUDE_DIRS} ${freenect2_INCLUDE_DIR})
    target_link_libraries(reglab_source_kinect2 PRIVATE ${freenect2_LIBRARIES} ${freenect2_LIBRARY})
  elseif(_k2_fn2 STREQUAL "ON")
    message(FATAL_ERROR "REGLAB_WITH_FREENECT2=ON but libfreenect2 was not found (set freenect2_DIR)")
  else()
    message(STATUS "kinect2: libfreenect2 not found, mode live disabled")
  endif()
endif()
