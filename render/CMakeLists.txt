# render: OSMesa off-screen drawing, PNG (libpng), text (FreeType), video (FFmpeg). Uses sim only.
# The GLSL shaders live in assets/shaders/ and are compiled in: render/shaders.h is generated
# from them at build time (render/embed_shaders.cmake), so nothing is read at run time.
file(GLOB SHADER_FILES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/assets/shaders/*.vert ${CMAKE_SOURCE_DIR}/assets/shaders/*.frag)
set(SHADERS_HEADER ${CMAKE_CURRENT_BINARY_DIR}/generated/render/shaders.h)
add_custom_command(
  OUTPUT ${SHADERS_HEADER}
  COMMAND ${CMAKE_COMMAND} -DDIR=${CMAKE_SOURCE_DIR}/assets/shaders -DOUT=${SHADERS_HEADER}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_shaders.cmake
  DEPENDS ${SHADER_FILES} ${CMAKE_CURRENT_SOURCE_DIR}/embed_shaders.cmake
  COMMENT "Embedding assets/shaders/ in render/shaders.h"
  VERBATIM)

file(GLOB_RECURSE RENDER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(crowdgail_render STATIC ${RENDER_SOURCES} ${SHADERS_HEADER})
target_include_directories(crowdgail_render PUBLIC ${CMAKE_SOURCE_DIR} PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_compile_definitions(crowdgail_render PRIVATE GL_GLEXT_PROTOTYPES)
target_link_libraries(crowdgail_render PUBLIC crowdgail_sim PRIVATE PkgConfig::OSMESA PkgConfig::PNG PkgConfig::ISAL PkgConfig::FREETYPE PkgConfig::AV)
