reglab_add_test_suite(contract_tests test_contract.cpp)
# the registry tests' folder of test plugins: a pass-through filter the contract must fail
add_dependencies(contract_tests reglab_test_good reglab_test_wrong_abi reglab_test_other_key reglab_test_not_a_plugin)
target_compile_definitions(contract_tests PRIVATE REGLAB_MIXED_PLUGIN_DIR="${CMAKE_BINARY_DIR}/test_plugins/mixed")

# `reglab check-plugin` on every in-tree plugin library: the CLI path and the CMake
# function third parties use (reglab_add_plugin_test), over the same contract
get_property(plugin_targets GLOBAL PROPERTY REGLAB_PLUGIN_TARGETS)
foreach(t ${plugin_targets})
  string(REGEX MATCH "^reglab_([a-z]+)_(.+)$" _ "${t}")
  reglab_add_plugin_test(${CMAKE_MATCH_2} KIND ${CMAKE_MATCH_1})
endforeach()

# every plugin README's parameter table is the one scripts/plugin-readmes generates
add_test(NAME docs.plugin_readmes
         COMMAND python3 ${PROJECT_SOURCE_DIR}/scripts/plugin-readmes --check $<TARGET_FILE:reglab_cli>)

# plugins (in-tree, the kit and the third-party example) include only the plugin ABI
add_test(NAME docs.plugins_include_only_the_abi
         COMMAND python3 ${CMAKE_CURRENT_SOURCE_DIR}/abi_includes.py
                 ${PROJECT_SOURCE_DIR}/plugins ${PROJECT_SOURCE_DIR}/examples/third_party_plugin)

# scripts/demo builds the CLI and exactly the plugins its pipelines run
add_test(NAME docs.demo_builds_what_it_runs
         COMMAND python3 ${CMAKE_CURRENT_SOURCE_DIR}/demo_targets.py $<TARGET_FILE:reglab_cli> ${REGLAB_PLUGIN_OUTPUT_DIR})
