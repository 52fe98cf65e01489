#version 330 core
// Glyph quads: the atlas texel is the glyph's coverage of the pixel.
in vec2 v_uv;
in vec4 v_col;
uniform sampler2D atlas;
out vec4 frag;
void main() {
  frag = vec4(v_col.rgb, v_col.a * texture(atlas, v_uv).r);
}
