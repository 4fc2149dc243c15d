reglab_add_test_suite(cli_tests test_cli.cpp)

# The bad-input catalogue (tests/cli/bad_inputs): generated inputs, one ctest per area.
find_package(Python3 COMPONENTS Interpreter)
if(Python3_Interpreter_FOUND)
  foreach(area clouds yaml transforms data plugins outputs arguments headers aliases numbers studies)
    add_test(NAME bad_inputs.${area}
             COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/bad_inputs/run.py
                     $<TARGET_FILE:reglab_cli> ${CMAKE_CURRENT_BINARY_DIR}/bad_inputs ${area})
    set_tests_properties(bad_inputs.${area} PROPERTIES LABELS "cli" TIMEOUT 900)
  endforeach()
endif()
