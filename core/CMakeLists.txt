# pipelines/default.yaml, built in (reglab::default_pipeline_yaml)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS "${PROJECT_SOURCE_DIR}/pipelines/default.yaml")
file(READ "${PROJECT_SOURCE_DIR}/pipelines/default.yaml" REGLAB_DEFAULT_PIPELINE_YAML)
configure_file(src/default_pipeline.cpp.in "${CMAKE_CURRENT_BINARY_DIR}/default_pipeline.cpp" @ONLY)

# Two libraries, split at the plugin ABI line:
# - reglab_core (reglab::core): what a plugin needs and nothing more: the types,
#   interfaces, parameters, registry and ABI key, the plugin contract, cloud I/O,
#   threads, nearest neighbours, matching, metrics. Its dependencies are the ones
#   its headers need (Eigen, PCL, yaml-cpp, spdlog, Boost.DLL, OpenMP).
# - reglab (reglab::reglab): the engines on top: pipeline, data, the sequence
#   engine (Ceres, libpng) and the study engine (SQLite), private dependencies a
#   plugin never links.
add_library(reglab_core SHARED
  src/cloud.cpp
  src/cpu.cpp
  src/contract.cpp
  src/errors.cpp
  src/interfaces.cpp
  src/io/cloud_io.cpp
  src/io/fields.cpp
  src/io/input_output.cpp
  src/io/lzf.cpp
  src/io/output_dir.cpp
  src/io/pcd.cpp
  src/io/ply.cpp
  src/io/trajectory_io.cpp
  src/io/transform_io.cpp
  src/matching.cpp
  src/metrics.cpp
  src/nearest.cpp
  src/params.cpp
  src/registry.cpp
  src/synthetic.cpp
  src/threads.cpp
  src/yaml_util.cpp
)
add_library(reglab::core ALIAS reglab_core)
set_target_properties(reglab_core PROPERTIES EXPORT_NAME core VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR})
target_include_directories(reglab_core PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
# Test-only code (the synthetic scene the contract's small-scene check and the
# tests use) is not part of the installed API: its header is in core/testing/.
target_include_directories(reglab_core PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/testing/include)
# PCL's headers are part of the ABI (Cloud); consumers get them as SYSTEM includes.
target_include_directories(reglab_core SYSTEM PUBLIC ${PCL_INCLUDE_DIRS})
target_link_libraries(reglab_core PUBLIC Eigen3::Eigen ${PCL_LIBRARIES} yaml-cpp spdlog::spdlog Boost::filesystem
                                         OpenMP::OpenMP_CXX ${CMAKE_DL_LIBS})
# Eigen must not start threads of its own: reglab splits one thread budget among
# its work (threads.hpp), and a large product (knn_match's distance blocks) run
# inside a one-thread OpenMP region would open a nested team of all cores, giving
# 8x the time on 2 loaded cores and other bits than the same product run
# sequentially (tests/unit/test_matching.cpp). PUBLIC: plugins and the kit's users
# get it too.
target_compile_definitions(reglab_core PUBLIC EIGEN_DONT_PARALLELIZE)
# every symbol the core uses is its own or a dependency's: it never reaches into the
# engines (not checkable in a sanitized build: clang leaves the sanitizer runtime's
# symbols in shared libraries to the executable)
if(NOT CMAKE_CXX_FLAGS MATCHES "-fsanitize")
  target_link_options(reglab_core PRIVATE -Wl,--no-undefined)
endif()

# a study kind is one file under src/study/kinds/ (it registers itself)
file(GLOB reglab_study_kinds CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/src/study/kinds/*.cpp")
add_library(reglab SHARED
  "${CMAKE_CURRENT_BINARY_DIR}/default_pipeline.cpp"
  src/data.cpp
  src/free_space.cpp
  src/pipeline.cpp
  src/sequence/caption.cpp
  src/sequence/feed.cpp
  src/sequence/keyframes.cpp
  src/sequence/loop_closure.cpp
  src/sequence/motion_prior.cpp
  src/sequence/odometry.cpp
  src/sequence/outputs.cpp
  src/sequence/pipelines.cpp
  src/sequence/pose_graph.cpp
  src/sequence/sequence.cpp
  src/sequence/trajectory_metrics.cpp
  src/sequence/up_axis.cpp
  src/sequence/voxel_model.cpp
  src/study/spec.cpp
  src/study/frames.cpp
  src/study/kinds.cpp
  ${reglab_study_kinds}
  src/study/store.cpp
  src/study/runner.cpp
  src/study/report.cpp
)
add_library(reglab::reglab ALIAS reglab)
target_link_libraries(reglab PUBLIC reglab_core)
foreach(t reglab_core reglab)
  target_compile_definitions(${t} PRIVATE
    REGLAB_INSTALL_PLUGIN_DIR="${CMAKE_INSTALL_PREFIX}/${REGLAB_PLUGIN_INSTALL_DIR}"
    REGLAB_VERSION="${PROJECT_VERSION}")
endforeach()
# the study engine's results store and its JSON messages (private: not part of the ABI)
find_package(SQLite3 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
target_link_libraries(reglab PRIVATE SQLite::SQLite3 nlohmann_json::nlohmann_json)
execute_process(COMMAND git rev-parse --short HEAD WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
                OUTPUT_VARIABLE REGLAB_GIT_REVISION OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
set_source_files_properties(src/study/runner.cpp PROPERTIES COMPILE_DEFINITIONS "REGLAB_GIT_REVISION=\"${REGLAB_GIT_REVISION}\"")
set_target_properties(reglab PROPERTIES VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR})
# the sequence module: Ceres for the pose graph, libpng for the model picture
find_package(Ceres REQUIRED)
find_package(PNG REQUIRED)
target_link_libraries(reglab PRIVATE Ceres::ceres PNG::PNG nlohmann_json::nlohmann_json)
reglab_target_warnings(reglab_core)
reglab_target_warnings(reglab)
reglab_unity_build(reglab_core)
reglab_unity_build(reglab)
install(TARGETS reglab_core reglab EXPORT reglabTargets LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/reglab DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
