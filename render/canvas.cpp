#include "render/canvas.h"

#include "render/shaders.h"  // generated from assets/shaders/ (render/CMakeLists.txt)

#include "sim/util/memory.h"

#include <GL/gl.h>
#include <GL/glext.h>
#include <GL/osmesa.h>
#include <ft2build.h>
#include FT_FREETYPE_H

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

namespace cg::render {
namespace {

constexpr const char* kFontPath = "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf";
constexpr int kAtlasSize = 1024;        // pixels, square single-channel glyph atlas
constexpr double kFringe = 1.0;         // pixels: width of the anti-aliasing ramp on every edge
// Shape runs up to this area (pixels, the sum of their triangles') that follow a glyph run are
// drawn by the text program (Impl::textured_runs).
constexpr double kSampledShapeArea = 4096;

// One vertex of the batch: pixel position, atlas coordinates (u < 0: solid colour; they clamp
// to atlas texel (0, 0), which holds full coverage), colour.
struct Vertex {
  float x, y;
  float u, v;
  std::uint8_t r, g, b, a;
  // Coverage (assets/shaders/batch.vert): clamp(reach - |length(s) - mid|, 0, 1), with s the
  // pixel offset from a disc's centre or the signed distance across a stroke (s.y = 0),
  // interpolated over the triangle; plain shapes have s = 0, reach = 1, mid = 0 (coverage 1).
  float sx, sy, reach, mid;
};
static_assert(sizeof(Vertex) == 36);

GLuint compile(GLenum type, const char* src) {
  GLuint s = glCreateShader(type);
  glShaderSource(s, 1, &src, nullptr);
  glCompileShader(s);
  GLint ok = 0;
  glGetShaderiv(s, GL_COMPILE_STATUS, &ok);
  if (!ok) {
    char log[1024] = {};
    glGetShaderInfoLog(s, sizeof log, nullptr, log);
    throw std::runtime_error(std::string("render: shader compile failed: ") + log);
  }
  return s;
}

// Decodes one UTF-8 code point starting at s[i], advancing i; invalid bytes give U+FFFD.
char32_t next_code_point(std::string_view s, std::size_t& i) {
  const auto b0 = static_cast<unsigned char>(s[i++]);
  if (b0 < 0x80) return b0;
  int extra = b0 >= 0xF0 ? 3 : b0 >= 0xE0 ? 2 : b0 >= 0xC0 ? 1 : -1;
  if (extra < 0) return 0xFFFD;
  char32_t cp = b0 & (0x3F >> extra);
  for (int k = 0; k < extra; ++k) {
    if (i >= s.size() || (static_cast<unsigned char>(s[i]) & 0xC0) != 0x80) return 0xFFFD;
    cp = (cp << 6) | (static_cast<unsigned char>(s[i++]) & 0x3F);
  }
  return cp;
}

struct Glyph {
  int atlas_x = 0, atlas_y = 0;  // top-left in the atlas
  int width = 0, height = 0;     // bitmap size, pixels
  int left = 0, top = 0;         // bitmap offset from the pen: right, and up from the baseline
  double advance = 0;            // pixels
};

// llvmpipe allocates ~1 MB of binning data per frame and frees it after rasterising; with
// glibc's default thresholds (128 KiB) that memory is returned to the kernel every frame
// (heap trim, or munmap of big blocks) and faulted back in zeroed on the next: ~550 page
// faults and ~0.5 ms of CPU per 800x800 frame, about a sixth of drawing it. Canvas therefore
// sets cg::keep_freed_memory() (sim/util/memory.h) before its first frame.

}  // namespace

struct Canvas::Impl {
  int width = 0, height = 0;
  int fb_width = 0, fb_height = 0;  // allocated framebuffer size (>= width, height)
  Color background{255, 255, 255, 255};
  std::vector<Vertex> vertices;

  OSMesaContext ctx = nullptr;
  std::vector<std::uint8_t> dummy = std::vector<std::uint8_t>(16 * 16 * 4);
  GLuint solid_program = 0, text_program = 0, vao = 0, vbo = 0, atlas_tex = 0;
  GLint solid_size_uniform = -1, text_size_uniform = -1;
  // Runs of consecutive vertices drawn by one program, in queue order: (first vertex,
  // textured). Paint order stays the call order; a frame has a few dozen runs.
  std::vector<std::pair<std::size_t, bool>> runs;
  GLuint fbo = 0, rb = 0;
  // Set by finish_async() until collect(): the framebuffer holds (or llvmpipe's threads are
  // still rasterising) a frame of that size, not yet read back.
  bool pending = false;
  int pending_width = 0, pending_height = 0;
  std::size_t vbo_capacity = 0;  // bytes

  FT_Library ft = nullptr;
  FT_Face face = nullptr;
  // Glyphs start at (1, 1) with a blank texel between them; texel (0, 0) is full coverage,
  // what a shape's atlas coordinates (-1, -1) sample when the text program draws it.
  std::vector<std::uint8_t> atlas = [] {
    std::vector<std::uint8_t> a(kAtlasSize * kAtlasSize, 0);
    a[0] = 255;
    return a;
  }();
  int shelf_x = 1, shelf_y = 1, shelf_h = 0;
  int dirty_y0 = kAtlasSize, dirty_y1 = 0;  // atlas rows to upload
  std::map<std::pair<int, char32_t>, Glyph> glyphs;
  std::map<int, double> cap_heights;

  void make_current() {
    if (OSMesaGetCurrentContext() != ctx && !OSMesaMakeCurrent(ctx, dummy.data(), GL_UNSIGNED_BYTE, 16, 16)) {
      throw std::runtime_error("render: OSMesaMakeCurrent failed");
    }
  }

  void allocate_framebuffers(int w, int h) {
    make_current();
    if (w <= fb_width && h <= fb_height) return;
    if (pending) throw std::logic_error("Canvas: resize() beyond the framebuffer with a frame not collected");
    GLint max_rb = 0;
    glGetIntegerv(GL_MAX_RENDERBUFFER_SIZE, &max_rb);
    if (w > max_rb || h > max_rb) {
      throw std::runtime_error("render: canvas " + std::to_string(w) + "x" + std::to_string(h) +
                               " exceeds the largest framebuffer (" + std::to_string(max_rb) + " pixels a side)");
    }
    fb_width = std::max(w, fb_width);
    fb_height = std::max(h, fb_height);
    if (!fbo) {
      glGenFramebuffers(1, &fbo);
      glGenRenderbuffers(1, &rb);
    }
    glBindRenderbuffer(GL_RENDERBUFFER, rb);
    glRenderbufferStorage(GL_RENDERBUFFER, GL_RGBA8, fb_width, fb_height);
    glBindFramebuffer(GL_FRAMEBUFFER, fbo);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, rb);
    if (glCheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE) {
      throw std::runtime_error("render: framebuffer incomplete");
    }
  }

  // The batch vertex shader (assets/shaders/batch.vert) with `fragment_shader`, linked.
  static GLuint link(const char* fragment_shader) {
    const GLuint program = glCreateProgram();
    const GLuint vs = compile(GL_VERTEX_SHADER, shaders::batch_vert);
    const GLuint fs = compile(GL_FRAGMENT_SHADER, fragment_shader);
    glAttachShader(program, vs);
    glAttachShader(program, fs);
    glLinkProgram(program);
    glDeleteShader(vs);
    glDeleteShader(fs);
    GLint ok = 0;
    glGetProgramiv(program, GL_LINK_STATUS, &ok);
    if (!ok) throw std::runtime_error("render: shader link failed");
    return program;
  }

  void init_gl() {
    const int attribs[] = {OSMESA_FORMAT,
                           OSMESA_RGBA,
                           OSMESA_DEPTH_BITS,
                           0,
                           OSMESA_STENCIL_BITS,
                           0,
                           OSMESA_ACCUM_BITS,
                           0,
                           OSMESA_PROFILE,
                           OSMESA_CORE_PROFILE,
                           OSMESA_CONTEXT_MAJOR_VERSION,
                           3,
                           OSMESA_CONTEXT_MINOR_VERSION,
                           3,
                           0};
    ctx = OSMesaCreateContextAttribs(attribs, nullptr);
    if (!ctx) throw std::runtime_error("render: cannot create an OSMesa OpenGL 3.3 core context");
    make_current();
    solid_program = link(shaders::solid_frag);
    solid_size_uniform = glGetUniformLocation(solid_program, "size");
    text_program = link(shaders::text_frag);
    text_size_uniform = glGetUniformLocation(text_program, "size");
    glUseProgram(text_program);
    glUniform1i(glGetUniformLocation(text_program, "atlas"), 0);

    glGenVertexArrays(1, &vao);
    glBindVertexArray(vao);
    glGenBuffers(1, &vbo);
    glBindBuffer(GL_ARRAY_BUFFER, vbo);
    glEnableVertexAttribArray(0);
    glVertexAttribPointer(0, 2, GL_FLOAT, GL_FALSE, sizeof(Vertex), reinterpret_cast<void*>(offsetof(Vertex, x)));
    glEnableVertexAttribArray(1);
    glVertexAttribPointer(1, 2, GL_FLOAT, GL_FALSE, sizeof(Vertex), reinterpret_cast<void*>(offsetof(Vertex, u)));
    glEnableVertexAttribArray(2);
    glVertexAttribPointer(2, 4, GL_UNSIGNED_BYTE, GL_TRUE, sizeof(Vertex),
                          reinterpret_cast<void*>(offsetof(Vertex, r)));
    glEnableVertexAttribArray(3);
    glVertexAttribPointer(3, 4, GL_FLOAT, GL_FALSE, sizeof(Vertex), reinterpret_cast<void*>(offsetof(Vertex, sx)));

    glGenTextures(1, &atlas_tex);
    glActiveTexture(GL_TEXTURE0);
    glBindTexture(GL_TEXTURE_2D, atlas_tex);
    glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
    glTexImage2D(GL_TEXTURE_2D, 0, GL_R8, kAtlasSize, kAtlasSize, 0, GL_RED, GL_UNSIGNED_BYTE, atlas.data());
    // Glyph quads are placed on whole pixels, one texel per pixel: nearest sampling is exact.
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);

    glEnable(GL_BLEND);
    glBlendFuncSeparate(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA, GL_ONE, GL_ONE_MINUS_SRC_ALPHA);
  }

  void init_font() {
    if (FT_Init_FreeType(&ft)) throw std::runtime_error("render: FreeType initialisation failed");
    if (FT_New_Face(ft, kFontPath, 0, &face)) {
      throw std::runtime_error(std::string("render: cannot load font ") + kFontPath +
                               " (Debian package fonts-dejavu-core)");
    }
  }

  const Glyph& glyph(int size, char32_t cp) {
    const auto key = std::make_pair(size, cp);
    if (auto it = glyphs.find(key); it != glyphs.end()) return it->second;
    FT_Set_Pixel_Sizes(face, 0, static_cast<FT_UInt>(size));
    if (FT_Load_Char(face, cp, FT_LOAD_RENDER)) {
      if (FT_Load_Glyph(face, 0, FT_LOAD_RENDER)) throw std::runtime_error("render: FreeType cannot render a glyph");
    }
    const FT_GlyphSlot slot = face->glyph;
    const FT_Bitmap& bm = slot->bitmap;
    Glyph g;
    g.width = static_cast<int>(bm.width);
    g.height = static_cast<int>(bm.rows);
    g.left = slot->bitmap_left;
    g.top = slot->bitmap_top;
    g.advance = slot->advance.x / 64.0;
    if (g.width > 0 && g.height > 0) {
      if (shelf_x + g.width + 1 > kAtlasSize) {  // next shelf
        shelf_x = 1;
        shelf_y += shelf_h + 1;
        shelf_h = 0;
      }
      if (shelf_y + g.height + 1 > kAtlasSize)
        throw std::runtime_error("render: glyph atlas full (too many text sizes)");
      g.atlas_x = shelf_x;
      g.atlas_y = shelf_y;
      for (int row = 0; row < g.height; ++row) {
        std::memcpy(&atlas[static_cast<std::size_t>(shelf_y + row) * kAtlasSize + shelf_x],
                    bm.buffer + static_cast<std::ptrdiff_t>(row) * bm.pitch, static_cast<std::size_t>(g.width));
      }
      dirty_y0 = std::min(dirty_y0, shelf_y);
      dirty_y1 = std::max(dirty_y1, shelf_y + g.height);
      shelf_x += g.width + 1;
      shelf_h = std::max(shelf_h, g.height);
    }
    return glyphs.emplace(key, g).first->second;
  }

  double cap_height(int size) {
    if (auto it = cap_heights.find(size); it != cap_heights.end()) return it->second;
    const double h = glyph(size, U'H').top;
    cap_heights.emplace(size, h);
    return h;
  }

  // Which program draws each run: true for the text program. Glyph runs need it; a small shape
  // run after a glyph run keeps it too, so the axes' alternating tick marks and labels, and the
  // legend's samples and names, cost one program switch instead of one per run. The text
  // program gives a shape the same colour (its atlas coordinates sample texel (0, 0): coverage
  // exactly 1, and alpha * 1.0 == alpha; test_render compares the two). A switch costs
  // llvmpipe 6-8 us of state validation on the drawing thread (~0.3 ms of an 800x800 episode
  // frame's ~50 runs), while sampling the atlas for a large shape run costs more than that on
  // the rasteriser threads (why shapes have a program of their own).
  std::vector<bool> textured_runs() const {
    std::vector<bool> textured(runs.size());
    for (std::size_t r = 0; r < runs.size(); ++r) {
      textured[r] = runs[r].second || (r > 0 && textured[r - 1] && run_area(r) <= kSampledShapeArea);
    }
    return textured;
  }
  // Sum of the areas (pixels) of run r's triangles, counted until it exceeds kSampledShapeArea.
  double run_area(std::size_t r) const {
    const std::size_t end = r + 1 < runs.size() ? runs[r + 1].first : vertices.size();
    double area = 0;
    for (std::size_t i = runs[r].first; i + 3 <= end && area <= kSampledShapeArea; i += 3) {
      const Vertex &a = vertices[i], &b = vertices[i + 1], &c = vertices[i + 2];
      area +=
          0.5 * std::abs(static_cast<double>(b.x - a.x) * (c.y - a.y) - static_cast<double>(b.y - a.y) * (c.x - a.x));
    }
    return area;
  }

  // One vertex; the distance field's defaults (s = 0, reach 1, mid 0) give coverage 1.
  void push(Vec2 p, Color c, float u = -1.f, float v = -1.f, Vec2 s = {0, 0}, double reach = 1, double mid = 0) {
    const bool textured = u >= 0.f;
    if (runs.empty() || runs.back().second != textured) runs.emplace_back(vertices.size(), textured);
    vertices.push_back({static_cast<float>(p.x), static_cast<float>(p.y), u, v, c.r, c.g, c.b, c.a,
                        static_cast<float>(s.x), static_cast<float>(s.y), static_cast<float>(reach),
                        static_cast<float>(mid)});
  }
  // A shape vertex whose coverage comes from the distance field (Vertex::sx..mid).
  void push_field(Vec2 p, Color c, Vec2 s, double reach, double mid) { push(p, c, -1.f, -1.f, s, reach, mid); }
  // The square around `centre` of half-side `half`, its coverage that of the distance field
  // clamp(reach - |d - mid|) of d, the distance to the centre: discs and rings, exact.
  void radial_quad(Vec2 centre, double half, double reach, double mid, Color c) {
    const Vec2 q[4] = {{-half, -half}, {half, -half}, {half, half}, {-half, half}};
    for (const int k : {0, 1, 2, 0, 2, 3}) push_field(centre + q[k], c, q[k], reach, mid);
  }
  void tri(Vec2 a, Vec2 b, Vec2 c, Color col) {
    push(a, col);
    push(b, col);
    push(c, col);
  }
  // A band between two edges: (a0, a1) in colour ca, (b0, b1) in colour cb; the colours are
  // interpolated across it, which is how edges get their anti-aliasing ramp.
  void band(Vec2 a0, Vec2 a1, Vec2 b0, Vec2 b1, Color ca, Color cb) {
    push(a0, ca);
    push(a1, ca);
    push(b1, cb);
    push(a0, ca);
    push(b1, cb);
    push(b0, cb);
  }

  // Anti-aliasing without multisampling (as Dear ImGui does it): every edge of a shape gets
  // a kFringe-wide ramp from the full colour inside to alpha 0 outside, centred on the
  // exact edge, so a pixel's opacity approximates the fraction of it the shape covers.
  // A convex polygon: the inner polygon (edges moved in by kFringe/2) is filled, and each
  // edge's ramp joins it to the outer polygon (edges moved out by kFringe/2).
  void aa_convex(std::span<const Vec2> in, Color c) {
    std::vector<Vec2>& p = scratch;
    p.clear();
    for (const Vec2& q : in) {
      if (p.empty() || norm_sq(q - p.back()) > 1e-12) p.push_back(q);
    }
    while (p.size() > 1 && norm_sq(p.front() - p.back()) <= 1e-12) p.pop_back();
    const std::size_t n = p.size();
    if (n < 3) return;
    double area2 = 0;  // twice the signed area: > 0 when counter-clockwise with y up
    for (std::size_t i = 0; i < n; ++i) area2 += det(p[i], p[(i + 1) % n]);
    if (std::abs(area2) < 1e-12) return;
    const double s = area2 > 0 ? 1.0 : -1.0;
    offsets.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
      const Vec2 e0 = normalized(p[i] - p[(i + n - 1) % n]);
      const Vec2 e1 = normalized(p[(i + 1) % n] - p[i]);
      const Vec2 n0 = Vec2{e0.y, -e0.x} * s, n1 = Vec2{e1.y, -e1.x} * s;  // outward edge normals
      const Vec2 m = normalized(n0 + n1);
      // Miter: moving both edges by kFringe/2 moves the corner by (kFringe/2) / cos(half angle).
      offsets[i] = m * (kFringe / 2 / std::max(dot(m, n1), 0.25));
    }
    const Color clear = c.with_alpha(0);
    for (std::size_t i = 1; i + 1 < n; ++i) tri(p[0] - offsets[0], p[i] - offsets[i], p[i + 1] - offsets[i + 1], c);
    for (std::size_t i = 0; i < n; ++i) {
      const std::size_t j = (i + 1) % n;
      band(p[i] - offsets[i], p[j] - offsets[j], p[i] + offsets[i], p[j] + offsets[j], c, clear);
    }
  }

  // A disc: full coverage to radius r - kFringe/2, a ramp out to r + kFringe/2; one quad,
  // the distance field's coverage exact at every pixel (a tessellated disc of 0.1 px chord
  // error cost ~80 triangles at an agent's 15 px, and llvmpipe's cost goes by triangles).
  void disc(Vec2 centre, double r, Color c) {
    if (r <= 0) return;
    if (r < kFringe / 2) {  // smaller than the ramp: draw the ramp's size, fainter by area
      c = c.with_alpha(c.a / 255.0 * (r * r) / (kFringe * kFringe / 4));
      r = kFringe / 2;
    }
    radial_quad(centre, r + kFringe / 2, r + kFringe / 2, 0, c);
  }

  // Annulus between radii ri < ro, with ramps on both edges (one quad, as disc()).
  void annulus(Vec2 centre, double ri, double ro, Color c) {
    if (ri <= 0) {  // no hole: a disc (the ring formula would fade its centre to half)
      disc(centre, ro, c);
      return;
    }
    if (ro - ri < kFringe) {  // thinner than the ramps: draw kFringe wide, fainter by width
      const double mid = (ri + ro) / 2;
      c = c.with_alpha(c.a / 255.0 * (ro - ri) / kFringe);
      ri = mid - kFringe / 2;
      ro = mid + kFringe / 2;
    }
    radial_quad(centre, ro + kFringe / 2, (ro - ri) / 2 + kFringe / 2, (ri + ro) / 2, c);
  }

  // A segment `width` pixels thick with butt ends.
  void segment(Vec2 a, Vec2 b, double width, Color c) {
    const Vec2 d = b - a;
    const double len = norm(d);
    if (len <= 0 || width <= 0) return;
    if (width < kFringe) {
      c = c.with_alpha(c.a / 255.0 * width / kFringe);
      width = kFringe;
    }
    const Vec2 n = Vec2{-d.y, d.x} * (width / 2 / len);
    const Vec2 quad[] = {a + n, b + n, b - n, a - n};
    aa_convex(quad, c);
  }

  // A polyline stroked as one ribbon: at each point the two neighbouring segments meet at
  // a shared mitred cross-section (core edges at +-(w/2 - kFringe/2), ramp out to
  // +-(w/2 + kFringe/2)), so joins have no seams or overlaps. A segment is one quad (2
  // triangles) out to the ramp's end, its coverage from the signed distance across it
  // interpolated between +-(w/2 + kFringe/2), the same ramp as three colour-interpolated bands
  // (6 triangles) at a third of the triangles. `caps` adds ramps across the two ends (dashes skip them: their ends are
  // only a line's width across).
  void stroke(std::span<const Vec2> in, double width, Color c, bool caps) {
    std::vector<Vec2>& p = scratch;
    p.clear();
    for (const Vec2& q : in) {
      if (p.empty() || norm_sq(q - p.back()) > 1e-8) p.push_back(q);
    }
    const std::size_t n = p.size();
    if (n < 2 || width <= 0) return;
    if (width < kFringe) {  // thinner than the ramp: draw kFringe wide, fainter by width
      c = c.with_alpha(c.a / 255.0 * width / kFringe);
      width = kFringe;
    }
    const double core = width / 2 - kFringe / 2, outer = width / 2 + kFringe / 2;
    offsets.resize(n);  // per point: the unit-width miter offset
    for (std::size_t i = 0; i < n; ++i) {
      const Vec2 d0 = normalized(p[i > 0 ? i : 1] - p[i > 0 ? i - 1 : 0]);
      const Vec2 d1 = normalized(p[i + 1 < n ? i + 1 : n - 1] - p[i + 1 < n ? i : n - 2]);
      const Vec2 n0{-d0.y, d0.x}, n1{-d1.y, d1.x};
      Vec2 m = normalized(n0 + n1);
      if (norm_sq(m) == 0) m = n1;  // a full U-turn
      // Both offset edges move by 1 when the corner moves by 1/cos(half the turn); beyond a
      // 4x miter (turns sharper than ~150 degrees) the corner is clipped.
      offsets[i] = m * std::min(4.0, 1.0 / std::max(dot(m, n1), 0.25));
    }
    const Color clear = c.with_alpha(0);
    for (std::size_t i = 0; i + 1 < n; ++i) {
      const Vec2 a = p[i], b = p[i + 1], oa = offsets[i] * outer, ob = offsets[i + 1] * outer;
      const Vec2 in{outer, 0}, out{-outer, 0};
      push_field(a + oa, c, in, outer, 0);
      push_field(b + ob, c, in, outer, 0);
      push_field(b - ob, c, out, outer, 0);
      push_field(a + oa, c, in, outer, 0);
      push_field(b - ob, c, out, outer, 0);
      push_field(a - oa, c, out, outer, 0);
    }
    if (caps) {
      for (const auto& [i, j] : {std::pair<std::size_t, std::size_t>{0, 1}, {n - 1, n - 2}}) {
        const Vec2 e = normalized(p[i] - p[j]) * (kFringe / 2);  // outward along the line
        const Vec2 o = offsets[i];
        const Vec2 q = p[i] - e;  // the core ends half a ramp early, the ramp half a ramp late
        band(q + o * core, q - o * core, q + o * core + e * 2, q - o * core + e * 2, c, clear);
        band(q + o * core, q + o * core + e * 2, q + o * outer, q + o * outer + e * 2, c, clear);
        band(q - o * core, q - o * core + e * 2, q - o * outer, q - o * outer + e * 2, c, clear);
      }
    }
  }

  std::vector<Vec2> scratch;
  std::vector<Vec2> offsets;
};

Canvas::Canvas(int width, int height) : impl_(std::make_unique<Impl>()) {
  if (width <= 0 || height <= 0) throw std::invalid_argument("Canvas: width and height must be positive");
  cg::keep_freed_memory();
  impl_->init_gl();
  impl_->init_font();
  resize(width, height);
}

Canvas::~Canvas() {
  if (impl_->ctx) {
    impl_->make_current();
    glDeleteFramebuffers(1, &impl_->fbo);
    glDeleteRenderbuffers(1, &impl_->rb);
    glDeleteBuffers(1, &impl_->vbo);
    glDeleteVertexArrays(1, &impl_->vao);
    glDeleteTextures(1, &impl_->atlas_tex);
    glDeleteProgram(impl_->solid_program);
    glDeleteProgram(impl_->text_program);
    OSMesaDestroyContext(impl_->ctx);
  }
  if (impl_->face) FT_Done_Face(impl_->face);
  if (impl_->ft) FT_Done_FreeType(impl_->ft);
}

int Canvas::width() const { return impl_->width; }
int Canvas::height() const { return impl_->height; }

void Canvas::resize(int width, int height) {
  if (width <= 0 || height <= 0) throw std::invalid_argument("Canvas: width and height must be positive");
  impl_->allocate_framebuffers(width, height);
  impl_->width = width;
  impl_->height = height;
}

void Canvas::clear(Color background) {
  impl_->vertices.clear();
  impl_->runs.clear();
  impl_->background = background;
}

void Canvas::fill_circle(Vec2 centre, double radius, Color c) { impl_->disc(centre, radius, c); }

void Canvas::ring(Vec2 centre, double radius, double width, Color c) {
  if (width <= 0 || radius <= 0) return;
  impl_->annulus(centre, std::max(0.0, radius - width / 2), radius + width / 2, c);
}

void Canvas::fill_convex(std::span<const Vec2> v, Color c) { impl_->aa_convex(v, c); }

void Canvas::fill_triangle(Vec2 a, Vec2 b, Vec2 c, Color color) {
  const Vec2 v[] = {a, b, c};
  impl_->aa_convex(v, color);
}

void Canvas::fill_rect(Vec2 tl, Vec2 br, Color c) {
  const Vec2 v[] = {tl, {br.x, tl.y}, br, {tl.x, br.y}};
  impl_->aa_convex(v, c);
}

void Canvas::line(Vec2 a, Vec2 b, double width, Color c) { impl_->segment(a, b, width, c); }

// Polylines are stroked as ribbons (Impl::stroke); dashes are cut along the arc length.

void Canvas::polyline(std::span<const Vec2> pts, double width, Color c, double dash, double gap) {
  if (pts.size() < 2) return;
  if (dash <= 0) {
    impl_->stroke(pts, width, c, true);
    return;
  }
  gap = std::max(gap, 0.0);
  // Walk along the line, cutting it into dashes of `dash` pixels separated by `gap` pixels.
  std::vector<Vec2> piece;
  bool on = true;
  double left = dash;  // pixels left in the current dash or gap
  piece.push_back(pts[0]);
  for (std::size_t i = 0; i + 1 < pts.size(); ++i) {
    Vec2 a = pts[i];
    const Vec2 b = pts[i + 1];
    double seg = norm(b - a);
    while (seg > 0) {
      const double take = std::min(seg, left);
      const Vec2 p = a + (b - a) * (take / seg);
      if (on) piece.push_back(p);
      seg -= take;
      left -= take;
      a = p;
      if (left <= 0) {
        if (on) {
          impl_->stroke(piece, width, c, false);
          piece.clear();
        } else {
          piece.assign(1, a);
        }
        on = !on;
        left = on ? dash : gap;
        if (gap <= 0 && !on) {  // zero gap: straight into the next dash
          on = true;
          left = dash;
          piece.assign(1, a);
        }
      }
    }
  }
  if (on && piece.size() > 1) impl_->stroke(piece, width, c, false);
}

void Canvas::outline(std::span<const Vec2> v, double width, Color c) {
  if (v.size() < 2) return;
  std::vector<Vec2> closed(v.begin(), v.end());
  closed.push_back(v[0]);
  closed.push_back(v[1]);  // so the first corner gets a join too
  impl_->stroke(closed, width, c, false);
}

double Canvas::text_width(std::string_view s, double size) {
  const int px = std::max(1, static_cast<int>(std::lround(size)));
  double w = 0;
  for (std::size_t i = 0; i < s.size();) w += impl_->glyph(px, next_code_point(s, i)).advance;
  return w;
}

void Canvas::text(Vec2 at, std::string_view s, double size, Color c, Align h, Align v, bool vertical) {
  const int px = std::max(1, static_cast<int>(std::lround(size)));
  const double w = text_width(s, size);
  const double cap = impl_->cap_height(px);
  // Layout in text coordinates: x along the text, y down, origin at the anchor.
  double pen = h == Align::Start ? 0 : h == Align::Center ? -w / 2 : -w;
  const double baseline = v == Align::Start ? cap : v == Align::Center ? cap / 2 : 0;
  // Whole-pixel origin so each glyph texel lands on one pixel.
  const Vec2 origin{std::round(at.x), std::round(at.y)};
  const auto place = [&](double tx, double ty) {
    return vertical ? Vec2{origin.x + ty, origin.y - tx} : Vec2{origin.x + tx, origin.y + ty};
  };
  pen = std::round(pen);
  const double base = std::round(baseline);
  for (std::size_t i = 0; i < s.size();) {
    const Glyph& g = impl_->glyph(px, next_code_point(s, i));
    if (g.width > 0 && g.height > 0) {
      const double x0 = std::round(pen) + g.left, y0 = base - g.top;
      const double x1 = x0 + g.width, y1 = y0 + g.height;
      const float u0 = static_cast<float>(g.atlas_x) / kAtlasSize, v0 = static_cast<float>(g.atlas_y) / kAtlasSize;
      const float u1 = static_cast<float>(g.atlas_x + g.width) / kAtlasSize;
      const float v1 = static_cast<float>(g.atlas_y + g.height) / kAtlasSize;
      const Vec2 p00 = place(x0, y0), p10 = place(x1, y0), p11 = place(x1, y1), p01 = place(x0, y1);
      impl_->push(p00, c, u0, v0);
      impl_->push(p10, c, u1, v0);
      impl_->push(p11, c, u1, v1);
      impl_->push(p00, c, u0, v0);
      impl_->push(p11, c, u1, v1);
      impl_->push(p01, c, u0, v1);
    }
    pen += g.advance;
  }
}

void Canvas::finish(Image& out) {
  finish_async();
  collect(out);
}

bool Canvas::pending() const { return impl_->pending; }

void Canvas::finish_async() {
  Impl& m = *impl_;
  if (m.pending) throw std::logic_error("Canvas: finish_async() or finish() with a frame not collected");
  m.make_current();
  if (m.dirty_y1 > m.dirty_y0) {  // upload the atlas rows that gained glyphs
    glBindTexture(GL_TEXTURE_2D, m.atlas_tex);
    glTexSubImage2D(GL_TEXTURE_2D, 0, 0, m.dirty_y0, kAtlasSize, m.dirty_y1 - m.dirty_y0, GL_RED, GL_UNSIGNED_BYTE,
                    &m.atlas[static_cast<std::size_t>(m.dirty_y0) * kAtlasSize]);
    m.dirty_y0 = kAtlasSize;
    m.dirty_y1 = 0;
  }
  glBindFramebuffer(GL_FRAMEBUFFER, m.fbo);
  glViewport(0, 0, m.width, m.height);
  glClearColor(m.background.r / 255.f, m.background.g / 255.f, m.background.b / 255.f, m.background.a / 255.f);
  glClear(GL_COLOR_BUFFER_BIT);
  if (!m.vertices.empty()) {
    for (const auto& [program, uniform] :
         {std::pair{m.solid_program, m.solid_size_uniform}, std::pair{m.text_program, m.text_size_uniform}}) {
      glUseProgram(program);
      glUniform2f(uniform, static_cast<float>(m.width), static_cast<float>(m.height));
    }
    glBindVertexArray(m.vao);
    glBindBuffer(GL_ARRAY_BUFFER, m.vbo);
    const std::size_t bytes = m.vertices.size() * sizeof(Vertex);
    if (bytes > m.vbo_capacity) {
      m.vbo_capacity = std::max(bytes, m.vbo_capacity * 2);
      glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(m.vbo_capacity), nullptr, GL_STREAM_DRAW);
    }
    glBufferSubData(GL_ARRAY_BUFFER, 0, static_cast<GLsizeiptr>(bytes), m.vertices.data());
    // Consecutive runs drawn by the same program go in one glDrawArrays.
    const std::vector<bool> textured = m.textured_runs();
    for (std::size_t r = 0; r < m.runs.size();) {
      std::size_t next = r + 1;
      while (next < m.runs.size() && textured[next] == textured[r]) ++next;
      const std::size_t first = m.runs[r].first;
      const std::size_t end = next < m.runs.size() ? m.runs[next].first : m.vertices.size();
      glUseProgram(textured[r] ? m.text_program : m.solid_program);
      glDrawArrays(GL_TRIANGLES, static_cast<GLint>(first), static_cast<GLsizei>(end - first));
      r = next;
    }
  }
  // llvmpipe's threads start rasterising at the flush; collect() waits for them.
  glFlush();
  m.pending = true;
  m.pending_width = m.width;
  m.pending_height = m.height;
  if (const GLenum err = glGetError(); err != GL_NO_ERROR) {
    throw std::runtime_error("render: OpenGL error " + std::to_string(err));
  }
}

void Canvas::collect(Image& out) {
  Impl& m = *impl_;
  if (!m.pending) throw std::logic_error("Canvas: collect() without a frame from finish_async()");
  m.make_current();
  m.pending = false;
  out.width = m.pending_width;
  out.height = m.pending_height;
  out.rgba.resize(static_cast<std::size_t>(out.width) * out.height * 4);
  glBindFramebuffer(GL_FRAMEBUFFER, m.fbo);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glReadPixels(0, 0, out.width, out.height, GL_RGBA, GL_UNSIGNED_BYTE, out.rgba.data());
  if (const GLenum err = glGetError(); err != GL_NO_ERROR) {
    throw std::runtime_error("render: OpenGL error " + std::to_string(err));
  }
}

}  // namespace cg::render
