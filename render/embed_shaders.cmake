# Writes OUT, a C++ header holding every assets/shaders/*.{vert,frag} file of DIR as a
# string constant (batch.vert -> cg::render::shaders::batch_vert), so the program needs
# no shader file at run time. Run at build time by render/CMakeLists.txt whenever a
# shader changes. Usage: cmake -DDIR=assets/shaders -DOUT=shaders.h -P embed_shaders.cmake
cmake_minimum_required(VERSION 3.25)
file(GLOB files RELATIVE "${DIR}" "${DIR}/*.vert" "${DIR}/*.frag")
list(SORT files)
set(text "// Generated from assets/shaders/ by render/embed_shaders.cmake: edit the shader files, not this.\n")
string(APPEND text "#pragma once\n\nnamespace cg::render::shaders {\n")
foreach(name IN LISTS files)
  file(READ "${DIR}/${name}" source)
  if(source MATCHES "\\)glsl\"")
    message(FATAL_ERROR "${DIR}/${name}: contains ')glsl\"', which would end the raw string literal")
  endif()
  string(MAKE_C_IDENTIFIER "${name}" id)
  string(APPEND text "\n/// assets/shaders/${name}\ninline constexpr const char* ${id} = R\"glsl(${source})glsl\";\n")
endforeach()
string(APPEND text "\n}  // namespace cg::render::shaders\n")
# Rewrite only on change, so an unchanged shader set does not rebuild the renderer.
file(WRITE "${OUT}.tmp" "${text}")
file(COPY_FILE "${OUT}.tmp" "${OUT}" ONLY_IF_DIFFERENT)
file(REMOVE "${OUT}.tmp")
