#include "render/image.h"

#include <isa-l/igzip_lib.h>
#include <png.h>

#include <algorithm>
#include <bit>
#include <cassert>
#include <condition_variable>
#include <csetjmp>
#include <cstring>
#include <deque>
#include <exception>
#include <mutex>
#include <stdexcept>
#include <thread>

#include "sim/util/atomic_file.h"

namespace cg::render {

Color Image::at(int x, int y) const {
  assert(x >= 0 && x < width && y >= 0 && y < height);
  const std::uint8_t* p = &rgba[(static_cast<std::size_t>(y) * width + x) * 4];
  return {p[0], p[1], p[2], p[3]};
}

namespace {

void append_to_string(png_structp png, png_bytep data, png_size_t size) {
  auto* out = static_cast<std::string*>(png_get_io_ptr(png));
  out->append(reinterpret_cast<const char*>(data), size);
}
void flush_nothing(png_structp) {}

[[noreturn]] void png_error_to_exception(png_structp png, png_const_charp msg) {
  // libpng requires this handler not to return; we longjmp back to encode_png, which throws.
  auto* message = static_cast<std::string*>(png_get_error_ptr(png));
  *message = msg;
  png_longjmp(png, 1);
}

// PngSpeed::Fast: the zlib stream of the image's scanlines, each a filter byte 0 (None) and
// the row's RGB bytes, compressed by ISA-L's igzip at level 1. zlib's level 1 spent most of
// its time on flat figures copying the input into its window, in adler32 and in sliding its
// hash table every 32 KiB; igzip works on the whole buffer in place with SIMD code.
// The stream is igzip's raw deflate between the zlib header igzip writes at level 1 (78 01)
// and the Adler-32 of the scanlines (RFC 1950), which is summed here a few rows at a time
// while they are in L1, instead of by igzip in a second pass over the 1.9 MB.
std::vector<std::uint8_t> fast_zlib_stream(const Image& image) {
  static_assert(std::endian::native == std::endian::little, "the RGBX -> RGB packing below assumes little endian");
  const std::size_t w = static_cast<std::size_t>(image.width), h = static_cast<std::size_t>(image.height);
  const std::size_t row_bytes = 1 + 3 * w;
  if (h * row_bytes > 0xFFFFFFF0u / 2) throw std::runtime_error("png: image too large for one IDAT stream");
  // Uninitialised on purpose (every byte is written below): a zeroed vector would clear 2 MB per frame.
  const std::unique_ptr<std::uint8_t[]> scan(new std::uint8_t[h * row_bytes]);
  constexpr std::size_t kAdlerBlock = 16 * 1024;  // scanline bytes summed at a time (L1d: 32-48 KiB)
  std::uint32_t adler = 1;                        // Adler-32 of the empty string
  std::size_t summed = 0;                         // scanline bytes already in `adler`
  for (std::size_t y = 0; y < h; ++y) {
    const std::uint8_t* in = &image.rgba[y * w * 4];
    std::uint8_t* out = &scan[y * row_bytes];
    *out++ = 0;  // filter type None
    // RGBX -> RGB, four pixels (16 bytes in, 12 out) at a time in 64-bit words (little
    // endian: R is the low byte); the row's last w % 4 pixels one by one.
    std::size_t x = 0;
    for (; x + 4 <= w; x += 4) {
      std::uint64_t a, b;
      std::memcpy(&a, in + 4 * x, 8);
      std::memcpy(&b, in + 4 * x + 8, 8);
      a = (a & 0xFFFFFFu) | ((a >> 8) & 0xFFFFFF000000u);  // 6 bytes: RGB RGB
      b = (b & 0xFFFFFFu) | ((b >> 8) & 0xFFFFFF000000u);
      const std::uint64_t lo = a | (b << 48);
      const std::uint32_t hi = static_cast<std::uint32_t>(b >> 16);
      std::memcpy(out + 3 * x, &lo, 8);
      std::memcpy(out + 3 * x + 8, &hi, 4);
    }
    for (; x < w; ++x) std::memcpy(out + 3 * x, in + 4 * x, 3);
    const std::size_t packed = (y + 1) * row_bytes;
    if (packed - summed >= kAdlerBlock || y + 1 == h) {
      adler = isal_adler32(adler, &scan[summed], packed - summed);
      summed = packed;
    }
  }
  const std::size_t in_bytes = h * row_bytes;
  // Stored blocks are igzip's fallback when compression does not pay: the input, 5 bytes per
  // 64 KiB block, the 2-byte zlib header and the 4-byte Adler-32 fit in this.
  const std::size_t out_capacity = in_bytes + 5 * (in_bytes / 65535 + 1) + 64;
  const std::unique_ptr<std::uint8_t[]> out(new std::uint8_t[out_capacity]);  // uninitialised, as `scan`
  out[0] = 0x78;  // CM 8 (deflate), CINFO 7 (32 KiB window)
  out[1] = 0x01;  // FLEVEL 0 (fastest), no dictionary, FCHECK: 0x7801 is a multiple of 31
  const std::unique_ptr<std::uint8_t[]> level_buf(new std::uint8_t[ISAL_DEF_LVL1_DEFAULT]);
  isal_zstream z;
  isal_deflate_stateless_init(&z);
  z.level = 1;
  z.level_buf = level_buf.get();
  z.level_buf_size = ISAL_DEF_LVL1_DEFAULT;
  z.gzip_flag = IGZIP_DEFLATE;
  z.end_of_stream = 1;
  z.flush = NO_FLUSH;
  z.next_in = scan.get();
  z.avail_in = static_cast<std::uint32_t>(in_bytes);
  z.next_out = out.get() + 2;
  z.avail_out = static_cast<std::uint32_t>(out_capacity - 6);
  if (const int rc = isal_deflate_stateless(&z); rc != COMP_OK) {
    throw std::runtime_error("png: igzip compression failed (code " + std::to_string(rc) + ")");
  }
  std::size_t n = 2 + z.total_out;
  for (int shift = 24; shift >= 0; shift -= 8) out[n++] = static_cast<std::uint8_t>(adler >> shift);  // big endian
  return std::vector<std::uint8_t>(out.get(), out.get() + n);
}

// Runs libpng on prepared rows (or, for PngSpeed::Fast, on a ready IDAT stream). Kept apart
// from encode_png so that no C++ object with a destructor lives in the frame that setjmp
// returns to twice.
bool run_libpng(png_structp png, png_infop info, const Image& image, png_bytepp rows,
                const std::vector<std::uint8_t>* idat, std::string* out) {
  if (setjmp(png_jmpbuf(png))) return false;
  png_set_write_fn(png, out, append_to_string, flush_nothing);
  png_set_IHDR(png, info, static_cast<png_uint_32>(image.width), static_cast<png_uint_32>(image.height), 8,
               PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_BASE, PNG_FILTER_TYPE_BASE);
  if (idat) {  // signature and IHDR, the compressed scanlines as one IDAT, IEND
    png_write_info(png, info);
    png_write_chunk(png, reinterpret_cast<png_const_bytep>("IDAT"), idat->data(), idat->size());
    png_write_chunk(png, reinterpret_cast<png_const_bytep>("IEND"), nullptr, 0);
    return true;
  }
  png_set_compression_level(png, 6);
  png_set_filter(png, PNG_FILTER_TYPE_BASE, PNG_ALL_FILTERS);
  png_write_info(png, info);
  png_set_filler(png, 0, PNG_FILLER_AFTER);  // input rows are RGBX: libpng drops the 4th byte
  png_write_image(png, rows);
  png_write_end(png, nullptr);
  return true;
}

}  // namespace

std::string encode_png(const Image& image, PngSpeed speed) {
  if (image.width <= 0 || image.height <= 0 ||
      image.rgba.size() != static_cast<std::size_t>(image.width) * image.height * 4) {
    throw std::invalid_argument("encode_png: image size does not match its pixel buffer");
  }
  std::vector<std::uint8_t> idat;
  std::vector<png_bytep> rows;
  if (speed == PngSpeed::Fast) {
    idat = fast_zlib_stream(image);
  } else {
    rows.resize(static_cast<std::size_t>(image.height));
    for (int y = 0; y < image.height; ++y) {
      rows[y] = const_cast<png_bytep>(&image.rgba[static_cast<std::size_t>(y) * image.width * 4]);
    }
  }
  std::string out;
  out.reserve(speed == PngSpeed::Fast ? idat.size() + 64 : static_cast<std::size_t>(image.width) * image.height / 8);
  std::string error;
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, &error, png_error_to_exception, nullptr);
  if (!png) throw std::runtime_error("libpng: cannot create write struct");
  png_infop info = png_create_info_struct(png);
  const bool ok = info && run_libpng(png, info, image, rows.data(), speed == PngSpeed::Fast ? &idat : nullptr, &out);
  png_destroy_write_struct(&png, info ? &info : nullptr);
  if (!ok) throw std::runtime_error("libpng: " + (error.empty() ? std::string("out of memory") : error));
  return out;
}

void write_png(const std::string& path, const Image& image, PngSpeed speed) {
  const std::string bytes = encode_png(image, speed);
  AtomicFile file(path, true);
  file.stream().write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  file.commit();
}

struct AsyncPngWriter::Impl {
  struct Job {
    std::string path;
    Image image;
  };
  PngSpeed speed;
  std::size_t max_queued;
  std::mutex mu;
  // Two conditions, so that a frame wakes one worker, and a written file wakes only the
  // drawing thread (when it waits for room or for the end), not the other workers as well.
  std::condition_variable work;  // queue not empty, or stop
  std::condition_variable room;  // a job finished
  std::deque<Job> queue;
  std::vector<Image> spare;  // written images, their buffers reused by submit()
  int busy = 0;              // jobs being written
  bool stop = false;
  std::exception_ptr error;
  std::vector<std::thread> workers;

  void run() {
    std::unique_lock lock(mu);
    while (true) {
      work.wait(lock, [&] { return stop || !queue.empty(); });
      if (queue.empty()) return;
      Job job = std::move(queue.front());
      queue.pop_front();
      ++busy;
      lock.unlock();
      std::exception_ptr failure;
      try {
        write_png(job.path, job.image, speed);
      } catch (...) {
        failure = std::current_exception();
      }
      lock.lock();
      --busy;
      if (failure && !error) error = failure;
      spare.push_back(std::move(job.image));
      room.notify_all();
    }
  }
  void rethrow_locked() {
    if (error) {
      std::exception_ptr e = error;
      error = nullptr;
      std::rethrow_exception(e);
    }
  }
};

AsyncPngWriter::AsyncPngWriter(int threads, PngSpeed speed) : impl_(std::make_unique<Impl>()) {
  impl_->speed = speed;
  threads = std::max(1, threads);
  impl_->max_queued = static_cast<std::size_t>(2 * threads);
  for (int i = 0; i < threads; ++i) impl_->workers.emplace_back([this] { impl_->run(); });
}

AsyncPngWriter::~AsyncPngWriter() {
  {
    std::lock_guard lock(impl_->mu);
    impl_->stop = true;
  }
  impl_->work.notify_all();
  for (std::thread& t : impl_->workers) t.join();
}

void AsyncPngWriter::submit(std::string path, Image& image) {
  Impl& m = *impl_;
  std::unique_lock lock(m.mu);
  m.room.wait(lock, [&] { return m.queue.size() < m.max_queued || m.error; });
  m.rethrow_locked();
  m.queue.push_back({std::move(path), std::move(image)});
  image = Image{};
  if (!m.spare.empty()) {
    image = std::move(m.spare.back());
    m.spare.pop_back();
  }
  m.work.notify_one();
}

void AsyncPngWriter::wait() {
  Impl& m = *impl_;
  std::unique_lock lock(m.mu);
  m.room.wait(lock, [&] { return m.queue.empty() && m.busy == 0; });
  m.rethrow_locked();
}

}  // namespace cg::render
