// `crowdgail render scene|panel|strip|chart|video`: the project's figures and videos
// through the off-screen renderer (render/, docs/rendering.md). Every output is written
// atomically; bad flags or inputs print FILE:LINE:COLUMN (or the flag) and exit 2.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "render/canvas.h"
#include "render/figure.h"
#include "render/image.h"
#include "render/video.h"
#include "sim/audit.h"
#include "sim/scene.h"
#include "sim/trajectory.h"
#include "sim/util/errors.h"
#include "tools/crowdgail/command.h"

namespace {

namespace fs = std::filesystem;
using namespace cg::render;

/// "WxH" in pixels, each side 16..8192.
struct Size {
  int width = 0, height = 0;
};
std::optional<Size> parse_size(const std::string& s) {
  int w = 0, h = 0;
  char x = 0, extra = 0;
  if (std::sscanf(s.c_str(), "%d%c%d%c", &w, &x, &h, &extra) != 3 || (x != 'x' && x != 'X')) return std::nullopt;
  if (w < 16 || h < 16 || w > 8192 || h > 8192) return std::nullopt;
  return Size{w, h};
}
const CLI::Validator kSizeValidator(
    [](std::string& s) { return parse_size(s) ? std::string() : "'" + s + "' is not WxH with sides 16..8192 pixels"; },
    "WxH", "size");

struct RenderOptions {
  std::string scene, demos, csv, out, frames_dir, title, size;
  std::string expert_label = "expert";  // panel: legend of the --demos layer
  std::vector<std::string> rollouts, trajs, labels;
  std::uint64_t seed = 0;
  std::optional<int> episode;
  int frames = 5, cell = 500, fps = 25;
  bool comfort_rings = false;
};

/// The output path must be in an existing directory (checked before any work).
void check_out(const std::string& out, const char* ext) {
  const fs::path p(out);
  const fs::path dir = p.has_parent_path() ? p.parent_path() : fs::path(".");
  if (!fs::is_directory(dir)) throw cg::InputError({out, 0, 0}, "directory '" + dir.string() + "' does not exist");
  if (ext && p.extension() != ext) {
    throw cg::InputError({out, 0, 0}, "output must end in " + std::string(ext));
  }
}

std::string stem(const std::string& path) { return fs::path(path).stem().string(); }

/// A trajectory file and the audit of the chosen episode.
struct Loaded {
  std::string path;
  cg::TrajectorySet set;  // only the chosen episode
  cg::AuditReport audit;
};

/// Reads `path` and keeps episode `episode` (the file's first when unset); audits it.
std::unique_ptr<Loaded> load(const std::string& path, std::optional<int>& episode, const cg::Scene* scene) {
  auto l = std::make_unique<Loaded>();
  l->path = path;
  cg::TrajectorySet all = cg::read_trajectory_csv(path);
  const std::vector<int> eps = all.episodes();
  if (eps.empty()) throw cg::InputError({path, 0, 0}, "no trajectories in the file");
  if (!episode) episode = eps.front();
  if (std::find(eps.begin(), eps.end(), *episode) == eps.end()) {
    throw cg::InputError({path, 0, 0}, "no episode " + std::to_string(*episode) + "; the file has episodes " +
                                           std::to_string(eps.front()) + ".." + std::to_string(eps.back()) + " (" +
                                           std::to_string(eps.size()) + " in all)");
  }
  l->set.has_group = all.has_group;
  for (auto& t : all.trajectories)
    if (t.episode == *episode) l->set.trajectories.push_back(std::move(t));
  const std::span<const cg::Obstacle> obstacles =
      scene ? std::span<const cg::Obstacle>(scene->obstacles) : std::span<const cg::Obstacle>();
  l->audit = cg::audit_trajectories(l->set, obstacles, scene ? scene->comfort_distance : cg::kDefaultComfortDistance);
  return l;
}

Layer layer_of(const Loaded& l, const std::string& label, bool dashed) {
  return Layer{label, l.set.episode(l.set.trajectories.front().episode), dashed, &l.audit};
}

std::optional<cg::Scene> maybe_scene(const std::string& path) {
  if (path.empty()) return std::nullopt;
  return cg::load_scene(path);
}

void check_labels(const RenderOptions& a, std::size_t n, const char* flag) {
  if (!a.labels.empty() && a.labels.size() != n) {
    throw CLI::ValidationError("--label", "give one --label per " + std::string(flag) + " (" + std::to_string(n) +
                                              "), got " + std::to_string(a.labels.size()));
  }
}

void run_scene(const RenderOptions& a) {
  check_out(a.out, ".png");
  const cg::Scene scene = cg::load_scene(a.scene);
  const auto agents = cg::resolve_agents(scene, a.seed);
  FigureOptions o;
  if (const auto s = parse_size(a.size)) o.width = s->width, o.height = s->height;
  o.title = a.title;
  Canvas canvas(o.width, o.height);
  Image img;
  draw_scene_preview(canvas, scene, agents, a.seed, o, img);
  write_png(a.out, img, PngSpeed::Small);
  std::cout << "wrote " << a.out << " (" << o.width << "x" << o.height << ", " << agents.size() << " agents)\n";
}

void run_panel(const RenderOptions& a) {
  check_out(a.out, ".png");
  check_labels(a, a.rollouts.size(), "--rollout");
  const auto scene = maybe_scene(a.scene);
  const cg::Scene* sp = scene ? &*scene : nullptr;
  std::optional<int> episode = a.episode;
  const auto expert = load(a.demos, episode, sp);
  std::vector<std::unique_ptr<Loaded>> rollouts;
  std::vector<Layer> layers;
  for (std::size_t i = 0; i < a.rollouts.size(); ++i) {
    rollouts.push_back(load(a.rollouts[i], episode, sp));
    layers.push_back(layer_of(*rollouts.back(), a.labels.empty() ? stem(a.rollouts[i]) : a.labels[i], true));
  }
  FigureOptions o;
  o.width = 560 * static_cast<int>(std::max<std::size_t>(1, layers.size()));
  o.height = 620;
  if (const auto s = parse_size(a.size)) o.width = s->width, o.height = s->height;
  o.title = a.title;
  Canvas canvas(o.width, o.height);
  Image img;
  draw_panels(canvas, sp, layer_of(*expert, a.expert_label, false), layers, o, img);
  write_png(a.out, img, PngSpeed::Small);
  std::cout << "wrote " << a.out << " (" << layers.size() << " panels, episode " << *episode << ")\n";
}

void run_strip(const RenderOptions& a) {
  check_out(a.out, ".png");
  check_labels(a, a.trajs.size(), "--traj");
  const auto scene = maybe_scene(a.scene);
  const cg::Scene* sp = scene ? &*scene : nullptr;
  std::optional<int> episode = a.episode;
  std::vector<std::unique_ptr<Loaded>> files;
  std::vector<Layer> rows;
  for (std::size_t i = 0; i < a.trajs.size(); ++i) {
    files.push_back(load(a.trajs[i], episode, sp));
    rows.push_back(
        layer_of(*files.back(), a.labels.empty() ? (a.trajs.size() > 1 ? stem(a.trajs[i]) : "") : a.labels[i], false));
  }
  if (static_cast<long>(a.frames) * a.cell > 8192 || static_cast<long>(rows.size()) * a.cell > 8192) {
    throw CLI::ValidationError("--cell", "the strip would exceed 8192 pixels a side; use a smaller --cell");
  }
  Canvas canvas(a.frames * a.cell, static_cast<int>(rows.size()) * a.cell);
  Image img;
  draw_strip(canvas, sp, rows, a.frames, a.cell, img);
  write_png(a.out, img, PngSpeed::Small);
  std::cout << "wrote " << a.out << " (" << img.width << "x" << img.height << ", episode " << *episode << ")\n";
}

void run_chart(const RenderOptions& a) {
  check_out(a.out, ".png");
  const auto bars = read_chart_csv(a.csv);
  std::vector<std::string> metrics;
  for (const auto& b : bars)
    if (std::find(metrics.begin(), metrics.end(), b.metric) == metrics.end()) metrics.push_back(b.metric);
  FigureOptions o;
  o.width = std::max(600, 420 * static_cast<int>(metrics.size()));
  o.height = 520;
  if (const auto s = parse_size(a.size)) o.width = s->width, o.height = s->height;
  o.title = a.title.empty() ? stem(a.csv) : a.title;
  Canvas canvas(o.width, o.height);
  Image img;
  draw_chart(canvas, bars, o, img);
  write_png(a.out, img, PngSpeed::Small);
  std::cout << "wrote " << a.out << " (" << bars.size() << " bars, " << metrics.size() << " metrics)\n";
}

void run_video(const RenderOptions& a) {
  if (a.out.empty() && a.frames_dir.empty()) throw CLI::ValidationError("--out", "give --out FILE.mp4 or --frames DIR");
  if (!a.out.empty()) check_out(a.out, ".mp4");
  if (!a.frames_dir.empty() && !fs::is_directory(a.frames_dir)) {
    throw cg::InputError({a.frames_dir, 0, 0}, "--frames needs an existing directory");
  }
  if (a.trajs.size() > 2) throw CLI::ValidationError("--traj", "at most 2 files: the rollout and its expert");
  const auto scene = maybe_scene(a.scene);
  const cg::Scene* sp = scene ? &*scene : nullptr;
  std::optional<int> episode = a.episode;
  std::vector<std::unique_ptr<Loaded>> files;
  std::vector<Layer> layers;
  for (std::size_t i = 0; i < a.trajs.size(); ++i) {
    files.push_back(load(a.trajs[i], episode, sp));
    const std::string label = i < a.labels.size() ? a.labels[i] : (i == 0 ? stem(a.trajs[i]) : "expert");
    layers.push_back(layer_of(*files.back(), label, i == 0 && a.trajs.size() > 1));
  }
  FigureOptions o;
  if (const auto s = parse_size(a.size)) o.width = s->width, o.height = s->height;
  if (!a.out.empty() && (o.width % 2 || o.height % 2)) {
    throw CLI::ValidationError("--size", "video frames need even width and height (yuv420p)");
  }
  o.title = a.title.empty() ? (sp ? sp->name + ", " : std::string()) + "episode " + std::to_string(*episode) : a.title;
  o.comfort_rings = a.comfort_rings;
  if (sp) o.comfort_distance = sp->comfort_distance;
  const WorldToPixel view = frame_view(extent(sp, layers), o);
  const double duration = episode_duration(layers);
  const int n = static_cast<int>(std::floor(duration * a.fps + 1e-9)) + 1;
  const auto time_s = [&](int k) { return static_cast<double>(k) / a.fps; };
  Canvas canvas(o.width, o.height);
  Image img;
  if (!a.frames_dir.empty()) {
    AsyncPngWriter writer(1);
    draw_episode_frames(canvas, sp, layers, n, time_s, view, o, img, [&](int k, Image& frame) {
      char name[32];
      std::snprintf(name, sizeof name, "frame_%05d.png", k);
      writer.submit((fs::path(a.frames_dir) / name).string(), frame);
    });
    writer.wait();
    std::cout << "wrote " << n << " frames to " << a.frames_dir << "\n";
  }
  if (!a.out.empty()) {
    VideoOptions vo;
    vo.fps = a.fps;
    VideoWriter video(a.out, o.width, o.height, vo);
    draw_episode_frames(canvas, sp, layers, n, time_s, view, o, img,
                        [&](int, Image& frame) { video.add_frame(frame); });
    video.finish();
    std::cout << "wrote " << a.out << " (" << n << " frames, " << a.fps << " fps, " << duration << " s, "
              << video.encoder() << ")\n";
  }
}

void add_render_commands(CLI::App& app) {
  auto* render = app.add_subcommand("render", "Draw figures and videos (PNG, MP4) off-screen");
  render->require_subcommand(1);
  auto args = std::make_shared<RenderOptions>();

  auto* scene = render->add_subcommand("scene", "Preview one episode's agents, starts and goals before it runs");
  scene->add_option("--scene", args->scene, "Scene file (TOML)")->required()->check(CLI::ExistingFile);
  scene->add_option("--seed", args->seed, "Episode seed")->capture_default_str();
  scene->add_option("--out", args->out, "Output PNG")->required();
  scene->add_option("--size", args->size, "Image size in pixels (default 800x800)")->check(kSizeValidator);
  scene->add_option("--title", args->title, "Title (default: scene name, seed, agent count)");
  scene->callback([args] { run_scene(*args); });

  auto* panel = render->add_subcommand("panel", "Figure 5: one panel per method, expert solid, agent dashed");
  panel->add_option("--scene", args->scene, "Scene file, for obstacles")->check(CLI::ExistingFile);
  panel->add_option("--demos", args->demos, "Expert trajectory CSV")->required()->check(CLI::ExistingFile);
  panel->add_option("--rollout", args->rollouts, "Rollout CSV of one method (repeat per method)")
      ->required()
      ->check(CLI::ExistingFile);
  panel->add_option("--label", args->labels, "Method name per --rollout, in order");
  panel->add_option("--episode", args->episode, "Episode id (default: the first in --demos)");
  panel->add_option("--out", args->out, "Output PNG")->required();
  panel->add_option("--size", args->size, "Figure size (default 560*N x 620)")->check(kSizeValidator);
  panel->add_option("--title", args->title, "Figure title");
  panel->add_option("--expert-label", args->expert_label, "Legend of the --demos layer (default: expert)");
  panel->callback([args] { run_panel(*args); });

  auto* strip = render->add_subcommand("strip", "Figure 6: frames of an episode along time, one row per file");
  strip->add_option("--traj", args->trajs, "Trajectory CSV (repeat for more rows)")
      ->required()
      ->check(CLI::ExistingFile);
  strip->add_option("--label", args->labels, "Row label per --traj");
  strip->add_option("--scene", args->scene, "Scene file, for obstacles")->check(CLI::ExistingFile);
  strip->add_option("--episode", args->episode, "Episode id (default: the first in the file)");
  strip->add_option("--frames", args->frames, "Frames per row")->check(CLI::Range(1, 16))->capture_default_str();
  strip->add_option("--cell", args->cell, "Frame size in pixels")->check(CLI::Range(64, 2048))->capture_default_str();
  strip->add_option("--out", args->out, "Output PNG")->required();
  strip->callback([args] { run_strip(*args); });

  auto* chart = render->add_subcommand("chart", "Figures 3/4: bars of mean with std error bars per metric and method");
  chart->add_option("--csv", args->csv, "CSV with columns method,metric,mean,std")
      ->required()
      ->check(CLI::ExistingFile);
  chart->add_option("--out", args->out, "Output PNG")->required();
  chart->add_option("--size", args->size, "Figure size (default 420*metrics x 520)")->check(kSizeValidator);
  chart->add_option("--title", args->title, "Title (default: the CSV's file name)");
  chart->callback([args] { run_chart(*args); });

  auto* video = render->add_subcommand("video", "H.264 MP4 (or PNG frames) of an episode, interpolated between steps");
  video->add_option("--traj", args->trajs, "Rollout CSV, then optionally its expert CSV")
      ->required()
      ->check(CLI::ExistingFile);
  video->add_option("--label", args->labels, "Legend label per --traj");
  video->add_option("--scene", args->scene, "Scene file, for obstacles and comfort distance")->check(CLI::ExistingFile);
  video->add_option("--episode", args->episode, "Episode id (default: the first in the file)");
  video->add_option("--out", args->out, "Output MP4");
  video->add_option("--fps", args->fps, "Frames per second")->check(CLI::Range(1, 120))->capture_default_str();
  video->add_option("--size", args->size, "Frame size (default 800x800)")->check(kSizeValidator);
  video->add_option("--frames", args->frames_dir, "Write frame_NNNNN.png files into this directory");
  video->add_option("--title", args->title, "Title (default: scene name and episode)");
  video->add_flag("--comfort-rings", args->comfort_rings, "Draw each agent's comfort distance");
  video->callback([args] { run_video(*args); });
}

}  // namespace
CROWDGAIL_COMMAND(80, add_render_commands);
