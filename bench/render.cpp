// Renderer benchmark: one JSON object per measurement (bench/CMakeLists.txt).
//   frame_png    frames_per_s  800x800 episode frames (5 agents, expert + agent paths,
//                              starts, goals, legend, time label) drawn and written as PNG
//   frame_draw   frames_per_s  the same frames drawn and read back only (no encoding)
//   frame_video  frames_per_s  the same frames encoded into an H.264 MP4
//   strip_png    seconds       one 5-frame 2500x500 Figure 6 strip drawn and written
// The episode is scenes/circle_crossing.toml seed 0: ORCA is the expert, social force the
// "agent". Usage: render [FRAMES [CASE]]. Targets (issue 5): >= 158 PNG frames/s, >= 107 video frames/s, <= 0.042
// s/strip.
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <exception>
#include <filesystem>
#include <string>
#include <vector>

#include "render/canvas.h"
#include "render/figure.h"
#include "render/image.h"
#include "render/video.h"
#include "sim/episode.h"
#include "sim/scene.h"

namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }
/// CPU seconds used by the whole process (all threads: llvmpipe's, x264's, the PNG writer's).
double cpu_seconds() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + ts.tv_nsec * 1e-9;
}
/// 1-minute load average: wall-clock rates on a shared machine mean little when it is high.
double load_average() {
  double l = -1;
  if (FILE* f = std::fopen("/proc/loadavg", "r")) {
    if (std::fscanf(f, "%lf", &l) != 1) l = -1;
    std::fclose(f);
  }
  return l;
}

/// `value` is wall-clock; cpu_s_per_item is the process CPU time per frame (or strip), which
/// other processes' load does not inflate as much.
void report(const char* name, const char* metric, double value, const char* unit, double cpu_per_item) {
  std::printf("{\"bench\":\"render\",\"case\":\"%s\",\"metric\":\"%s\",\"value\":%.6g,\"unit\":\"%s\","
              "\"cpu_s_per_item\":%.6g,\"load_avg\":%.2f}\n",
              name, metric, value, unit, cpu_per_item, load_average());
  std::fflush(stdout);
}

cg::TrajectorySet to_set(const cg::EpisodeResult& r) {
  cg::TrajectorySet s;
  s.trajectories = r.trajectories;
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace cg::render;
  const int frames = argc > 1 ? std::max(10, std::atoi(argv[1])) : 300;
  // Optional second argument: run only the case of that name (for profiling one of them).
  const std::string only = argc > 2 ? argv[2] : "";
  const auto wanted = [&](const char* name) { return only.empty() || only == name; };
  const cg::Scene scene = cg::load_scene(std::string(CROWDGAIL_SCENES_DIR) + "/circle_crossing.toml");
  cg::EpisodeOptions expert_opts;
  expert_opts.expert_override = "orca";
  cg::EpisodeOptions agent_opts;
  agent_opts.expert_override = "social_force";
  const cg::TrajectorySet expert = to_set(cg::run_episode(scene, 0, expert_opts));
  cg::EpisodeResult agent_run;
  try {
    agent_run = cg::run_episode(scene, 0, agent_opts);
  } catch (const std::exception& e) {  // drawing cost is the same whichever expert made the paths
    std::fprintf(stderr, "bench render: social force unavailable (%s); the agent layer replays ORCA\n", e.what());
    agent_run = cg::run_episode(scene, 0, expert_opts);
  }
  const cg::TrajectorySet agent = to_set(agent_run);
  std::vector<Layer> layers = {{"agent (social force)", agent.episode(0), true, &agent_run.audit},
                               {"expert (ORCA)", expert.episode(0), false, nullptr}};
  FigureOptions fo;
  fo.width = 800;
  fo.height = 800;
  fo.title = "circle_crossing, seed 0";
  const WorldToPixel view = frame_view(extent(&scene, layers), fo);
  const double duration = episode_duration(layers);
  const auto frame_time = [&](int k) { return duration * (k % 100) / 99.0; };

  const std::filesystem::path dir = std::filesystem::temp_directory_path() / "crowdgail_bench_render";
  std::filesystem::create_directories(dir);
  Canvas canvas(fo.width, fo.height);
  Image img;
  draw_episode_frame(canvas, &scene, layers, 0.0, view, fo, img);  // warm-up: shaders, glyphs

  // Frames are drawn as `crowdgail render video` draws them: each queued while llvmpipe
  // rasterises the one before (draw_episode_frames).
  if (wanted("frame_draw")) {  // Drawing and readback alone (diagnostic: what the encoders add).
    const double c0 = cpu_seconds();
    const auto t0 = Clock::now();
    draw_episode_frames(canvas, &scene, layers, frames, frame_time, view, fo, img, [](int, Image&) {});
    report("frame_draw", "frames_per_s", frames / seconds_since(t0), "1/s", (cpu_seconds() - c0) / frames);
  }
  if (wanted("frame_png")) {  // PNG frames: drawing overlaps encoding on two writer threads.
    AsyncPngWriter writer(2);
    const double c0 = cpu_seconds();
    const auto t0 = Clock::now();
    draw_episode_frames(canvas, &scene, layers, frames, frame_time, view, fo, img, [&](int k, Image& frame) {
      char name[32];
      std::snprintf(name, sizeof name, "frame_%03d.png", k % 100);
      writer.submit((dir / name).string(), frame);
    });
    writer.wait();
    report("frame_png", "frames_per_s", frames / seconds_since(t0), "1/s", (cpu_seconds() - c0) / frames);
  }
  if (wanted("frame_video")) {  // Video frames.
    const double c0 = cpu_seconds();
    const auto t0 = Clock::now();
    VideoWriter video((dir / "episode.mp4").string(), fo.width, fo.height);
    draw_episode_frames(canvas, &scene, layers, frames, frame_time, view, fo, img,
                        [&](int, Image& frame) { video.add_frame(frame); });
    video.finish();
    report("frame_video", "frames_per_s", frames / seconds_since(t0), "1/s", (cpu_seconds() - c0) / frames);
  }
  if (wanted("strip_png")) {  // Strips: 5 frames of 500x500 in one row, drawn and written.
    const int reps = std::max(5, frames / 20);
    std::vector<Layer> row = {layers[0]};
    row[0].label = "social force";
    draw_strip(canvas, &scene, row, 5, 500, img);
    const double c0 = cpu_seconds();
    const auto t0 = Clock::now();
    for (int k = 0; k < reps; ++k) {
      draw_strip(canvas, &scene, row, 5, 500, img);
      write_png((dir / "strip.png").string(), img);
    }
    report("strip_png", "seconds", seconds_since(t0) / reps, "s", (cpu_seconds() - c0) / reps);
  }
  std::filesystem::remove_all(dir);
  return 0;
}
