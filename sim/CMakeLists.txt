# sim: the simulator core (scene, world, episode, trajectory, audit) at sim/, the experts in
# sim/experts/, the evaluation harness (metrics, baselines, ETH/UCY) in sim/eval/, and the utilities
# learning/ and render/ also use in sim/util/. Depends on no other crowdgail module.
file(GLOB_RECURSE SIM_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
list(FILTER SIM_SOURCES EXCLUDE REGEX "/box2d_(timer|solve|toi)\\.cpp$")
add_library(crowdgail_sim STATIC ${SIM_SOURCES})
# Box2D's profiling clock reads, made no-ops in every program that links sim (box2d_timer.cpp),
# its island solver skipped when no contact touches (box2d_solve.cpp) and its time-of-impact
# search without b2TimeOfImpact for circles that stay apart (box2d_toi.cpp): all replace
# libbox2d's own definitions by ELF interposition, so they must be in each executable. They are
# compiled once (an object library, position-independent for the Python module) and their
# objects added to every target that links sim.
add_library(crowdgail_box2d_overrides OBJECT box2d_timer.cpp box2d_solve.cpp box2d_toi.cpp)
set_target_properties(crowdgail_box2d_overrides PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_include_directories(crowdgail_box2d_overrides PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(crowdgail_box2d_overrides PRIVATE box2d::box2d)
target_sources(crowdgail_sim INTERFACE $<TARGET_OBJECTS:crowdgail_box2d_overrides>)
target_include_directories(crowdgail_sim PUBLIC ${CMAKE_SOURCE_DIR})
# Box2D, FCL and toml++ stay behind sim's headers (pimpl); JSON is part of its API (reports).
target_link_libraries(crowdgail_sim PRIVATE box2d::box2d fcl tomlplusplus::tomlplusplus PUBLIC nlohmann_json::nlohmann_json)
# MPI stays behind sim/util/ranks.h: only ranks.cpp sees it.
if(CROWDGAIL_MPI)
  set_source_files_properties(util/ranks.cpp PROPERTIES COMPILE_DEFINITIONS CROWDGAIL_MPI=1)
  target_link_libraries(crowdgail_sim PRIVATE MPI::MPI_CXX)
endif()
