find_package(Catch2 2 REQUIRED)
include(Catch)

# Shared test helpers: the registry of the build tree, running the CLI, temp dirs, shared data.
add_library(reglab_test_support STATIC support/test_support.cpp support/catch_main.cpp)
# the synthetic scene (test-only, not installed: core/testing/)
target_include_directories(reglab_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/support
                                                     ${PROJECT_SOURCE_DIR}/core/testing/include)
target_link_libraries(reglab_test_support PUBLIC reglab Catch2::Catch2)
target_compile_definitions(reglab_test_support PUBLIC
  REGLAB_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  REGLAB_BINARY_DIR="${PROJECT_BINARY_DIR}"
  REGLAB_CLI_PATH="$<TARGET_FILE:reglab_cli>"
  REGLAB_TEST_PLUGIN_DIR="${PROJECT_BINARY_DIR}/${CMAKE_INSTALL_LIBDIR}/reglab/plugins")
reglab_target_warnings(reglab_test_support)

# reglab_add_test_suite(<name> <sources...>): one executable, one ctest per test case.
function(reglab_add_test_suite name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE reglab_test_support)
  reglab_target_warnings(${name})
  get_property(plugins GLOBAL PROPERTY REGLAB_PLUGIN_TARGETS)
  add_dependencies(${name} reglab_cli ${plugins})
  # --warn NoTests: a ctest whose name matches no Catch test case fails instead of passing empty.
  # No test skips: the data the tests read is in the repository (data/).
  catch_discover_tests(${name} TEST_PREFIX "${name}: " EXTRA_ARGS --warn NoTests PROPERTIES TIMEOUT 600)
endfunction()

file(GLOB suite_dirs LIST_DIRECTORIES true RELATIVE "${CMAKE_CURRENT_SOURCE_DIR}" "*")
foreach(dir ${suite_dirs})
  if(NOT dir STREQUAL "support" AND EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt")
    add_subdirectory(${dir})
  endif()
endforeach()
