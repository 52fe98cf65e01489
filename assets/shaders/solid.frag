#version 330 core
// Shapes: the colour, its alpha times the coverage of the distance field (1 for shapes whose
// vertex colours carry their anti-aliasing ramp). A shader of its own because llvmpipe runs
// both sides of a per-fragment branch: one shader choosing between colour and atlas sampled
// the atlas for every fragment of every shape (~40% of the frame's shading time).
in vec2 v_uv;
in vec4 v_col;
in vec4 v_field;
out vec4 frag;
void main() {
  float coverage = clamp(v_field.z - abs(length(v_field.xy) - v_field.w), 0.0, 1.0);
  frag = vec4(v_col.rgb, v_col.a * coverage);
}
