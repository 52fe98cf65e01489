// PngSpeed::Fast: a PNG encoder for figures (flat colour, antialiased edges).
//
// zlib's level 1 spent most of a frame's encoding time (4 of ~8 ms per 800x800 frame,
// docs/rendering.md) hashing every 3 bytes and rescaling its hash table every 32 KiB, to find
// repeats that in a figure are almost always one of two: the pixel to the left (a run of one
// colour) and the pixel above (a row like the previous one). This deflate tries exactly those
// two distances at each position, greedily, longest first (ties: the pixel to the left, whose
// code is shorter), and writes one block with the fixed Huffman codes of RFC 1951 3.2.6. The
// zlib stream (RFC 1950) and the PNG chunks around it are written here too; CRC-32 is zlib's.
#include "render/png_fast.h"

#include <zlib.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <vector>

namespace cg::render {
namespace {

constexpr int kMaxMatch = 258;      // RFC 1951: longest match
constexpr int kMinMatch = 3;        // shortest match
constexpr int kWindow = 32768;      // farthest distance
constexpr int kBytesPerPixel = 3;   // RGB

/// `count` low bits of `code`, reversed: Huffman codes go into the stream MSB first while
/// every other field goes LSB first.
std::uint32_t reverse_bits(std::uint32_t code, int count) {
  std::uint32_t r = 0;
  for (int i = 0; i < count; ++i) r |= ((code >> i) & 1u) << (count - 1 - i);
  return r;
}

/// A field ready for the bit writer: `bits` (LSB first) and how many.
struct Bits {
  std::uint32_t bits = 0;
  int count = 0;
};

/// The fixed literal/length code of symbol s (0..287), RFC 1951 3.2.6.
Bits fixed_literal(int s) {
  if (s < 144) return {reverse_bits(0x30 + s, 8), 8};
  if (s < 256) return {reverse_bits(0x190 + (s - 144), 9), 9};
  if (s < 280) return {reverse_bits(s - 256, 7), 7};
  return {reverse_bits(0xC0 + (s - 280), 8), 8};
}

/// Length symbol and extra bits for a match of `len` (3..258) bytes, RFC 1951 3.2.5.
Bits length_field(int len) {
  static constexpr std::array<int, 29> kBase = {3,  4,  5,  6,  7,  8,  9,  10, 11,  13,  15,  17,  19,  23, 27,
                                                31, 35, 43, 51, 59, 67, 83, 99, 115, 131, 163, 195, 227, 258};
  static constexpr std::array<int, 29> kExtra = {0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2,
                                                 2, 3, 3, 3, 3, 4, 4, 4, 4, 5, 5, 5, 5, 0};
  int k = 28;
  while (kBase[k] > len) --k;
  const Bits code = fixed_literal(257 + k);
  return {code.bits | (static_cast<std::uint32_t>(len - kBase[k]) << code.count), code.count + kExtra[k]};
}

/// Distance code (5 fixed bits) and extra bits for a distance of `dist` (1..32768) bytes.
Bits distance_field(int dist) {
  int code = 0, base = 1, extra = 0;
  // Codes come in pairs sharing an extra-bit count: 0-3 have none, then 1, 2, ... 13.
  while (true) {
    const int span = 1 << extra;
    if (dist < base + span) break;
    ++code;
    base += span;
    if (code >= 4 && code % 2 == 0) ++extra;
  }
  return {reverse_bits(static_cast<std::uint32_t>(code), 5) | (static_cast<std::uint32_t>(dist - base) << 5),
          5 + extra};
}

/// Deflate's LSB-first bit stream into a string.
class BitWriter {
 public:
  explicit BitWriter(std::string& out) : out_(out) {}
  void put(Bits b) {
    acc_ |= static_cast<std::uint64_t>(b.bits) << n_;
    n_ += b.count;
    if (n_ >= 32) {
      char word[4] = {static_cast<char>(acc_), static_cast<char>(acc_ >> 8), static_cast<char>(acc_ >> 16),
                      static_cast<char>(acc_ >> 24)};
      out_.append(word, 4);
      acc_ >>= 32;
      n_ -= 32;
    }
  }
  /// Pads the last byte with zeros.
  void flush() {
    for (; n_ > 0; n_ -= 8, acc_ >>= 8) out_.push_back(static_cast<char>(acc_));
    n_ = 0;
    acc_ = 0;
  }

 private:
  std::string& out_;
  std::uint64_t acc_ = 0;
  int n_ = 0;
};

/// How many bytes from `i` (at most `limit`) repeat the bytes `dist` earlier.
int match_length(const std::uint8_t* data, std::size_t i, int dist, int limit) {
  const std::uint8_t* a = data + i;
  const std::uint8_t* b = a - dist;
  int k = 0;
  for (; k + 8 <= limit; k += 8) {
    std::uint64_t x, y;
    std::memcpy(&x, a + k, 8);
    std::memcpy(&y, b + k, 8);
    if (x != y) return k + std::countr_zero(x ^ y) / 8;  // little-endian: lowest byte first
  }
  while (k < limit && a[k] == b[k]) ++k;
  return k;
}

/// Adler-32 (RFC 1950 8.2) of `data`, as zlib's adler32 computes it, in blocks whose
/// sums are written so that the compiler vectorises them: over a block x_0..x_{B-1},
/// s1 gains sum x_k and s2 gains B s1 + sum (B - k) x_k.
std::uint32_t adler32_blocked(const std::uint8_t* data, std::size_t n) {
  constexpr std::uint32_t kMod = 65521;
  constexpr std::size_t kBlock = 4096;
  std::uint32_t s1 = 1, s2 = 0;
  for (std::size_t start = 0; start < n; start += kBlock) {
    const std::size_t b = std::min(kBlock, n - start);
    const std::uint8_t* x = data + start;
    // 16-bit factors with a 32-bit sum: SSE2's multiply-add of pairs (pmaddwd) applies.
    std::uint32_t sum = 0;
    std::int32_t weighted = 0;  // <= 255 B (B + 1) / 2 < 2^31
    for (std::size_t k = 0; k < b; ++k) {
      sum += x[k];
      weighted += static_cast<std::int16_t>(b - k) * static_cast<std::int16_t>(x[k]);
    }
    s2 = static_cast<std::uint32_t>((s2 + static_cast<std::uint64_t>(b) * s1 + static_cast<std::uint64_t>(weighted)) % kMod);
    s1 = (s1 + sum) % kMod;
  }
  return (s2 << 16) | s1;
}

void put_u32_be(std::string& out, std::uint32_t v) {
  const char b[4] = {static_cast<char>(v >> 24), static_cast<char>(v >> 16), static_cast<char>(v >> 8),
                     static_cast<char>(v)};
  out.append(b, 4);
}

/// Appends a PNG chunk: length, type, data, CRC-32 of type and data.
void put_chunk(std::string& out, const char type[4], const std::string& data) {
  put_u32_be(out, static_cast<std::uint32_t>(data.size()));
  const std::size_t start = out.size();
  out.append(type, 4);
  out.append(data);
  const auto* p = reinterpret_cast<const Bytef*>(out.data() + start);
  put_u32_be(out, static_cast<std::uint32_t>(crc32_z(0, p, out.size() - start)));
}

/// The zlib stream (RFC 1950: header, one fixed-Huffman deflate block, Adler-32) of the `n`
/// bytes at `raw`, PNG's filtered scanlines with `stride` bytes per row.
std::string zlib_stream(const std::uint8_t* raw, std::size_t n, int stride) {
  static const std::array<Bits, 259> kLength = [] {
    std::array<Bits, 259> t{};
    for (int len = kMinMatch; len <= kMaxMatch; ++len) t[len] = length_field(len);
    return t;
  }();
  static const std::array<Bits, 256> kLiteral = [] {
    std::array<Bits, 256> t{};
    for (int s = 0; s < 256; ++s) t[s] = fixed_literal(s);
    return t;
  }();
  const bool use_row = stride <= kWindow;
  const Bits left = distance_field(kBytesPerPixel);
  const Bits above = use_row ? distance_field(stride) : Bits{};

  std::string z;
  z.reserve(n / 32 + 64);
  z.push_back(0x78);  // CMF: deflate, 32 KiB window
  z.push_back(0x01);  // FLG: no dictionary, "fastest" level; (CMF * 256 + FLG) % 31 == 0
  BitWriter w(z);
  w.put({1, 1});  // BFINAL
  w.put({1, 2});  // BTYPE = 01, fixed Huffman codes
  std::size_t i = 0;
  while (i < n) {
    const int limit = static_cast<int>(std::min<std::size_t>(kMaxMatch, n - i));
    // The pixel to the left first: at equal length its distance code is 13 bits shorter.
    int len = i >= kBytesPerPixel ? match_length(raw, i, kBytesPerPixel, limit) : 0;
    Bits dist = left;
    if (len < limit && use_row && i >= static_cast<std::size_t>(stride)) {
      const int l = match_length(raw, i, stride, limit);
      if (l > len) {
        len = l;
        dist = above;
      }
    }
    if (len >= kMinMatch) {
      w.put(kLength[len]);
      w.put(dist);
      i += static_cast<std::size_t>(len);
    } else {
      w.put(kLiteral[raw[i]]);
      ++i;
    }
  }
  w.put(fixed_literal(256));  // end of block
  w.flush();
  put_u32_be(z, adler32_blocked(raw, n));
  return z;
}

}  // namespace

std::string encode_png_fast(const Image& image) {
  const int width = image.width, height = image.height;
  if (width <= 0 || height <= 0 || image.rgba.size() != static_cast<std::size_t>(width) * height * 4)
    throw std::invalid_argument("encode_png: image size does not match its pixel buffer");
  // PNG's scanlines: a filter byte (0, None) then the row's RGB bytes.
  const int stride = 1 + kBytesPerPixel * width;
  // Kept by this thread between frames: a frame sequence reuses it without zeroing 2 MB.
  // One spare byte at the end: each pixel is copied as 4 bytes (RGBX) and the next one
  // overwrites the X; the last X of a row lands on the next row's filter byte, written after.
  thread_local std::vector<std::uint8_t> raw;
  const std::size_t n = static_cast<std::size_t>(stride) * height;
  raw.resize(n + 1);
  for (int y = 0; y < height; ++y) {
    std::uint8_t* dst = &raw[static_cast<std::size_t>(y) * stride];
    const std::uint8_t* src = &image.rgba[static_cast<std::size_t>(y) * width * 4];
    *dst++ = 0;
    for (int x = 0; x < width; ++x, src += 4, dst += kBytesPerPixel) std::memcpy(dst, src, 4);
  }
  std::string ihdr;
  put_u32_be(ihdr, static_cast<std::uint32_t>(width));
  put_u32_be(ihdr, static_cast<std::uint32_t>(height));
  ihdr += std::string("\x08\x02\x00\x00\x00", 5);  // 8 bits, RGB, deflate, adaptive filtering method, no interlace
  std::string out("\x89PNG\r\n\x1a\n", 8);
  put_chunk(out, "IHDR", ihdr);
  put_chunk(out, "IDAT", zlib_stream(raw.data(), n, stride));
  put_chunk(out, "IEND", {});
  return out;
}

}  // namespace cg::render
