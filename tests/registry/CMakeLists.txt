# Deliberately bad libraries next to a good one, in a folder of their own.
set(bad_dir "${CMAKE_BINARY_DIR}/test_plugins/mixed")
add_library(reglab_test_not_a_plugin MODULE not_a_plugin.cpp)
add_library(reglab_test_wrong_abi MODULE wrong_abi.cpp)
target_link_libraries(reglab_test_wrong_abi PRIVATE reglab_core)
add_library(reglab_test_good MODULE good_plugin.cpp)
target_link_libraries(reglab_test_good PRIVATE reglab_core)
# the same ABI number, another key: built as with other Eigen alignment flags
add_library(reglab_test_other_key MODULE other_key.cpp)
target_link_libraries(reglab_test_other_key PRIVATE reglab_core)
target_compile_definitions(reglab_test_other_key PRIVATE EIGEN_MAX_STATIC_ALIGN_BYTES=0)
foreach(t reglab_test_not_a_plugin reglab_test_wrong_abi reglab_test_good reglab_test_other_key)
  set_target_properties(${t} PROPERTIES LIBRARY_OUTPUT_DIRECTORY "${bad_dir}" CXX_VISIBILITY_PRESET hidden)
  reglab_target_warnings(${t})
endforeach()
# A file that ends in .so but is not a library at all.
file(MAKE_DIRECTORY "${bad_dir}")
file(WRITE "${bad_dir}/libgarbage.so" "this is not an ELF file\n")

reglab_add_test_suite(registry_tests test_registry.cpp)
add_dependencies(registry_tests reglab_test_not_a_plugin reglab_test_wrong_abi reglab_test_good reglab_test_other_key)
target_compile_definitions(registry_tests PRIVATE REGLAB_MIXED_PLUGIN_DIR="${bad_dir}"
                                                  REGLAB_PLUGIN_SOURCE_DIR="${PROJECT_SOURCE_DIR}/plugins")
