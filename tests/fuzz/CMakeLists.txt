# Fuzzing (issue 10). The normal build runs every corpus input through the same
# entry functions as a regression test; REGLAB_FUZZ=ON with clang also builds
# the libFuzzer executables (bench/fuzz.sh configures build-fuzz/ that way).
option(REGLAB_FUZZ "Build the libFuzzer targets (needs clang)" OFF)

set(_fuzz_kinect2 ${PROJECT_SOURCE_DIR}/plugins/sources/kinect2)
add_library(reglab_fuzz_entries STATIC fuzz_entries.cpp ${_fuzz_kinect2}/trajectory_io.cpp)
target_include_directories(reglab_fuzz_entries PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} PRIVATE ${_fuzz_kinect2})
target_link_libraries(reglab_fuzz_entries PUBLIC reglab)
target_compile_definitions(reglab_fuzz_entries PRIVATE
  REGLAB_FUZZ_PLUGIN_DIR="${PROJECT_BINARY_DIR}/${CMAKE_INSTALL_LIBDIR}/reglab/plugins")
reglab_target_warnings(reglab_fuzz_entries)

set(REGLAB_FUZZ_TARGETS pcd ply yaml transform trajectory)

add_executable(fuzz_corpus_regression corpus_regression.cpp)
target_link_libraries(fuzz_corpus_regression PRIVATE reglab_fuzz_entries)
reglab_target_warnings(fuzz_corpus_regression)
get_property(_fuzz_plugins GLOBAL PROPERTY REGLAB_PLUGIN_TARGETS)
add_dependencies(fuzz_corpus_regression ${_fuzz_plugins})
foreach(t ${REGLAB_FUZZ_TARGETS})
  add_test(NAME fuzz_corpus.${t}
           COMMAND fuzz_corpus_regression ${t} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${t})
  set_tests_properties(fuzz_corpus.${t} PROPERTIES LABELS "loaders;fuzz" TIMEOUT 300)
endforeach()

if(REGLAB_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "REGLAB_FUZZ=ON needs clang (CMAKE_CXX_COMPILER=clang++)")
  endif()
  foreach(t ${REGLAB_FUZZ_TARGETS})
    add_executable(fuzz_${t} fuzz_target.cpp)
    target_compile_definitions(fuzz_${t} PRIVATE REGLAB_FUZZ_ENTRY=fuzz_${t})
    target_compile_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
    target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
    target_link_libraries(fuzz_${t} PRIVATE reglab_fuzz_entries)
    if(t STREQUAL "yaml")  # the pipeline reader looks plugins up; the loaders need none
      add_dependencies(fuzz_${t} ${_fuzz_plugins})
    endif()
  endforeach()
endif()
