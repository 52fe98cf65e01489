#pragma once
// PngSpeed::Fast's encoder (render/image.h): a PNG writer whose deflate looks for only the two
// repeats a figure is made of, the pixel to the left and the pixel above.
#include <string>

#include "render/image.h"

namespace cg::render {

/// The PNG file bytes of `image` as 8-bit RGB, no row filter, one deflate block with the
/// fixed Huffman codes (RFC 1951 3.2.6) whose matches are at distance 3 (the pixel to the
/// left) or one row (the pixel above; rows up to 10,922 pixels wide). Flat colour compresses
/// as zlib's level 1 does (~100x), without zlib's hash table. Any decoder reads the same pixels.
std::string encode_png_fast(const Image& image);

}  // namespace cg::render
