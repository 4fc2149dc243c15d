# The `reglab` Python module: a package folder reglab/ holding the pybind11
# extension _reglab (the C++ engines, numpy in and out) and a thin pure-Python
# layer (__init__.py: pandas and Open3D conversions, the error classes; type
# stubs). The build tree's copy is ${CMAKE_BINARY_DIR}/python/reglab, so
#   PYTHONPATH=build/python /usr/bin/python3 -c 'import reglab'
# imports it; `cmake --install` puts it where Debian's python3 looks.
set(REGLAB_PYTHON_PACKAGE_DIR "${CMAKE_BINARY_DIR}/python/reglab")

pybind11_add_module(reglab_python MODULE
  src/module.cpp
  src/convert.cpp
  src/cloud_bindings.cpp
  src/pipeline_bindings.cpp
  src/sequence_bindings.cpp
  src/study_bindings.cpp
)
set_target_properties(reglab_python PROPERTIES
  OUTPUT_NAME _reglab
  LIBRARY_OUTPUT_DIRECTORY "${REGLAB_PYTHON_PACKAGE_DIR}"
  # pybind11's default; said here because the module's symbols must not clash
  # with a plugin's or another extension's
  CXX_VISIBILITY_PRESET hidden)
target_link_libraries(reglab_python PRIVATE reglab nlohmann_json::nlohmann_json)
target_compile_definitions(reglab_python PRIVATE REGLAB_VERSION="${PROJECT_VERSION}")
reglab_target_warnings(reglab_python)
# the plugins are part of what the module needs at run time (it finds them in
# <libdir>/reglab/plugins beside libreglab, like the CLI)
get_property(reglab_python_plugins GLOBAL PROPERTY REGLAB_PLUGIN_TARGETS)
add_dependencies(reglab_python ${reglab_python_plugins})

# the pure-Python part, copied beside the extension (re-copied when it changes)
set(REGLAB_PYTHON_FILES __init__.py __init__.pyi _errors.py py.typed)
foreach(f ${REGLAB_PYTHON_FILES})
  configure_file(reglab/${f} "${REGLAB_PYTHON_PACKAGE_DIR}/${f}" COPYONLY)
endforeach()

# Install: Debian's python3 searches /usr/lib/python3/dist-packages (packages of
# the system, the .deb) and /usr/local/lib/python3.X/dist-packages (a local
# install). The folder is chosen when installing, from the prefix installed to,
# so `cmake --install build --prefix /usr/local` and the package (cpack, /usr)
# both land where the interpreter looks. -DREGLAB_PYTHON_INSTALL_DIR=lib/...
# (relative to the prefix) picks one for any prefix.
set(REGLAB_PYTHON_INSTALL_DIR "" CACHE STRING
    "where `cmake --install` puts the reglab package, relative to the prefix (empty: Debian's layout for the prefix)")
set(py_minor "python${Python3_VERSION_MAJOR}.${Python3_VERSION_MINOR}")
if(REGLAB_PYTHON_INSTALL_DIR)
  set(py_dest "${REGLAB_PYTHON_INSTALL_DIR}/reglab")
  set(py_layout "${REGLAB_PYTHON_INSTALL_DIR}")
else()
  install(CODE "
    if(CMAKE_INSTALL_PREFIX MATCHES \"(^|/)usr/?$\")
      set(REGLAB_PY_DEST \"lib/python3/dist-packages/reglab\")
    else()
      set(REGLAB_PY_DEST \"lib/${py_minor}/dist-packages/reglab\")
    endif()")
  # evaluated by the install script, after the code above
  set(py_dest "\${REGLAB_PY_DEST}")
  set(py_layout "lib/python3/dist-packages")  # for the depth below: both layouts have 3 levels
endif()
# the installed module finds libreglab in <prefix>/<libdir>, the same number of
# levels up from either layout
file(RELATIVE_PATH py_to_lib "/prefix/${py_layout}/reglab" "/prefix/${CMAKE_INSTALL_LIBDIR}")
set_target_properties(reglab_python PROPERTIES INSTALL_RPATH "$ORIGIN/${py_to_lib}")
install(TARGETS reglab_python LIBRARY DESTINATION "${py_dest}")
foreach(f ${REGLAB_PYTHON_FILES})
  install(FILES "${REGLAB_PYTHON_PACKAGE_DIR}/${f}" DESTINATION "${py_dest}")
endforeach()
