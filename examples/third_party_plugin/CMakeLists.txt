# Two reglab plugins built outside reglab's tree, against the installed package:
#   cmake -S . -B build -DCMAKE_PREFIX_PATH=<reglab install prefix> && cmake --build build
#   ctest --test-dir build          # `reglab check-plugin` on each (the plugin contract)
#   reglab --plugin-path build/plugins plugins curvature_peaks
cmake_minimum_required(VERSION 3.16)
project(reglab_example_plugins LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(reglab REQUIRED)
enable_testing()
set(REGLAB_PLUGIN_OUTPUT_DIR "${CMAKE_BINARY_DIR}/plugins")
# a filter on the public headers alone
reglab_add_plugin(random_subsample KIND filter SOURCES random_subsample.cpp)
reglab_add_plugin_test(random_subsample KIND filter)
# a detector on the plugin kit (reglab::plugin_support, linked by reglab_add_plugin)
reglab_add_plugin(curvature_peaks KIND detector SOURCES curvature_peaks.cpp)
reglab_add_plugin_test(curvature_peaks KIND detector)
