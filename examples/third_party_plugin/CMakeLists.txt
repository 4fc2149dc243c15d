# A reglab plugin built outside reglab's tree, against the installed package:
#   cmake -S . -B build -DCMAKE_PREFIX_PATH=<reglab install prefix> && cmake --build build
#   reglab --plugin-path build plugins random_subsample
cmake_minimum_required(VERSION 3.16)
project(reglab_random_subsample LANGUAGES C CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(MPI QUIET COMPONENTS C)  # Debian's VTK, pulled in by PCL, needs MPI::MPI_C
find_package(reglab REQUIRED)
set(REGLAB_PLUGIN_OUTPUT_DIR "${CMAKE_BINARY_DIR}/plugins")
reglab_add_plugin(random_subsample KIND filter SOURCES random_subsample.cpp)
