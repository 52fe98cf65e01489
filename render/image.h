#pragma once
// An 8-bit RGBA raster, rows top-down, and its PNG encoding (libpng's classic API, so the
// compression level and filters can be chosen for speed).
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace cg::render {

/// An sRGB colour with straight (not premultiplied) alpha, 0..255 per channel.
struct Color {
  std::uint8_t r = 0, g = 0, b = 0, a = 255;
  constexpr bool operator==(const Color&) const = default;
  /// The same colour with alpha `alpha` (0..1).
  constexpr Color with_alpha(double alpha) const {
    return {r, g, b, static_cast<std::uint8_t>(alpha <= 0 ? 0 : alpha >= 1 ? 255 : alpha * 255.0 + 0.5)};
  }
};

/// Pixels of one rendered image: `rgba` holds width x height x 4 bytes, row 0 at the top.
struct Image {
  int width = 0;   ///< pixels
  int height = 0;  ///< pixels
  std::vector<std::uint8_t> rgba;

  /// The pixel at column x (0 = left), row y (0 = top); both must be inside the image.
  Color at(int x, int y) const;
};

/// How hard zlib works: `fast` (level 1, no filter) is what the frame benchmarks use;
/// `small` (level 6, adaptive filters) for figures kept in a paper's repository.
enum class PngSpeed { Fast, Small };

/// The PNG file bytes of `image` as 8-bit RGB (alpha dropped: figures are opaque).
std::string encode_png(const Image& image, PngSpeed speed = PngSpeed::Fast);
/// Writes `image` to `path` through cg::AtomicFile (temporary file, then rename).
void write_png(const std::string& path, const Image& image, PngSpeed speed = PngSpeed::Fast);

/// Writes PNG files on background threads, so encoding one frame overlaps drawing the
/// next. Errors are rethrown by the next submit() or by wait().
class AsyncPngWriter {
 public:
  explicit AsyncPngWriter(int threads = 1, PngSpeed speed = PngSpeed::Fast);
  /// Waits for the queued files (errors are dropped here: call wait() to see them).
  ~AsyncPngWriter();
  AsyncPngWriter(const AsyncPngWriter&) = delete;
  AsyncPngWriter& operator=(const AsyncPngWriter&) = delete;

  /// Queues `image` for `path`. The pixels are taken over; `image` comes back holding a
  /// spare buffer (of any content) to draw the next frame into, so no frame allocates.
  /// Blocks while 2 x threads images are already queued.
  void submit(std::string path, Image& image);
  /// Blocks until every queued file is written; rethrows the first error.
  void wait();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cg::render
