# Every folder plugins/<kind>/<name>/ with a CMakeLists.txt is a plugin: adding
# one is adding a folder, nothing here lists them.
add_subdirectory(common)
file(GLOB plugin_dirs LIST_DIRECTORIES true RELATIVE "${CMAKE_CURRENT_SOURCE_DIR}" "*/*")
list(SORT plugin_dirs)
foreach(dir ${plugin_dirs})
  if(NOT dir MATCHES "^common/" AND EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt")
    add_subdirectory(${dir})
  endif()
endforeach()

# `reglab_plugins`: every plugin library (what scripts/demo builds beside the CLI)
get_property(reglab_plugin_targets GLOBAL PROPERTY REGLAB_PLUGIN_TARGETS)
add_custom_target(reglab_plugins DEPENDS ${reglab_plugin_targets})
