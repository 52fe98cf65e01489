// Stage 4 of `crowdgail reproduce`: goal-conditioned navigation among real pedestrians on
// ETH/UCY, the baselines and the trained policies zero-shot (stages.h).
#include "sim/eval/baselines.h"
#include "sim/eval/eth_ucy.h"
#include "sim/util/atomic_file.h"
#include "sim/util/errors.h"
#include "tools/reproduce/command_line.h"
#include "tools/reproduce/stages.h"

namespace cg::reproduce {
namespace {

/// Imports the test recording and keeps its first `windows` episodes with >= 2 pedestrians.
void import_test_windows(Run& run, const ImportRequest& r, const std::string& csv, int windows) {
  const fs::path folder = fs::path(csv).parent_path();
  run.commands.push_back(command(r));
  run.commands.push_back("# " + run.rel(csv) + " = the first " + std::to_string(windows) +
                         " episodes of imported.csv with at least 2 pedestrians");
  stage(
      run, "eth_ucy import",
      [&] {
        const auto info = read_json(folder / "import.json");
        const auto set = read_trajectories(csv);
        // import.json may have been edited: a field of another type means the stage is redone.
        return info && set && int_field(*info, "windows_requested") == windows &&
               int_field(*info, "episodes") == static_cast<long long>(set->episodes().size()) &&
               read_trajectories(r.out) && !set->trajectories.empty();
      },
      [&] {
        std::vector<EthUcyFile> files;
        for (const auto& f : eth_ucy_files(r.source)) files.push_back(read_eth_ucy(f));
        ImportOptions io;
        io.window = r.window;
        io.radius = r.radius;
        const ImportResult imported = import_eth_ucy(files, io);
        fs::create_directories(folder);
        write_trajectory_csv(r.out, imported.set);
        TrajectorySet kept;
        kept.has_group = imported.set.has_group;
        int taken = 0;
        for (int ep : imported.set.episodes()) {
          const auto members = imported.set.episode(ep);
          if (members.size() < 2) continue;
          if (taken++ == windows) break;
          for (const auto* t : members) kept.trajectories.push_back(*t);
        }
        write_trajectory_csv(csv, kept);
        write_file_atomic((folder / "import.json").string(),
                          json{{"windows_requested", windows},
                               {"episodes", static_cast<int>(kept.episodes().size())},
                               {"imported_episodes", static_cast<int>(imported.set.episodes().size())},
                               {"source", r.source}}
                                  .dump(2) +
                              "\n");
      });
}

}  // namespace

std::string eth_ucy_dataset(const Run& run) {
  if (run.opt.no_eth_ucy) return {};
  if (!run.opt.eth_ucy.empty()) {
    std::error_code ec;
    if (!fs::is_directory(fs::path(run.opt.eth_ucy) / kEthTestScene / "test", ec))
      throw InputError({run.opt.eth_ucy}, std::string("no ") + kEthTestScene +
                                              "/test/ folder here; --eth-ucy takes the dataset folder holding eth, "
                                              "hotel, univ, zara1, zara2 (Social-GAN's layout)");
    return run.opt.eth_ucy;
  }
  return default_eth_ucy_dataset();
}

std::string command(const ImportRequest& r) {
  return CommandLine("crowdgail import eth-ucy")
      .arg(r.source)
      .opt("--out", r.out)
      .opt_real("--window", r.window)
      .opt_real("--radius", r.radius)
      .str();
}

void eth_ucy(Run& run) {
  const std::string dataset = eth_ucy_dataset(run);
  if (dataset.empty()) {
    run.notes.push_back(run.opt.no_eth_ucy
                            ? "ETH/UCY: skipped (--no-eth-ucy)."
                            : std::string("ETH/UCY: dataset not found (") + kDefaultEthUcyText + "); stage skipped.");
    return;
  }
  const std::string scene_src = find_scene_file("eth_ucy_open.toml");
  if (scene_src.empty()) {
    run.notes.push_back("ETH/UCY: scenes/eth_ucy_open.toml not found next to the program; stage skipped.");
    return;
  }
  const std::string scene_path = copy_scene(run, scene_src);
  const Scene scene = load_scene(scene_path);
  const fs::path folder = run.dir / "eth_ucy";
  ImportRequest import;
  import.source = (fs::path(dataset) / kEthTestScene / "test").string();
  import.out = (folder / "imported.csv").string();
  const std::string csv = (folder / "test.csv").string();
  const int windows = run.opt.eth_windows > 0 ? run.opt.eth_windows
                      : run.opt.quick         ? kEthWindowsQuick
                                              : kEthWindowsFull;
  import_test_windows(run, import, csv, windows);
  if (run.stop()) return;
  const auto test = read_trajectories(csv);
  if (!test) return;
  int late = 0;
  for (const auto& t : test->trajectories) late += !t.points.empty() && t.points.front().step > 0;
  run.eth_info = {
      {"dataset", dataset},     {"test_scene", kEthTestScene},         {"window_s", kEthWindow},
      {"radius_m", kEthRadius}, {"episodes", test->episodes().size()}, {"trajectories", test->trajectories.size()},
      {"entering_late", late},  {"scene", run.rel(scene_path)}};
  EvalRequest on_eth;
  on_eth.scene_path = scene_path;
  on_eth.scene = &scene;
  on_eth.demos_path = csv;
  on_eth.demos = &*test;
  on_eth.folder = folder / "eval";
  on_eth.threads = run.opt.threads;
  on_eth.stage_prefix = "eth_ucy ";
  for (const std::string& b : baseline_names()) {
    EvalRequest r = on_eth;
    r.key = r.baseline = b;
    r.label = label_of_baseline(b);
    evaluate(run, run.eth, r);
    if (run.stop()) return;
  }
  // The trained policies, zero-shot: trained on circle crossing at 0.25 s, run here among
  // replayed real people at 0.4 s (each pedestrian learned alone, the others replayed).
  for (const char* algo : {"memorygail", "crowdgail"})
    for (int seed : run.training_seeds) {
      EvalRequest r = on_eth;
      r.key = algo;
      r.label = find_variant(algo)->label;
      r.learned = true;
      r.seed = seed;
      r.model = model_dir(run, algo, seed);
      evaluate(run, run.eth, r);
      if (run.stop()) return;
    }
}

}  // namespace cg::reproduce
