# reglab_add_plugin(<name> KIND <kind> SOURCES <files...> [LIBS <targets...>])
#
# Builds one plugin as a shared library (MODULE) named reglab_<kind>_<name>,
# linked with reglab::core and the plugin kit reglab::plugin_support (the
# helpers every in-tree plugin uses: <reglab/support/...>), the same in reglab's
# tree and in a third-party project. In reglab's own tree it goes to the build
# tree's plugin folder and is installed with reglab; in a third-party project it
# goes to the project's build folder (set REGLAB_PLUGIN_OUTPUT_DIR to change
# that) and is loaded with --plugin-path.
function(reglab_add_plugin name)
  cmake_parse_arguments(ARG "" "KIND" "SOURCES;LIBS" ${ARGN})
  if(NOT ARG_KIND)
    message(FATAL_ERROR "reglab_add_plugin(${name}): KIND is required (source, filter, detector, descriptor, aligner, refiner)")
  endif()
  set(target reglab_${ARG_KIND}_${name})
  add_library(${target} MODULE ${ARG_SOURCES})
  target_link_libraries(${target} PRIVATE reglab::core reglab::plugin_support ${ARG_LIBS})
  # only the libraries it uses are loaded with it (not every PCL module reglab::core names)
  target_link_options(${target} PRIVATE "LINKER:--as-needed")
  set_target_properties(${target} PROPERTIES PREFIX "lib" CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
  if(REGLAB_PLUGIN_OUTPUT_DIR)
    set_target_properties(${target} PROPERTIES LIBRARY_OUTPUT_DIRECTORY "${REGLAB_PLUGIN_OUTPUT_DIR}")
  endif()
  if(COMMAND reglab_target_warnings)
    reglab_target_warnings(${target})
  endif()
  if(REGLAB_PLUGIN_INSTALL_DIR AND PROJECT_NAME STREQUAL "reglab")
    install(TARGETS ${target} LIBRARY DESTINATION "${REGLAB_PLUGIN_INSTALL_DIR}")
  endif()
  set_property(GLOBAL APPEND PROPERTY REGLAB_PLUGIN_TARGETS ${target})
endfunction()

# reglab_add_plugin_test(<name> KIND <kind>)
#
# A ctest check-plugin.<kind>.<name> that runs `reglab check-plugin` on the
# library reglab_add_plugin(<name> KIND <kind>) builds: the plugin contract every
# in-tree plugin passes (loads, describes itself, accepts its defaults, rejects
# a bad key, the documented outcome on empty / all-NaN / tiny / small-scene input,
# identity on identical input for aligners and refiners, 1 vs 2 threads identical).
function(reglab_add_plugin_test name)
  cmake_parse_arguments(ARG "" "KIND" "" ${ARGN})
  set(target reglab_${ARG_KIND}_${name})
  if(NOT TARGET ${target})
    message(FATAL_ERROR "reglab_add_plugin_test(${name} KIND ${ARG_KIND}): no plugin target ${target}; call reglab_add_plugin first")
  endif()
  add_test(NAME check-plugin.${ARG_KIND}.${name}
           COMMAND $<TARGET_FILE:reglab::reglab_cli> check-plugin $<TARGET_FILE:${target}>)
endfunction()

function(reglab_target_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra)
  if(REGLAB_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
endfunction()
