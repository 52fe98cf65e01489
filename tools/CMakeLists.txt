# tools: the reproduce library (tools/reproduce/) and the crowdgail command-line program on
# top of it. Uses learning, render and sim.
file(GLOB REPRODUCE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/reproduce/*.cpp)
add_library(crowdgail_reproduce STATIC ${REPRODUCE_SOURCES})
target_include_directories(crowdgail_reproduce PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(crowdgail_reproduce PUBLIC crowdgail_learning crowdgail_render crowdgail_sim)

file(GLOB CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/crowdgail/*.cpp)
add_executable(crowdgail ${CLI_SOURCES})
target_include_directories(crowdgail PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(crowdgail PRIVATE crowdgail_reproduce crowdgail_learning crowdgail_render crowdgail_sim CLI11::CLI11)
set_target_properties(crowdgail PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
# The command files and the pipeline are flag parsing and I/O around the libraries, where the
# work is: they compile at CROWDGAIL_GLUE_OPT (root CMakeLists.txt).
target_compile_options(crowdgail_reproduce PRIVATE ${CROWDGAIL_GLUE_OPT})
target_compile_options(crowdgail PRIVATE ${CROWDGAIL_GLUE_OPT})
# They share most of what they include (CLI11, nlohmann/json, Eigen, the libraries' headers), which
# is most of their compile time: CMake's unity build compiles them in batches of 8 files, each
# batch parsing those headers once.
set_target_properties(crowdgail crowdgail_reproduce PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 8)

# The Python module crowdgail (tools/python/, docs/python.md), into build/python/.
if(CROWDGAIL_PYTHON)
  add_subdirectory(python)
endif()
