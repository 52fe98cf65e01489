# render: OSMesa off-screen drawing, PNG (libpng), text (FreeType), video (FFmpeg). Uses sim only.
file(GLOB_RECURSE RENDER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(crowdgail_render STATIC ${RENDER_SOURCES})
target_include_directories(crowdgail_render PUBLIC ${CMAKE_SOURCE_DIR})
target_compile_definitions(crowdgail_render PRIVATE GL_GLEXT_PROTOTYPES)
target_link_libraries(crowdgail_render PUBLIC crowdgail_sim PRIVATE PkgConfig::OSMESA PkgConfig::PNG PkgConfig::FREETYPE PkgConfig::AV)
