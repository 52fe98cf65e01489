# Fuzz targets (docs/reliability.md). Their bodies are a library every build has: the suite's
# test_fuzz_replay runs the corpora and the regression inputs through them (under ASan/UBSan in
# the sanitizer build). With CROWDGAIL_FUZZ (clang) each target is also a libFuzzer program,
# build/fuzz/fuzz_NAME, that tools/fuzz runs.
add_library(crowdgail_fuzz_targets STATIC targets.cpp)
target_include_directories(crowdgail_fuzz_targets PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(crowdgail_fuzz_targets PUBLIC crowdgail_reproduce crowdgail_learning crowdgail_render crowdgail_sim)
if(CROWDGAIL_FUZZ)
  # The names of targets.cpp's targets() (each has tests/fuzz/corpus/NAME/).
  foreach(t scene config trajectory eth_ucy checkpoint chart plan done)
    add_executable(fuzz_${t} fuzz_main.cpp)
    target_compile_definitions(fuzz_${t} PRIVATE CROWDGAIL_FUZZ_TARGET="${t}")
    target_link_libraries(fuzz_${t} PRIVATE crowdgail_fuzz_targets)
    target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
    set_target_properties(fuzz_${t} PROPERTIES OUTPUT_NAME ${t} RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)
  endforeach()
endif()
