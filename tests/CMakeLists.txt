# doctest suites, one executable per tests/test_<module>*.cpp, registered with CTest.
# The shared doctest main lives in doctest_main.cpp.
add_library(crowdgail_doctest_main STATIC doctest_main.cpp)
target_link_libraries(crowdgail_doctest_main PUBLIC doctest::doctest)
add_subdirectory(fuzz)
file(GLOB TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
foreach(src ${TEST_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE crowdgail_doctest_main crowdgail_learning crowdgail_render crowdgail_sim)
  target_compile_definitions(${name} PRIVATE
    CROWDGAIL_SCENES_DIR="${CROWDGAIL_SCENES_DIR}"
    CROWDGAIL_SHARED_DIR="${CROWDGAIL_SHARED_DIR}"
    CROWDGAIL_TESTS_DIR="${CMAKE_CURRENT_SOURCE_DIR}"
    CROWDGAIL_BIN="$<TARGET_FILE:crowdgail>")
  add_dependencies(${name} crowdgail)
  add_test(NAME ${name} COMMAND ${name} WORKING_DIRECTORY ${CMAKE_BINARY_DIR})
endforeach()
# The fuzz corpora and regression inputs, replayed through the fuzz targets' bodies.
target_link_libraries(test_fuzz_replay PRIVATE crowdgail_fuzz_targets)
