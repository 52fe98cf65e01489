#include "render/video.h"

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavformat/avformat.h>
#include <libavutil/imgutils.h>
#include <libavutil/opt.h>
#include <libavutil/pixdesc.h>
}

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <exception>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <thread>

#include "sim/util/atomic_file.h"
#include "sim/util/errors.h"

namespace cg::render {
namespace {

std::string av_error(int code) {
  char buf[AV_ERROR_MAX_STRING_SIZE] = {};
  av_strerror(code, buf, sizeof buf);
  return buf;
}
void check(int code, const std::string& what) {
  if (code < 0) throw std::runtime_error("video: " + what + ": " + av_error(code));
}

// RGBA (straight alpha ignored: frames are opaque) to yuv420p, ITU-R BT.601 limited range
// (what libswscale and players assume for yuv420p without colour tags):
//   Y  = 16  + ( 65.481 R + 128.553 G +  24.966 B) / 255
//   Cb = 128 + (-37.797 R -  74.203 G + 112.000 B) / 255
//   Cr = 128 + (112.000 R -  93.786 G -  18.214 B) / 255
// in 16-bit fixed point, rounded; chroma from the mean of each 2x2 block (centred siting).
// width and height are even. Written out because libswscale's generic path, the only one it
// has for RGBA -> yuv420p, costs as much CPU as x264's encoding (docs/rendering.md, "Video").
// Luma is within 1 of libswscale's; chroma differs only next to edges (libswscale's bilinear
// chroma filter has other taps).
void rgba_to_yuv420p(const std::uint8_t* rgba, int width, int height, AVFrame* yuv) {
  constexpr int kYr = 16829, kYg = 33039, kYb = 6416;  // round(65536 * coef / 255)
  constexpr int kUr = -9714, kUg = -19071, kUb = 28784;
  constexpr int kVr = 28784, kVg = -24103, kVb = -4681;
  constexpr int kYOff = (16 << 16) + (1 << 15);
  constexpr int kCOff = (128 << 18) + (1 << 17);  // chroma sums 4 pixels: 2 more bits
  const std::size_t stride = static_cast<std::size_t>(width) * 4;
  for (int y = 0; y < height; y += 2) {
    const std::uint8_t* r0 = rgba + static_cast<std::size_t>(y) * stride;
    const std::uint8_t* r1 = r0 + stride;
    std::uint8_t* y0 = yuv->data[0] + static_cast<std::ptrdiff_t>(y) * yuv->linesize[0];
    std::uint8_t* y1 = y0 + yuv->linesize[0];
    std::uint8_t* u = yuv->data[1] + static_cast<std::ptrdiff_t>(y / 2) * yuv->linesize[1];
    std::uint8_t* v = yuv->data[2] + static_cast<std::ptrdiff_t>(y / 2) * yuv->linesize[2];
    for (int x = 0; x < width; ++x) {
      const std::uint8_t* p = r0 + 4 * x;
      const std::uint8_t* q = r1 + 4 * x;
      y0[x] = static_cast<std::uint8_t>((kYOff + kYr * p[0] + kYg * p[1] + kYb * p[2]) >> 16);
      y1[x] = static_cast<std::uint8_t>((kYOff + kYr * q[0] + kYg * q[1] + kYb * q[2]) >> 16);
    }
    for (int x = 0; x < width / 2; ++x) {
      const std::uint8_t* p = r0 + 8 * x;
      const std::uint8_t* q = r1 + 8 * x;
      const int r = p[0] + p[4] + q[0] + q[4], g = p[1] + p[5] + q[1] + q[5], b = p[2] + p[6] + q[2] + q[6];
      u[x] = static_cast<std::uint8_t>((kCOff + kUr * r + kUg * g + kUb * b) >> 18);
      v[x] = static_cast<std::uint8_t>((kCOff + kVr * r + kVg * g + kVb * b) >> 18);
    }
  }
}

}  // namespace

struct VideoWriter::Impl {
  std::string path;
  std::optional<AtomicFile> file;
  int width = 0, height = 0, frames = 0;
  std::string encoder_name;
  AVFormatContext* fmt = nullptr;
  AVCodecContext* enc = nullptr;
  AVStream* stream = nullptr;
  AVFrame* yuv = nullptr;
  AVPacket* pkt = nullptr;
  bool finished = false;

  // The encoding thread and its queue of frames (at most kMaxQueued waiting).
  static constexpr std::size_t kMaxQueued = 3;
  std::mutex mu;
  std::condition_variable changed;
  std::deque<Image> queue;
  std::vector<Image> spare;
  bool busy = false, stop = false;
  std::exception_ptr error;
  std::thread worker;

  void run() {
    std::unique_lock lock(mu);
    while (true) {
      changed.wait(lock, [&] { return stop || !queue.empty(); });
      if (queue.empty()) return;
      Image img = std::move(queue.front());
      queue.pop_front();
      busy = true;
      lock.unlock();
      std::exception_ptr failure;
      try {
        if (!error) convert_and_encode(img);
      } catch (...) {
        failure = std::current_exception();
      }
      lock.lock();
      busy = false;
      if (failure && !error) error = failure;
      spare.push_back(std::move(img));
      changed.notify_all();
    }
  }
  void convert_and_encode(const Image& frame) {
    check(av_frame_make_writable(yuv), "frame buffer");
    rgba_to_yuv420p(frame.rgba.data(), frame.width, frame.height, yuv);
    yuv->pts = frames++;
    encode(yuv);
  }
  void stop_worker() {
    {
      std::lock_guard lock(mu);
      stop = true;
    }
    changed.notify_all();
    if (worker.joinable()) worker.join();
  }
  void enqueue(Image& img) {
    std::unique_lock lock(mu);
    changed.wait(lock, [&] { return queue.size() < kMaxQueued || error; });
    if (error) std::rethrow_exception(error);
    queue.push_back(std::move(img));
    img = Image{};
    if (!spare.empty()) {
      img = std::move(spare.back());
      spare.pop_back();
    }
    changed.notify_all();
  }

  ~Impl() {
    stop_worker();
    av_packet_free(&pkt);
    av_frame_free(&yuv);
    avcodec_free_context(&enc);
    if (fmt) {
      if (fmt->pb) avio_closep(&fmt->pb);
      avformat_free_context(fmt);
    }
  }

  // Sends `frame` (nullptr: flush) and writes every packet the encoder returns.
  void encode(AVFrame* frame) {
    check(avcodec_send_frame(enc, frame), "encoding a frame");
    while (true) {
      const int r = avcodec_receive_packet(enc, pkt);
      if (r == AVERROR(EAGAIN) || r == AVERROR_EOF) return;
      check(r, "receiving a packet");
      // Every frame lasts one tick; without it the MP4 edit list drops the last frame.
      if (pkt->duration <= 0) pkt->duration = 1;
      av_packet_rescale_ts(pkt, enc->time_base, stream->time_base);
      pkt->stream_index = stream->index;
      check(av_interleaved_write_frame(fmt, pkt), "writing " + path);
    }
  }
};

VideoWriter::VideoWriter(const std::string& path, int width, int height, const VideoOptions& o)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  if (width < 16 || height < 16 || width % 2 || height % 2) {
    throw std::invalid_argument("video: frame size " + std::to_string(width) + "x" + std::to_string(height) +
                                " must be even and at least 16x16 (yuv420p)");
  }
  if (o.fps < 1 || o.fps > 240) throw std::invalid_argument("video: fps must be in 1..240");
  m.path = path;
  m.width = width;
  m.height = height;
  av_log_set_level(AV_LOG_ERROR);  // x264's per-run statistics are not for our users
  const AVCodec* codec = avcodec_find_encoder_by_name("libx264");
  if (!codec) codec = avcodec_find_encoder(AV_CODEC_ID_H264);
  if (!codec) throw std::runtime_error("video: no H.264 encoder in this FFmpeg (install libavcodec59 with libx264)");
  m.encoder_name = codec->name;
  m.file.emplace(path, true);  // creates the temporary file libavformat writes into
  // The temporary name has no .mp4 suffix, so the container is named explicitly.
  check(avformat_alloc_output_context2(&m.fmt, nullptr, "mp4", nullptr), "mp4 muxer");
  m.fmt->flags |= AVFMT_FLAG_BITEXACT;  // no library version strings: same input, same bytes
  m.stream = avformat_new_stream(m.fmt, nullptr);
  if (!m.stream) throw std::runtime_error("video: cannot add a stream");
  m.enc = avcodec_alloc_context3(codec);
  if (!m.enc) throw std::runtime_error("video: cannot allocate the encoder");
  m.enc->width = width;
  m.enc->height = height;
  m.enc->time_base = AVRational{1, o.fps};
  m.enc->framerate = AVRational{o.fps, 1};
  m.enc->pix_fmt = AV_PIX_FMT_YUV420P;
  // What rgba_to_yuv420p produces, tagged so players need not guess.
  m.enc->color_range = AVCOL_RANGE_MPEG;
  m.enc->colorspace = AVCOL_SPC_SMPTE170M;
  m.enc->color_primaries = AVCOL_PRI_SMPTE170M;
  m.enc->color_trc = AVCOL_TRC_SMPTE170M;
  m.enc->chroma_sample_location = AVCHROMA_LOC_CENTER;  // 2x2 block means
  m.enc->gop_size = 2 * o.fps;
  m.enc->thread_count = o.threads;
  m.enc->flags |= AV_CODEC_FLAG_BITEXACT;
  if (m.fmt->oformat->flags & AVFMT_GLOBALHEADER) m.enc->flags |= AV_CODEC_FLAG_GLOBAL_HEADER;
  if (m.encoder_name == "libx264") {
    av_opt_set(m.enc->priv_data, "preset", o.preset.c_str(), 0);
    av_opt_set(m.enc->priv_data, "crf", std::to_string(o.crf).c_str(), 0);
    // ultrafast turns the in-loop deblocking filter off; thin anti-aliased lines then show
    // 4x4 block edges. It costs little next to what ultrafast saves, so it stays on.
    av_opt_set(m.enc->priv_data, "x264-params", "deblock=1", 0);
  } else {
    m.enc->bit_rate = static_cast<int64_t>(width) * height * o.fps / 10;  // ~0.1 bit per pixel
  }
  check(avcodec_open2(m.enc, codec, nullptr), "opening encoder " + m.encoder_name);
  check(avcodec_parameters_from_context(m.stream->codecpar, m.enc), "stream parameters");
  m.stream->time_base = m.enc->time_base;
  check(avio_open(&m.fmt->pb, m.file->temp_path().c_str(), AVIO_FLAG_WRITE), "opening " + path);
  check(avformat_write_header(m.fmt, nullptr), "writing the header of " + path);
  m.yuv = av_frame_alloc();
  m.pkt = av_packet_alloc();
  if (!m.yuv || !m.pkt) throw std::runtime_error("video: out of memory");
  m.yuv->format = AV_PIX_FMT_YUV420P;
  m.yuv->width = width;
  m.yuv->height = height;
  check(av_frame_get_buffer(m.yuv, 0), "frame buffer");
  m.worker = std::thread([&m] { m.run(); });
}

VideoWriter::~VideoWriter() = default;

void VideoWriter::add_frame(Image& frame) {
  Impl& m = *impl_;
  if (m.finished) throw std::logic_error("video: add_frame after finish");
  if (frame.width != m.width || frame.height != m.height ||
      frame.rgba.size() != static_cast<std::size_t>(m.width) * m.height * 4) {
    throw std::invalid_argument("video: frame is " + std::to_string(frame.width) + "x" + std::to_string(frame.height) +
                                ", the video is " + std::to_string(m.width) + "x" + std::to_string(m.height));
  }
  m.enqueue(frame);
}

void VideoWriter::add_frame(const Image& frame) {
  Image copy = frame;
  add_frame(copy);
}

void VideoWriter::finish() {
  Impl& m = *impl_;
  if (m.finished) return;
  m.stop_worker();  // encodes everything queued, then the thread ends
  if (m.error) std::rethrow_exception(m.error);
  m.encode(nullptr);
  check(av_write_trailer(m.fmt), "finishing " + m.path);
  avio_closep(&m.fmt->pb);
  m.file->commit();
  m.finished = true;
}

const std::string& VideoWriter::encoder() const { return impl_->encoder_name; }
int VideoWriter::frames() const { return impl_->frames; }

VideoInfo probe_video(const std::string& path) {
  AVFormatContext* fmt = nullptr;
  if (const int r = avformat_open_input(&fmt, path.c_str(), nullptr, nullptr); r < 0) {
    throw InputError({path, 0, 0}, "cannot open as a video: " + av_error(r));
  }
  struct Cleanup {
    AVFormatContext** fmt;
    AVCodecContext* dec = nullptr;
    AVFrame* frame = nullptr;
    AVPacket* pkt = nullptr;
    ~Cleanup() {
      av_packet_free(&pkt);
      av_frame_free(&frame);
      avcodec_free_context(&dec);
      avformat_close_input(fmt);
    }
  } cleanup{&fmt};
  if (avformat_find_stream_info(fmt, nullptr) < 0) throw InputError({path, 0, 0}, "no stream information");
  const AVCodec* codec = nullptr;
  const int s = av_find_best_stream(fmt, AVMEDIA_TYPE_VIDEO, -1, -1, &codec, 0);
  if (s < 0 || !codec) throw InputError({path, 0, 0}, "no decodable video stream");
  AVStream* st = fmt->streams[s];
  cleanup.dec = avcodec_alloc_context3(codec);
  cleanup.frame = av_frame_alloc();
  cleanup.pkt = av_packet_alloc();
  if (!cleanup.dec || !cleanup.frame || !cleanup.pkt) throw std::runtime_error("video: out of memory");
  check(avcodec_parameters_to_context(cleanup.dec, st->codecpar), "decoder parameters");
  check(avcodec_open2(cleanup.dec, codec, nullptr), "opening decoder");
  VideoInfo info;
  info.codec = codec->name;
  info.fps = st->avg_frame_rate.den ? av_q2d(st->avg_frame_rate) : 0.0;
  const auto drain = [&] {
    while (avcodec_receive_frame(cleanup.dec, cleanup.frame) == 0) {
      ++info.frames;
      info.width = cleanup.frame->width;
      info.height = cleanup.frame->height;
      const char* pf = av_get_pix_fmt_name(static_cast<AVPixelFormat>(cleanup.frame->format));
      info.pix_fmt = pf ? pf : "";
      av_frame_unref(cleanup.frame);
    }
  };
  while (av_read_frame(fmt, cleanup.pkt) >= 0) {
    if (cleanup.pkt->stream_index == s) {
      if (avcodec_send_packet(cleanup.dec, cleanup.pkt) < 0) {
        av_packet_unref(cleanup.pkt);
        throw InputError({path, 0, 0}, "corrupt video packet");
      }
      drain();
    }
    av_packet_unref(cleanup.pkt);
  }
  avcodec_send_packet(cleanup.dec, nullptr);
  drain();
  return info;
}

}  // namespace cg::render
