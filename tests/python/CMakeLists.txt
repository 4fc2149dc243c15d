# The Python module's tests (pytest, Debian python3-pytest): one ctest per file,
# run with the interpreter the module was built for and the build tree's package
# on PYTHONPATH. They compare with the CLI, so they need it and the plugins built.
if(NOT TARGET reglab_python)
  return()
endif()
file(GLOB python_tests RELATIVE "${CMAKE_CURRENT_SOURCE_DIR}" "${CMAKE_CURRENT_SOURCE_DIR}/test_*.py")
foreach(file ${python_tests})
  get_filename_component(name "${file}" NAME_WE)
  add_test(NAME python.${name}
           COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider -rs
                   "${CMAKE_CURRENT_SOURCE_DIR}/${file}")
  set_tests_properties(python.${name} PROPERTIES
    LABELS "python"
    TIMEOUT 900
    ENVIRONMENT "PYTHONPATH=${CMAKE_BINARY_DIR}/python;REGLAB_CLI=$<TARGET_FILE:reglab_cli>;REGLAB_SOURCE_DIR=${PROJECT_SOURCE_DIR};REGLAB_PLUGIN_PATH=")
endforeach()
