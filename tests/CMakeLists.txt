# doctest suites, one executable per tests/test_<module>*.cpp, registered with CTest.
# The shared doctest main lives in doctest_main.cpp.
add_library(crowdgail_doctest_main STATIC doctest_main.cpp)
target_link_libraries(crowdgail_doctest_main PUBLIC doctest::doctest)
add_subdirectory(fuzz)
file(GLOB TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
if(NOT CROWDGAIL_MPI)
  list(FILTER TEST_SOURCES EXCLUDE REGEX "test_mpi\\.cpp$")  # 1 vs N ranks needs mpirun
endif()
foreach(src ${TEST_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_compile_options(${name} PRIVATE ${CROWDGAIL_GLUE_OPT})  # root CMakeLists.txt
  target_link_libraries(${name} PRIVATE crowdgail_doctest_main crowdgail_learning crowdgail_render crowdgail_sim)
  target_compile_definitions(${name} PRIVATE
    CROWDGAIL_SCENES_DIR="${CROWDGAIL_SCENES_DIR}"
    CROWDGAIL_ASSETS_DIR="${CROWDGAIL_ASSETS_DIR}"
    CROWDGAIL_TESTS_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
  # Only the suites that run the built program (through cli_util.h) wait for it.
  file(READ ${src} _test_text)
  if(_test_text MATCHES "cli_util\\.h|CROWDGAIL_BIN")
    target_compile_definitions(${name} PRIVATE CROWDGAIL_BIN="$<TARGET_FILE:crowdgail>")
    add_dependencies(${name} crowdgail)
  endif()
  add_test(NAME ${name} COMMAND ${name} WORKING_DIRECTORY ${CMAKE_BINARY_DIR})
endforeach()
if(CROWDGAIL_MPI)
  target_compile_definitions(test_mpi PRIVATE CROWDGAIL_MPIEXEC="${MPIEXEC_EXECUTABLE}")
endif()
# A clean clone has no timing history, so CTest would start tests in file order: the longest
# (end-to-end reproduce and the kill harnesses) are given a high cost so that `ctest -j` starts
# them first and the short suites fill the other cores.
set_tests_properties(test_reproduce test_crash_safety PROPERTIES COST 1000)
# The reproduce pipeline is a library (tools/reproduce/); its suites also call it directly.
target_link_libraries(test_reproduce PRIVATE crowdgail_reproduce)
target_link_libraries(test_reproduce_sgan PRIVATE crowdgail_reproduce)

# The shipped ETH/UCY files are byte for byte the ones assets/eth_ucy/SOURCE.md describes.
add_test(NAME eth_ucy_checksums
         COMMAND ${CMAKE_COMMAND} -DDIR=${CROWDGAIL_ASSETS_DIR}/eth_ucy -P ${CMAKE_CURRENT_SOURCE_DIR}/check_sha256sums.cmake)

# The fuzz corpora and regression inputs, replayed through the fuzz targets' bodies.
target_link_libraries(test_fuzz_replay PRIVATE crowdgail_fuzz_targets)

# The Python module's pytest suite (tools/python/tests/, and docs/python.md's examples).
if(TARGET crowdgail_python)
  add_test(NAME python
           COMMAND ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_SOURCE_DIR}/tools/python/tests
           WORKING_DIRECTORY ${CMAKE_BINARY_DIR})
  set_tests_properties(python PROPERTIES ENVIRONMENT
    "PYTHONPATH=${CMAKE_BINARY_DIR}/python;PYTHONDONTWRITEBYTECODE=1;CROWDGAIL_BIN=${CMAKE_BINARY_DIR}/crowdgail;CROWDGAIL_ROOT=${CMAKE_SOURCE_DIR}")
endif()
