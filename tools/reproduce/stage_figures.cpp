// Stage 6 of `crowdgail reproduce`: Figures 3-6 and the social-awareness chart (stages.h).
#include <algorithm>
#include <memory>

#include "render/canvas.h"
#include "render/figure.h"
#include "render/image.h"
#include "sim/audit.h"
#include "sim/util/errors.h"
#include "tools/reproduce/command_line.h"
#include "tools/reproduce/stages.h"

namespace cg::reproduce {
namespace {

/// One trajectory file's chosen episode, with its audit, as the renderer draws it.
struct LoadedLayer {
  TrajectorySet set;
  AuditReport audit;
};

std::unique_ptr<LoadedLayer> load_layer(const std::string& path, int episode, const Scene& scene) {
  auto l = std::make_unique<LoadedLayer>();
  TrajectorySet all = read_trajectory_csv(path);
  l->set.has_group = all.has_group;
  for (auto& t : all.trajectories)
    if (t.episode == episode) l->set.trajectories.push_back(std::move(t));
  if (l->set.trajectories.empty()) throw InputError({path}, "no episode " + std::to_string(episode) + " to draw");
  l->audit = audit_trajectories(l->set, scene.obstacles, scene.comfort_distance);
  return l;
}

render::Layer as_layer(const LoadedLayer& l, const std::string& label, bool dashed) {
  return render::Layer{label, l.set.episode(l.set.trajectories.front().episode), dashed, &l.audit};
}

/// The chosen episode of each file, labelled, as layers the renderer draws (`loaded` owns
/// what `layers` point into).
struct Layers {
  std::vector<std::unique_ptr<LoadedLayer>> loaded;
  std::vector<render::Layer> layers;
};

Layers load_layers(const std::vector<std::string>& files, const std::vector<std::string>& labels, int episode,
                   const Scene& scene, bool dashed) {
  Layers l;
  for (std::size_t i = 0; i < files.size(); ++i) {
    l.loaded.push_back(load_layer(files[i], episode, scene));
    l.layers.push_back(as_layer(*l.loaded.back(), labels[i], dashed));
  }
  return l;
}

/// One canvas for every figure, resized as needed.
class CanvasCache {
 public:
  render::Canvas& get(int w, int h) {
    if (!canvas_) canvas_ = std::make_unique<render::Canvas>(w, h);
    else canvas_->resize(w, h);
    return *canvas_;
  }

 private:
  std::unique_ptr<render::Canvas> canvas_;
};

void chart(Run& run, CanvasCache& canvas, const ChartRequest& r, FigureList& made) {
  run.commands.push_back(command(r));
  const std::string png = run.rel(r.out);
  stage(
      run, "figure " + png, [&] { return png_ok(r.out, {r.csv}); },
      [&] {
        const auto bars = render::read_chart_csv(r.csv);
        int metrics = 0;
        std::vector<std::string> seen;
        for (const auto& b : bars)
          if (std::find(seen.begin(), seen.end(), b.metric) == seen.end()) seen.push_back(b.metric), ++metrics;
        render::FigureOptions o;
        o.width = std::max(600, 420 * metrics);
        o.height = 520;
        o.title = r.title;
        render::Image img;
        render::draw_chart(canvas.get(o.width, o.height), bars, o, img);
        render::write_png(r.out, img, render::PngSpeed::Small);
      });
  made.emplace_back(png, r.title);
}

void panel(Run& run, CanvasCache& canvas, const PanelRequest& r, const std::string& caption, FigureList& made) {
  run.commands.push_back(command(r));
  std::vector<fs::path> inputs(r.rollouts.begin(), r.rollouts.end());
  inputs.emplace_back(r.demos_path);
  const std::string png = run.rel(r.out);
  stage(
      run, "figure " + png, [&] { return png_ok(r.out, inputs); },
      [&] {
        const Scene scene = load_scene(r.scene_path);
        const auto expert = load_layer(r.demos_path, r.episode, scene);
        const Layers methods = load_layers(r.rollouts, r.labels, r.episode, scene, true);
        render::FigureOptions o;
        o.width = 560 * static_cast<int>(methods.layers.size());
        o.height = 620;
        o.title = r.title;
        render::Image img;
        render::draw_panels(canvas.get(o.width, o.height), &scene, as_layer(*expert, r.expert_label, false),
                            methods.layers, o, img);
        render::write_png(r.out, img, render::PngSpeed::Small);
      });
  made.emplace_back(png, caption);
}

void strip(Run& run, CanvasCache& canvas, const StripRequest& r, const std::string& caption, FigureList& made) {
  run.commands.push_back(command(r));
  const std::string png = run.rel(r.out);
  stage(
      run, "figure " + png,
      [&] {
        return png_ok(r.out, {r.trajs.begin(), r.trajs.end()});
      },
      [&] {
        const Layers rows = load_layers(r.trajs, r.labels, r.episode, run.scene, false);
        render::Image img;
        render::draw_strip(canvas.get(r.frames * r.cell, static_cast<int>(rows.layers.size()) * r.cell), &run.scene,
                           rows.layers, r.frames, r.cell, img);
        render::write_png(r.out, img, render::PngSpeed::Small);
      });
  made.emplace_back(png, caption);
}

/// The human-likeness stage's ADE chart and, per scene, a few pedestrians' real (solid) and
/// simulated (dashed) tracks, one panel per figure method.
void human_figures(Run& run, CanvasCache& canvas, FigureList& made) {
  if (run.human.empty()) return;
  chart(run, canvas,
        {run.path("human_ade.csv"), run.path("human_ade.png"),
         "Human-likeness: ADE (m) per held-out scene, goal protocol (goal privileged)"},
        made);
  for (const HumanScene& h : run.human) {
    const fs::path tracks = run.dir / "human" / h.scene / "tracks";
    const auto truth = read_trajectories(tracks / "truth.csv");
    if (!truth || truth->trajectories.empty()) continue;
    PanelRequest p;
    p.scene_path = run.path("scenes/eth_ucy_open.toml");
    p.demos_path = (tracks / "truth.csv").string();
    p.expert_label = "real";
    p.episode = truth->trajectories.front().episode;
    for (const std::string& key : kHumanFigureKeys) {
      std::error_code ec;
      if (!fs::is_regular_file(tracks / (key + ".csv"), ec)) continue;
      p.rollouts.push_back((tracks / (key + ".csv")).string());
      p.labels.push_back(human_label(key) + (key == kHumanChosenKey ? " (" + human_label(h.chosen) + ")" : ""));
    }
    p.title = h.scene + ": real (solid) vs simulated (dashed), " + std::to_string(truth->trajectories.size()) +
              " test pedestrians, goal protocol";
    p.out = run.path("human_tracks_" + h.scene + ".png");
    panel(run, canvas, p, "Human-likeness, " + h.scene + ": real (solid) vs simulated (dashed) tracks", made);
  }
}

}  // namespace

std::string command(const ChartRequest& r) {
  return CommandLine("crowdgail render chart").opt("--csv", r.csv).opt("--out", r.out).opt("--title", r.title).str();
}

std::string command(const PanelRequest& r) {
  CommandLine c("crowdgail render panel");
  c.opt("--scene", r.scene_path).opt("--demos", r.demos_path).opt_int("--episode", r.episode);
  for (std::size_t i = 0; i < r.rollouts.size(); ++i) c.opt("--rollout", r.rollouts[i]).opt("--label", r.labels[i]);
  if (r.expert_label != "expert") c.opt("--expert-label", r.expert_label);
  return c.opt("--title", r.title).opt("--out", r.out).str();
}

std::string command(const StripRequest& r) {
  CommandLine c("crowdgail render strip");
  c.opt("--scene", r.scene_path);
  for (std::size_t i = 0; i < r.trajs.size(); ++i) c.opt("--traj", r.trajs[i]).opt("--label", r.labels[i]);
  return c.opt_int("--episode", r.episode)
      .opt_int("--frames", r.frames)
      .opt_int("--cell", r.cell)
      .opt("--out", r.out)
      .str();
}

void figures(Run& run, FigureList& made) {
  const std::string seed = "seed_" + std::to_string(run.training_seeds.front());
  const int episode = kTestFirstSeed;
  CanvasCache canvas;
  chart(
      run, canvas,
      {run.path("figure3.csv"), run.path("figure3.png"), "Figure 3: ADE / FDE (m), GAIL-TRPO vs GAIL-PPO vs baselines"},
      made);
  chart(run, canvas,
        {run.path("figure4.csv"), run.path("figure4.png"),
         "Figure 4: ablation, MemoryGAIL vs GAIL-PPO-Padding vs GAIL-PPO"},
        made);
  chart(run, canvas,
        {run.path("social.csv"), run.path("social.png"), "Social awareness: CrowdGAIL with vs without neighbours"},
        made);

  // Figure 5: the expert against each learned method on the first test episode.
  PanelRequest f5;
  f5.scene_path = run.scene_path;
  f5.demos_path = run.test_csv;
  f5.episode = episode;
  for (const Variant& v : variants()) {
    if (std::string(v.algo) == "bc") continue;
    f5.rollouts.push_back(eval_files(run.dir / "eval" / v.algo, seed).rollout);
    f5.labels.push_back(v.label);
  }
  f5.title = "Figure 5: expert (solid) vs learned (dashed), test episode " + std::to_string(episode) +
             ", training seed " + std::to_string(run.training_seeds.front());
  f5.out = run.path("figure5.png");
  panel(run, canvas, f5, "Figure 5: expert vs each method, test episode " + std::to_string(episode), made);
  human_figures(run, canvas, made);

  // Figure 6: without (MemoryGAIL --joint) and with (CrowdGAIL) social awareness.
  StripRequest f6;
  f6.scene_path = run.scene_path;
  f6.trajs = {eval_files(run.dir / "eval" / "memorygail_joint", seed).rollout,
              eval_files(run.dir / "eval" / "crowdgail", seed).rollout};
  f6.labels = {"without (MemoryGAIL --joint)", "with (CrowdGAIL)"};
  f6.episode = episode;
  f6.out = run.path("figure6.png");
  strip(run, canvas, f6,
        "Figure 6: joint rollouts without and with neighbours, test episode " + std::to_string(episode), made);
}

}  // namespace cg::reproduce
