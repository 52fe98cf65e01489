#pragma once
// An off-screen OpenGL 3.3 canvas on OSMesa (Mesa's llvmpipe: no display, no GPU).
// Shapes and text are queued in pixel coordinates (x to the right, y down, origin at the
// top-left corner, pixel (i, j) covering [i, i+1) x [j, j+1)) and drawn in one batch by
// finish(), in the order queued (later shapes cover earlier ones), then read back.
// Anti-aliased analytically: each edge carries a one-pixel opacity ramp (no multisample
// resolve, which costs llvmpipe more than drawing the whole frame). Overlapping pieces of
// one opaque polyline join seamlessly; translucent polylines show their joins.
// Deterministic: the same calls give the same pixels.
#include <memory>
#include <span>
#include <string_view>

#include "render/image.h"
#include "sim/vec2.h"

namespace cg::render {

enum class Align { Start, Center, End };  ///< left/top, centre, right/bottom.

class Canvas {
 public:
  /// A width x height pixel canvas. Throws std::runtime_error if OSMesa or the font fails.
  Canvas(int width, int height);
  ~Canvas();
  Canvas(const Canvas&) = delete;
  Canvas& operator=(const Canvas&) = delete;

  int width() const;
  int height() const;
  /// Changes the canvas size (reallocates the framebuffers only when it grows).
  void resize(int width, int height);

  /// Drops everything queued and fills the canvas with `background`.
  void clear(Color background);

  /// Filled disc, centre and radius in pixels.
  void fill_circle(Vec2 centre, double radius, Color c);
  /// Annulus of the given width (pixels) centred on the circle of radius `radius`.
  void ring(Vec2 centre, double radius, double width, Color c);
  /// Filled convex polygon (either winding).
  void fill_convex(std::span<const Vec2> vertices, Color c);
  void fill_triangle(Vec2 a, Vec2 b, Vec2 c, Color color);
  void fill_rect(Vec2 top_left, Vec2 bottom_right, Color c);
  /// A straight line `width` pixels thick with square (butt) ends.
  void line(Vec2 a, Vec2 b, double width, Color c);
  /// A polyline `width` pixels thick with round joins. dash > 0 draws dashes of `dash`
  /// pixels separated by `gap` pixels, measured along the line.
  void polyline(std::span<const Vec2> points, double width, Color c, double dash = 0, double gap = 0);
  /// Outline of a convex polygon.
  void outline(std::span<const Vec2> vertices, double width, Color c);

  /// Text in DejaVu Sans at `size` pixels per em; `at` is the anchor point, placed by
  /// `h` (Start = left edge) and `v` (Start = top of capitals, Center = middle of
  /// capitals, End = baseline). `vertical` turns it 90 degrees counter-clockwise.
  /// UTF-8; glyphs missing from the font are drawn as the font's missing glyph.
  void text(Vec2 at, std::string_view utf8, double size, Color c, Align h = Align::Start, Align v = Align::End,
            bool vertical = false);
  /// Advance width (pixels) of `utf8` at `size`.
  double text_width(std::string_view utf8, double size);

  /// Draws everything queued and copies the result into `out` (resized as needed).
  void finish(Image& out);
  /// finish() in two halves, so the caller can queue the next frame (on the CPU) while
  /// llvmpipe's threads rasterise this one: finish_async() draws everything queued and returns
  /// once llvmpipe has it; collect() copies the frame into `out`, waiting for the rasteriser.
  /// Shapes and text may be queued in between; finish_async(), finish() and a resize() that
  /// grows the canvas may not (std::logic_error). The pixels are those of finish().
  void finish_async();
  void collect(Image& out);
  /// True between finish_async() and collect().
  bool pending() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cg::render
