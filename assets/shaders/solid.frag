#version 330 core
// Shapes: the colour (its alpha carries the anti-aliasing ramp). A shader of its own
// because llvmpipe runs both sides of a per-fragment branch: one shader choosing between
// colour and atlas sampled the atlas for every fragment of every shape (~40% of the
// frame's shading time).
in vec2 v_uv;
in vec4 v_col;
out vec4 frag;
void main() {
  frag = v_col;
}
