# Benchmarks: speed is measured here, never in tests. Shell benchmarks
# (pair.sh, matrix.sh) time the reglab command as a whole.
find_package(benchmark QUIET)
if(benchmark_FOUND)
  # one 512x424 frame of the kinect2 simulator
  add_executable(reglab_bench_simulate simulate_bench.cpp)
  target_link_libraries(reglab_bench_simulate PRIVATE reglab benchmark::benchmark)
  target_compile_definitions(reglab_bench_simulate PRIVATE REGLAB_BENCH_PLUGIN_DIR="${REGLAB_PLUGIN_OUTPUT_DIR}")
  add_dependencies(reglab_bench_simulate reglab_source_kinect2)
  reglab_target_warnings(reglab_bench_simulate)
endif()

if(benchmark_FOUND)
  # ICP time per iteration, point-to-point vs point-to-plane, on a real capture pair
  add_executable(reglab_bench_icp icp_bench.cpp)
  target_link_libraries(reglab_bench_icp PRIVATE reglab benchmark::benchmark)
  target_compile_definitions(reglab_bench_icp PRIVATE REGLAB_BENCH_PLUGIN_DIR="${REGLAB_PLUGIN_OUTPUT_DIR}"
                                                      REGLAB_BENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_dependencies(reglab_bench_icp reglab_refiner_icp_point_to_point reglab_refiner_icp_point_to_plane
                   reglab_filter_voxel_grid reglab_filter_normals)
  reglab_target_warnings(reglab_bench_icp)
endif()

if(benchmark_FOUND)
  # ISS3D per-point PCL queries (the previous plugin, kept in tests/determinism) vs batched
  add_executable(reglab_bench_iss3d iss3d_bench.cpp)
  target_link_libraries(reglab_bench_iss3d PRIVATE reglab benchmark::benchmark)
  target_include_directories(reglab_bench_iss3d PRIVATE ${PROJECT_SOURCE_DIR}/tests/determinism)
  target_compile_definitions(reglab_bench_iss3d PRIVATE REGLAB_BENCH_PLUGIN_DIR="${REGLAB_PLUGIN_OUTPUT_DIR}")
  add_dependencies(reglab_bench_iss3d reglab_source_kinect2 reglab_detector_iss3d reglab_filter_voxel_grid
                   reglab_filter_normals)
  reglab_target_warnings(reglab_bench_iss3d)
endif()

# Each stage of the shipped pipelines against its floor, on real pairs (issue 20).
# No Google Benchmark: one table, every number from bench/stage_floor.hpp.
# With the CLI's huge-page start (cli/huge_pages.cpp): the stages run on the heap
# `reglab run` gives them.
add_executable(reglab_bench_stage_floor stage_floor.cpp ${PROJECT_SOURCE_DIR}/cli/huge_pages.cpp)
target_link_libraries(reglab_bench_stage_floor PRIVATE reglab)
target_include_directories(reglab_bench_stage_floor PRIVATE ${PROJECT_SOURCE_DIR}/plugins/aligners/ransac
                                                             ${PROJECT_SOURCE_DIR}/cli)
target_compile_definitions(reglab_bench_stage_floor PRIVATE REGLAB_BENCH_PLUGIN_DIR="${REGLAB_PLUGIN_OUTPUT_DIR}"
                                                            REGLAB_BENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
reglab_target_warnings(reglab_bench_stage_floor)
# the plugins of the shipped pipelines and the simulated views' source
add_dependencies(reglab_bench_stage_floor reglab_filter_voxel_grid reglab_filter_normals reglab_detector_uniform
                 reglab_detector_iss3d reglab_descriptor_fpfh reglab_descriptor_shot reglab_aligner_ransac
                 reglab_refiner_icp_point_to_plane reglab_source_kinect2)

if(benchmark_FOUND)
  # load_cloud per shipped format: binary_compressed, binary, ASCII PCD (issue 20)
  add_executable(reglab_bench_load load_bench.cpp)
  target_link_libraries(reglab_bench_load PRIVATE reglab benchmark::benchmark)
  target_compile_definitions(reglab_bench_load PRIVATE REGLAB_BENCH_PLUGIN_DIR="${REGLAB_PLUGIN_OUTPUT_DIR}"
                                                       REGLAB_BENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_dependencies(reglab_bench_load reglab_source_kinect2)
  reglab_target_warnings(reglab_bench_load)
endif()
