#version 330 core
// Every batch (shapes and glyph quads): pixel position -> clip space, colour, atlas
// coordinates and distance field passed through (render/canvas.cpp draws with it).
layout(location = 0) in vec2 pos;
layout(location = 1) in vec2 uv;
layout(location = 2) in vec4 col;
layout(location = 3) in vec4 field;  // s.x, s.y, reach, mid (canvas.cpp's Vertex)
uniform vec2 size;
out vec2 v_uv;
out vec4 v_col;
out vec4 v_field;
void main() {
  // Pixel y grows downwards and maps to framebuffer row y, so glReadPixels returns rows top-down.
  gl_Position = vec4(2.0 * pos.x / size.x - 1.0, 2.0 * pos.y / size.y - 1.0, 0.0, 1.0);
  v_uv = uv;
  v_col = col;
  v_field = field;
}
