// `crowdgail reproduce`: the set-up, then the stages in order (reproduce.h, stages.h,
// docs/reproduce.md).
#include <cmath>
#include <optional>
#include <string>
#include <system_error>

#include "sim/util/atomic_file.h"
#include "sim/util/errors.h"
#include "sim/util/ranks.h"
#include "tools/reproduce/command_line.h"
#include "tools/reproduce/folder_state.h"
#include "tools/reproduce/stages.h"

namespace cg::reproduce {
namespace {

/// DIR/plan.json: the protocol of this folder's run; a resumed run must match it.
void write_plan(Run& run) {
  const fs::path p = run.dir / "plan.json";
  const std::string mode = run.opt.quick ? "quick" : "full";
  if (const auto text = read_text(p)) {
    const Plan old = parse_plan(*text, p.string());  // type-checked: the file may have been edited
    if (old.mode != mode || old.budget_scale != run.opt.budget_scale)
      throw InputError({p.string()}, "this folder holds a " + old.mode + " run with budget scale " +
                                         json(old.budget_scale).dump() +
                                         "; resume it with the same flags or give another --out");
  }
  json j{{"mode", mode},
         {"budget_scale", run.opt.budget_scale},
         {"scene", run.rel(run.scene_path)},
         {"demonstration_seeds", {kTrainFirstSeed, kTrainFirstSeed + kEpisodes - 1}},
         {"test_seeds", {kTestFirstSeed, kTestFirstSeed + kEpisodes - 1}},
         {"training_seeds", run.training_seeds},
         {"eval_rollouts", kEvalRollouts},
         {"eval_seed", kEvalSeed},
         {"threads", run.opt.threads}};
  write_file_atomic(p.string(), j.dump(2) + "\n");
}

/// Prints (and notes in the report) what the run is expected to take on 2 idle cores, stage
/// group by group, before the first training: every stage's figure, done or not (a resumed run
/// reuses what is done, so it takes less).
void say_plan(Run& run) {
  const double seeds = static_cast<double>(run.training_seeds.size());
  const double sgan_circle = kSganCircleSeconds * run.opt.budget_scale;
  double circle = sgan_circle * seeds;
  std::string each;
  for (const Variant& v : variants()) {
    circle += v.expected_seconds * run.opt.budget_scale * seeds;
    each += std::string(each.empty() ? "" : ", ") + v.algo + " " + secs(v.expected_seconds * run.opt.budget_scale);
  }
  const double human = human_expected_seconds(run), sgan = sgan_eth_expected_seconds(run);
  const std::string line = "expected wall time on 2 idle cores about " + secs(circle + human + sgan) +
                           ": circle-crossing trainings " + secs(circle) + " (" + std::to_string(variants().size()) +
                           " variants and Social-GAN x " + std::to_string(run.training_seeds.size()) +
                           " seed(s), each " + each + ", social_gan " + secs(sgan_circle) + "), human-likeness " +
                           secs(human) + ", Social-GAN on ETH/UCY " + secs(sgan) +
                           "; evaluations and figures under a minute; stages already done are reused";
  run.say(line);
  run.notes.push_back("Plan: " + line + ".");
}

/// Every variant at every training seed.
void train_all(Run& run) {
  for (const Variant& v : variants())
    for (int seed : run.training_seeds) {
      if (run.stop()) return;
      train_model(run, v, seed);
    }
}

/// One sharing pass of `stages` over the ranks of an MPI job (stage() in Run::sharing
/// mode): each rank runs its stages alone (their rollouts stay on it), and every rank
/// learns the wall times of all of them (collective).
void share_out(Run& run, void (*stages)(Run&)) {
  Run mine = run;
  mine.sharing = {true, ranks::rank(), ranks::size(), 0};
  {
    const ranks::Alone alone;
    stages(mine);
  }
  for (const std::string& part : ranks::gather(json(mine.ran_here).dump())) {
    const json times = json::parse(part);  // {stage: seconds}
    for (const auto& [name, seconds] : times.items()) run.ran_elsewhere[name] = seconds.get<double>();
  }
}

}  // namespace

std::string copy_scene(Run& run, const std::string& from) {
  const std::string to = run.path("scenes/" + fs::path(from).filename().string());
  const std::string text = read_file(from);
  parse_scene(text, from);  // reject a bad scene at its own path
  fs::create_directories(run.dir / "scenes");
  if (read_text(to) != text) write_file_atomic(to, text);
  return to;
}

std::string command_line(const Options& o) {
  CommandLine c("crowdgail reproduce");
  c.opt("--out", o.out).flag("--quick", o.quick);
  if (o.seeds > 0) c.opt_int("--seeds", o.seeds);
  c.opt_int("--threads", o.threads);
  if (!o.scene.empty()) c.opt("--scene", o.scene);
  if (!o.eth_ucy.empty()) c.opt("--eth-ucy", o.eth_ucy);
  c.flag("--no-eth-ucy", o.no_eth_ucy);
  if (o.budget_scale != 1.0) c.opt_real("--budget-scale", o.budget_scale);
  if (o.eth_windows > 0) c.opt_int("--eth-windows", o.eth_windows);
  return c.str();
}

bool run(const Options& options) {
  if (options.out.empty()) throw InputError({"--out"}, "required: the folder to write the reproduction into");
  if (!(options.budget_scale > 0) || !std::isfinite(options.budget_scale))
    throw InputError({"--budget-scale"}, "must be a finite number > 0");
  if (options.threads < 1) throw InputError({"--threads"}, "must be at least 1");
  if (options.seeds < 0) throw InputError({"--seeds"}, "must be at least 1");
  const std::string scene_src = options.scene.empty() ? find_scene_file("circle_crossing.toml") : options.scene;
  if (scene_src.empty())
    throw InputError({"--scene"}, "scenes/circle_crossing.toml not found in the current folder or next to the "
                                  "program; give --scene FILE");
  {
    std::error_code ec;
    if (!fs::is_regular_file(scene_src, ec)) throw InputError({scene_src}, "no such scene file");
  }
  // Under MPI (docs/scaling.md) rank 0 holds the folder and makes the demonstrations; the
  // ranks then share out the trainings and the evaluations, and rank 0 alone goes on.
  const bool root = ranks::is_root();
  std::optional<FolderLock> lock;  // one run per folder at a time
  if (root) {
    std::error_code ec;
    fs::create_directories(options.out, ec);
    if (ec) throw InputError({options.out}, "cannot create the output folder: " + ec.message());
    lock.emplace(options.out);
    // Temporary files of writes a killed run never committed (NAME.tmp.PID of dead PIDs).
    remove_stale_temporaries(options.out, /*recursive=*/true);
  }

  Run run(options);
  const int k = options.seeds > 0 ? options.seeds : options.quick ? 1 : 3;
  for (int s = 1; s <= k; ++s) run.training_seeds.push_back(s);
  run.train_csv = run.path("demos/train.csv");
  run.test_csv = run.path("demos/test.csv");
  if (root) {
    const ranks::Alone alone;
    run.scene_path = copy_scene(run, scene_src);
    run.scene = load_scene(run.scene_path);
    write_plan(run);
    fs::create_directories(run.dir / "demos");
    auto demos = [&](const std::string& name, const std::string& csv, int first) {
      DemoRequest d;
      d.scene_path = run.scene_path;
      d.first_seed = first;
      d.out = csv;
      d.json = csv.substr(0, csv.size() - 4) + ".json";  // demos/train.json beside demos/train.csv
      d.threads = run.opt.threads;
      demonstrations(run, name, d);
    };
    demos("demonstrations train", run.train_csv, kTrainFirstSeed);
    demos("demonstrations test", run.test_csv, kTestFirstSeed);
    say_plan(run);
  }
  ranks::barrier();  // the other ranks wait for the demonstrations
  if (!root) {
    run.scene_path = run.path("scenes/" + fs::path(scene_src).filename().string());
    run.scene = load_scene(run.scene_path);
  }
  run.test = read_trajectory_csv(run.test_csv);
  if (ranks::size() > 1) {
    share_out(run, train_all);
    if (!run.stop()) share_out(run, evaluate_all);
    if (!root) return true;
  }

  const ranks::Alone alone;  // rank 0 walks every stage; those shared out are reused
  train_all(run);
  if (run.stop()) return false;
  evaluate_all(run);
  if (run.stop()) return false;
  social_gan(run);
  if (run.stop()) return false;
  eth_ucy(run);
  if (run.stop()) return false;
  human_likeness(run);
  if (run.stop()) return false;
  social_gan_eth_ucy(run);
  if (run.stop()) return false;
  const Tables tables = write_tables(run);
  FigureList figs;
  try {
    figures(run, figs);
  } catch (const std::exception& e) {
    run.notes.push_back(std::string("figures not drawn: ") + e.what());
    run.say(std::string("figures not drawn: ") + e.what());
  }
  write_report(run, tables, figs);
  run.say("report: " + run.path("report.md"));
  return true;
}

}  // namespace cg::reproduce
