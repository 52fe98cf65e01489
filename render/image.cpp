#include "render/image.h"

#include <png.h>
#include <zlib.h>

#include <algorithm>
#include <cassert>
#include <condition_variable>
#include <csetjmp>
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

// Runs libpng on prepared rows. Kept apart from encode_png so that no C++ object with a
// destructor lives in the frame that setjmp returns to twice.
bool run_libpng(png_structp png, png_infop info, const Image& image, png_bytepp rows, PngSpeed speed,
                std::string* out) {
  if (setjmp(png_jmpbuf(png))) return false;
  png_set_write_fn(png, out, append_to_string, flush_nothing);
  if (speed == PngSpeed::Fast) {
    // Figures are mostly flat colour: zlib level 1 with no row filter is several times
    // faster than the defaults and still shrinks the white space ~100x.
    png_set_compression_level(png, 1);
    png_set_filter(png, PNG_FILTER_TYPE_BASE, PNG_FILTER_NONE);
    // zlib rescales its whole hash table every 32 KiB of input (slide_hash), which with
    // adler32 is most of level 1's cost on flat images; memLevel 7 halves the table
    // (16 Ki entries): 4.1 instead of 4.3-4.9 ms per 800x800 frame, same size within 0.5%.
    png_set_compression_mem_level(png, 7);
  } else {
    png_set_compression_level(png, 6);
    png_set_filter(png, PNG_FILTER_TYPE_BASE, PNG_ALL_FILTERS);
  }
  png_set_IHDR(png, info, static_cast<png_uint_32>(image.width), static_cast<png_uint_32>(image.height), 8,
               PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_BASE, PNG_FILTER_TYPE_BASE);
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
  std::vector<png_bytep> rows(static_cast<std::size_t>(image.height));
  for (int y = 0; y < image.height; ++y) {
    rows[y] = const_cast<png_bytep>(&image.rgba[static_cast<std::size_t>(y) * image.width * 4]);
  }
  std::string out;
  out.reserve(static_cast<std::size_t>(image.width) * image.height / 8);
  std::string error;
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, &error, png_error_to_exception, nullptr);
  if (!png) throw std::runtime_error("libpng: cannot create write struct");
  png_infop info = png_create_info_struct(png);
  const bool ok = info && run_libpng(png, info, image, rows.data(), speed, &out);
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
  std::condition_variable changed;
  std::deque<Job> queue;
  std::vector<Image> spare;  // written images, their buffers reused by submit()
  int busy = 0;              // jobs being written
  bool stop = false;
  std::exception_ptr error;
  std::vector<std::thread> workers;

  void run() {
    std::unique_lock lock(mu);
    while (true) {
      changed.wait(lock, [&] { return stop || !queue.empty(); });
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
      changed.notify_all();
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
  impl_->changed.notify_all();
  for (std::thread& t : impl_->workers) t.join();
}

void AsyncPngWriter::submit(std::string path, Image& image) {
  Impl& m = *impl_;
  std::unique_lock lock(m.mu);
  m.changed.wait(lock, [&] { return m.queue.size() < m.max_queued || m.error; });
  m.rethrow_locked();
  m.queue.push_back({std::move(path), std::move(image)});
  image = Image{};
  if (!m.spare.empty()) {
    image = std::move(m.spare.back());
    m.spare.pop_back();
  }
  m.changed.notify_all();
}

void AsyncPngWriter::wait() {
  Impl& m = *impl_;
  std::unique_lock lock(m.mu);
  m.changed.wait(lock, [&] { return m.queue.empty() && m.busy == 0; });
  m.rethrow_locked();
}

}  // namespace cg::render
