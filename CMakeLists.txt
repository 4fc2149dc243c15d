cmake_minimum_required(VERSION 3.16)
project(reglab VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(REGLAB_WERROR "Treat warnings as errors on reglab's own targets" ON)
set(REGLAB_WITH_FREENECT2 auto CACHE STRING "Build the kinect2 live mode: auto, ON or OFF")
option(REGLAB_BUILD_TESTS "Build the tests" ON)
# The core, engine, CLI, plugin-kit and kinect2 sources are compiled in batches of
# REGLAB_UNITY_BATCH files (CMake's unity build): their ~70 files parse the same
# PCL, Eigen and yaml-cpp headers, and batching them cut the CPU time of building
# the CLI and every plugin from 947 s to 762 s (2026-12-18, 2 cores, empty ccache),
# part of what brought a fresh machine's scripts/demo under 8 minutes. Turn it off
# for quicker rebuilds of one edited file.
option(REGLAB_UNITY_BUILD "Compile the core, engines, CLI and plugin kit in batches (shorter first build)" ON)
set(REGLAB_UNITY_BATCH 8 CACHE STRING "Files per batch of the unity build")

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
endif()

include(GNUInstallDirs)
set(REGLAB_PLUGIN_INSTALL_DIR "${CMAKE_INSTALL_LIBDIR}/reglab/plugins")
set(REGLAB_PLUGIN_OUTPUT_DIR "${CMAKE_BINARY_DIR}/${CMAKE_INSTALL_LIBDIR}/reglab/plugins")
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY "${CMAKE_BINARY_DIR}/${CMAKE_INSTALL_LIBDIR}")
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY "${CMAKE_BINARY_DIR}/bin")
# Installed binaries find libreglab next to them.
set(CMAKE_INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")
set(CMAKE_BUILD_RPATH_USE_ORIGIN ON)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
# Debian's VTK (pulled in by PCL's config) links MPI::MPI_C; declare it first.
find_package(MPI QUIET COMPONENTS C)  # needs the C language
find_package(PCL 1.10 REQUIRED COMPONENTS common io kdtree search features filters keypoints registration sample_consensus)
find_package(yaml-cpp REQUIRED)
find_package(spdlog REQUIRED)
find_package(Boost 1.70 REQUIRED COMPONENTS filesystem)
find_package(OpenMP REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)

include(cmake/reglab_add_plugin.cmake)

function(reglab_unity_build target)
  if(REGLAB_UNITY_BUILD)
    set_target_properties(${target} PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE ${REGLAB_UNITY_BATCH})
  endif()
endfunction()

# Every library and executable records only the shared libraries it uses. The
# core reads and writes clouds itself (core/src/io), so libpcl_io, and the VTK and
# OpenNI libraries it brings, are not loaded by reglab or its plugins: about a
# tenth of a second of every command's start-up (bench/startup.py). Tests that
# compare with PCL's readers still get it.
add_link_options("LINKER:--as-needed")

# PCL through one interface target whose headers are SYSTEM (no warnings from them).
add_library(reglab_pcl INTERFACE)
target_include_directories(reglab_pcl SYSTEM INTERFACE ${PCL_INCLUDE_DIRS})
target_link_libraries(reglab_pcl INTERFACE ${PCL_LIBRARIES})
target_compile_definitions(reglab_pcl INTERFACE ${PCL_DEFINITIONS})

add_subdirectory(core)
add_subdirectory(plugins)
add_subdirectory(cli)
add_subdirectory(bench)
# The Python module (python/, `import reglab`): on by default when pybind11 and
# Python's headers are found. The interpreter is Debian's /usr/bin/python3 (its
# numpy and Open3D), not whichever python3 comes first on PATH (a pyenv shim):
# pass -DPython3_EXECUTABLE=... for another one.
if(EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "the Python interpreter the module is built for")
endif()
find_package(Python3 3.7 QUIET COMPONENTS Interpreter Development.Module)
if(Python3_FOUND)
  find_package(pybind11 2.6 CONFIG QUIET)
endif()
if(Python3_FOUND AND pybind11_FOUND)
  set(reglab_python_default ON)
else()
  set(reglab_python_default OFF)
endif()
option(REGLAB_BUILD_PYTHON "Build the Python module (needs pybind11-dev, python3-dev)" ${reglab_python_default})
if(REGLAB_BUILD_PYTHON)
  if(NOT Python3_FOUND OR NOT pybind11_FOUND)
    message(FATAL_ERROR "REGLAB_BUILD_PYTHON is ON, but pybind11 or Python's headers are missing: "
                        "apt-get install pybind11-dev python3-dev (scripts/setup), or -DREGLAB_BUILD_PYTHON=OFF")
  endif()
  add_subdirectory(python)
endif()
if(REGLAB_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

include(CMakePackageConfigHelpers)
# the plugin ABI number, for find_package(reglab) users (REGLAB_PLUGIN_ABI)
file(STRINGS core/include/reglab/plugin.hpp abi_line REGEX "^constexpr int kAbiVersion = [0-9]+;")
string(REGEX MATCH "[0-9]+" REGLAB_PLUGIN_ABI "${abi_line}")
configure_package_config_file(cmake/reglabConfig.cmake.in "${CMAKE_BINARY_DIR}/reglabConfig.cmake"
  INSTALL_DESTINATION "${CMAKE_INSTALL_LIBDIR}/cmake/reglab")
write_basic_package_version_file("${CMAKE_BINARY_DIR}/reglabConfigVersion.cmake" COMPATIBILITY SameMinorVersion)
install(FILES "${CMAKE_BINARY_DIR}/reglabConfig.cmake" "${CMAKE_BINARY_DIR}/reglabConfigVersion.cmake"
              cmake/reglab_add_plugin.cmake
        DESTINATION "${CMAKE_INSTALL_LIBDIR}/cmake/reglab")
install(EXPORT reglabTargets NAMESPACE reglab:: DESTINATION "${CMAKE_INSTALL_LIBDIR}/cmake/reglab")
install(DIRECTORY pipelines/ DESTINATION "${CMAKE_INSTALL_DATADIR}/reglab/pipelines")
# The real data the shipped studies read (pipelines/studies/*.yaml name ../../data/...)
install(DIRECTORY data/ DESTINATION "${CMAKE_INSTALL_DATADIR}/reglab/data")

# scripts/package: a Debian package of everything installed above, under /usr.
# Installing (and so packaging) needs only what is installed, not the tests:
# scripts/package builds the CLI and the plugins, then cpack.
set(CMAKE_SKIP_INSTALL_ALL_DEPENDENCY ON)
set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME reglab)
set(CPACK_PACKAGE_VENDOR "reglab")
set(CPACK_PACKAGE_CONTACT "reglab maintainers <reglab@localhost>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "coarse-to-dense registration of RGB-D point clouds, with plugins and studies")
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION science)
# the shared libraries' packages, from dpkg-shlibdeps; gnuplot draws the figures
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(CPACK_DEBIAN_PACKAGE_DEPENDS "gnuplot-nox")
# libreglab.so itself is in the package: dpkg-shlibdeps finds it in the build tree
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS_PRIVATE_DIRS "${CMAKE_BINARY_DIR}/${CMAKE_INSTALL_LIBDIR}")
# what find_package(reglab) and a third-party plugin build against (reglabConfig.cmake)
set(CPACK_DEBIAN_PACKAGE_RECOMMENDS
    "cmake, g++, libpcl-dev, libeigen3-dev, libyaml-cpp-dev, libspdlog-dev, libboost-filesystem-dev")
if(REGLAB_BUILD_PYTHON)
  # `import reglab` (/usr/lib/python3/dist-packages/reglab) needs numpy; pandas for load_results' DataFrame
  string(APPEND CPACK_DEBIAN_PACKAGE_RECOMMENDS ", python3-numpy, python3-pandas")
endif()
include(CPack)
