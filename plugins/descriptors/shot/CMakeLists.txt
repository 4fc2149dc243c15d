reglab_add_plugin(shot KIND descriptor SOURCES shot.cpp)
# Neither flag changes a value: sqrt without its errno path, and floating-point
# operations assumed not to trap (reglab never enables traps), so that the
# neighbour-angle loop (shot.cpp, angles) computes both sides of its selects and
# vectorises.
target_compile_options(reglab_descriptor_shot PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang>:-fno-math-errno -fno-trapping-math>)
