# tools: the reproduce library (tools/reproduce/) and the crowdgail command-line program on
# top of it. Uses learning, render and sim.
file(GLOB REPRODUCE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/reproduce/*.cpp)
add_library(crowdgail_reproduce STATIC ${REPRODUCE_SOURCES})
target_include_directories(crowdgail_reproduce PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(crowdgail_reproduce PUBLIC crowdgail_learning crowdgail_render crowdgail_sim)

# The command-line program is two executables built from one set of command files. Loading
# render/'s libraries (FFmpeg and OSMesa with LLVM: ~140 shared objects) costs a process ~45 ms
# before main(), longer than a 500-episode expert job runs (docs/simulation.md, "Process start").
# So `crowdgail` holds every command but those that draw, and hands any other command line
# (render, reproduce, a bare --help) to `crowdgail-draw` beside it, which holds every command
# (tools/crowdgail/main.cpp).
file(GLOB CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/crowdgail/*.cpp)
set(CLI_DRAWING_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/crowdgail/cmd_render.cpp
                        ${CMAKE_CURRENT_SOURCE_DIR}/crowdgail/cmd_reproduce.cpp)
list(REMOVE_ITEM CLI_SOURCES ${CLI_DRAWING_SOURCES} ${CMAKE_CURRENT_SOURCE_DIR}/crowdgail/main.cpp)
add_library(crowdgail_commands OBJECT ${CLI_SOURCES})
target_include_directories(crowdgail_commands PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(crowdgail_commands PUBLIC crowdgail_learning crowdgail_sim CLI11::CLI11)

add_executable(crowdgail-draw crowdgail/main.cpp ${CLI_DRAWING_SOURCES})
target_link_libraries(crowdgail-draw PRIVATE crowdgail_commands crowdgail_reproduce crowdgail_render)
add_executable(crowdgail crowdgail/main.cpp)
target_link_libraries(crowdgail PRIVATE crowdgail_commands)
target_compile_definitions(crowdgail PRIVATE CROWDGAIL_DRAW_PROGRAM="crowdgail-draw")
add_dependencies(crowdgail crowdgail-draw)  # building crowdgail gives every command
set_target_properties(crowdgail crowdgail-draw PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
# The command files and the pipeline are flag parsing and I/O around the libraries, where the
# work is: they compile at CROWDGAIL_GLUE_OPT (root CMakeLists.txt).
foreach(t crowdgail_reproduce crowdgail_commands crowdgail crowdgail-draw)
  target_compile_options(${t} PRIVATE ${CROWDGAIL_GLUE_OPT})
endforeach()
# They share most of what they include (CLI11, nlohmann/json, Eigen, the libraries' headers), which
# is most of their compile time: CMake's unity build compiles them in batches of 8 files, each
# batch parsing those headers once.
set_target_properties(crowdgail_commands crowdgail-draw crowdgail_reproduce PROPERTIES UNITY_BUILD ON
                      UNITY_BUILD_BATCH_SIZE 8)

# The Python module crowdgail (tools/python/, docs/python.md), into build/python/.
if(CROWDGAIL_PYTHON)
  add_subdirectory(python)
endif()
