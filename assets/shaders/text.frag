#version 330 core
// Glyph quads: the atlas texel is the glyph's coverage of the pixel. Small shapes drawn by
// this program sample texel (0, 0), full coverage, and keep their distance field.
in vec2 v_uv;
in vec4 v_col;
in vec4 v_field;
uniform sampler2D atlas;
out vec4 frag;
void main() {
  float coverage = clamp(v_field.z - abs(length(v_field.xy) - v_field.w), 0.0, 1.0);
  frag = vec4(v_col.rgb, v_col.a * texture(atlas, v_uv).r * coverage);
}
