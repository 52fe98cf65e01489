# Benchmarks are programs printing one JSON object per measurement (never timed tests).
# Each bench/<name>.cpp becomes build/bench/<name>.
file(GLOB BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
foreach(src ${BENCH_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(bench_${name} ${src})
  set_target_properties(bench_${name} PROPERTIES OUTPUT_NAME ${name} RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)
  target_link_libraries(bench_${name} PRIVATE crowdgail_learning crowdgail_render crowdgail_sim)
  target_compile_definitions(bench_${name} PRIVATE CROWDGAIL_SCENES_DIR="${CROWDGAIL_SCENES_DIR}")
endforeach()
# bench/sim's cli_process_500 runs the command-line program as a user does.
target_compile_definitions(bench_sim PRIVATE CROWDGAIL_BIN="$<TARGET_FILE:crowdgail>")
add_dependencies(bench_sim crowdgail)
