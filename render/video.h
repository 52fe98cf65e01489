#pragma once
// H.264 MP4 video through FFmpeg (Debian's libavcodec/libavformat): RGBA frames
// are converted to yuv420p and encoded with libx264 (any other H.264 encoder if libx264 is
// missing). Written to a temporary file and renamed on finish(), so an interrupted run
// never leaves a partial video.
#include <memory>
#include <string>

#include "render/image.h"

namespace cg::render {

struct VideoOptions {
  int fps = 25;  ///< frames per second
  int crf = 20;  ///< x264 constant rate factor: 0 lossless .. 51 worst; 18-23 look clean
  /// x264 speed preset (ultrafast .. veryslow). Flat figures need little motion search, so
  /// ultrafast (docs/rendering.md, "Video", times it); its one visible loss, the deblocking
  /// filter, is switched back on (x264-params deblock=1).
  std::string preset = "ultrafast";
  int threads = 2;  ///< encoder threads; fixed (not "auto") so output bytes do not depend on the machine
};

class VideoWriter {
 public:
  /// Opens `path` (an .mp4) for width x height frames; both must be even and >= 16.
  /// Throws std::runtime_error when no H.264 encoder exists or the file cannot be opened.
  VideoWriter(const std::string& path, int width, int height, const VideoOptions& options = {});
  /// Discards the temporary file unless finish() succeeded.
  ~VideoWriter();
  VideoWriter(const VideoWriter&) = delete;
  VideoWriter& operator=(const VideoWriter&) = delete;

  /// Queues one frame (its size must be the writer's) for conversion and encoding on the
  /// writer's thread, so the caller can draw the next frame meanwhile. This overload takes
  /// the pixels over and hands back a spare buffer in `frame` (no copy, no allocation).
  void add_frame(Image& frame);
  /// The same, copying the pixels.
  void add_frame(const Image& frame);
  /// Encodes what is queued, flushes the encoder, writes the MP4 index and renames the file
  /// into place. Errors from the writer's thread are rethrown here (or by add_frame).
  void finish();
  /// Name of the encoder in use ("libx264", ...).
  const std::string& encoder() const;
  /// Frames encoded so far (all queued frames once finish() returned).
  int frames() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// What a video file holds, found by demuxing it and decoding every frame.
struct VideoInfo {
  int width = 0;        ///< pixels
  int height = 0;       ///< pixels
  int frames = 0;       ///< frames decoded
  double fps = 0;       ///< frames per second of the video stream
  std::string codec;    ///< decoder name, e.g. "h264"
  std::string pix_fmt;  ///< e.g. "yuv420p"
};
/// Throws InputError naming the file when it is not a readable video.
VideoInfo probe_video(const std::string& path);

}  // namespace cg::render
