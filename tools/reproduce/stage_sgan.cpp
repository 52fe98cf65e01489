// Stage 3b of `crowdgail reproduce`: Social-GAN on circle crossing (stages.h; docs/reproduce.md,
// "Social-GAN"). SGAN-20VP-20 is trained on the windows of demos/train.csv (8 observed + 12
// predicted steps of the scene's 0.25 s, Social-GAN's loader rule over each episode) for the
// authors' 200 epochs, without a validation split (the last generator is kept, as their
// evaluate_model.py scores it), then evaluated on the 50 test cases twice: by the paper's
// open-loop protocol and as a receding-horizon policy among the replayed neighbours.
#include <algorithm>
#include <cmath>

#include "learning/sgan/data.h"
#include "learning/sgan/navigate.h"
#include "learning/sgan/train.h"
#include "sim/util/atomic_file.h"
#include "sim/util/errors.h"
#include "tools/reproduce/folder_state.h"
#include "tools/reproduce/stages.h"

namespace cg::reproduce {
namespace {

/// The model's done.json when present and its fields have their types (parse_sgan_done).
std::optional<json> read_sgan_done(const std::string& dir) {
  const auto text = read_text(fs::path(dir) / "done.json");
  return text ? parse_sgan_done(*text) : std::nullopt;
}

/// done.json of a Social-GAN model when it records `iterations` and model.ckpt loads.
bool sgan_done(const std::string& dir, long iterations) {
  const auto j = read_sgan_done(dir);
  if (!j || j->value("iterations", -1L) != iterations) return false;
  try {
    sgan::load_generator(dir + "/model.ckpt");
    return true;
  } catch (const std::exception&) {
    return false;
  }
}

/// Trains (or resumes) the seed's generator on the demonstrations' windows.
void train_sgan_model(Run& run, const std::vector<SganWindow>& windows, int seed, const std::string& dir) {
  sgan::SganTrainRequest r;
  r.out_dir = dir;
  r.pooling = std::string(kSganAlgo) == "sgan-p";
  r.seed = static_cast<std::uint64_t>(seed);
  r.iterations = sgan_iterations(run, windows.size());
  run.commands.push_back("# Social-GAN " + std::string(kSganAlgo) + " seed " + std::to_string(seed) + ": " +
                         std::to_string(windows.size()) + " windows of " + run.rel(run.train_csv) + ", " +
                         std::to_string(r.iterations) + " iterations into " + run.rel(dir) +
                         " (no CLI form: crowdgail train --algo sgan-p reads ETH/UCY folders)");
  if (const auto j = train_social_gan(run, "train social_gan seed " + std::to_string(seed), windows, {}, r))
    run.notes.push_back("Social-GAN (" + std::string(kSganAlgo) + ") seed " + std::to_string(seed) + ": " +
                        std::to_string(windows.size()) + " training windows, " +
                        std::to_string(j->value("iterations", 0L)) + " iterations in " +
                        secs(j->value("wall_seconds", 0.0)));
}

}  // namespace

long sgan_iterations(const Run& run, std::size_t windows) {
  const sgan::SganHyper hyper;
  return std::max(1L, std::lround(std::floor(kSganEpochs * static_cast<double>(windows) / hyper.batch) *
                                  run.opt.budget_scale));
}

std::optional<json> train_social_gan(Run& run, const std::string& name, const std::vector<SganWindow>& train,
                                     const std::vector<SganWindow>& val, sgan::SganTrainRequest r) {
  const std::string dir = r.out_dir;
  r.threads = run.opt.threads;
  r.progress = run.opt.progress;
  stage(
      run, name, [&] { return sgan_done(dir, r.iterations); },
      [&] {
        std::error_code ec;
        r.resume = fs::is_regular_file(fs::path(dir) / "state.ckpt", ec);
        sgan::SganTrainSummary s;
        try {
          s = sgan::train_sgan(train, val, r);
        } catch (const InputError& e) {
          if (!r.resume) throw;
          run.say("could not resume " + dir + " (" + e.what() + "); training from the start");
          r.resume = false;
          s = sgan::train_sgan(train, val, r);
        }
        if (s.interrupted) return;  // checkpoint saved; the next run resumes it
        json j{{"algo", r.pooling ? "sgan-p" : "sgan"}, {"seed", r.seed},
               {"windows", train.size()},               {"iterations", s.iterations},
               {"wall_seconds", s.wall_seconds},        {"resumed", r.resume}};
        if (!val.empty()) j["best_iteration"] = s.best_iteration, j["best_val_ade"] = s.best_val_ade;
        write_file_atomic(dir + "/done.json", j.dump(2) + "\n");
      });
  return sgan_done(dir, r.iterations) ? read_sgan_done(dir) : std::nullopt;
}

void social_gan(Run& run) {
  SganOptions so;  // obs 8, pred 12, skip 1: the authors' loader, on the demonstration episodes
  const std::vector<SganWindow> windows = sgan::trajectory_windows(read_trajectory_csv(run.train_csv), so);
  if (windows.empty()) throw InputError({run.train_csv}, "no Social-GAN window (20 steps with 2 or more agents)");
  for (int seed : run.training_seeds) {
    const std::string dir = model_dir(run, "social_gan", seed);
    train_sgan_model(run, windows, seed, dir);
    if (run.stop()) return;
    sgan::NavOptions nav;
    nav.samples = kEvalRollouts;
    nav.seed = kEvalSeed;
    for (const bool open_loop : {true, false}) {
      EvalRequest r = on_test_cases(run);
      r.key = open_loop ? kSganOpenLoopKey : kSganRecedingKey;
      r.label = open_loop ? kSganOpenLoopLabel : kSganRecedingLabel;
      r.learned = true;
      r.seed = seed;
      r.model = dir;
      r.no_cli = std::string("Social-GAN ") + (open_loop ? "open loop" : "receding horizon") + " on " +
                 run.rel(run.test_csv) + ", " + std::to_string(kEvalRollouts) + " averaged samples, seed " +
                 std::to_string(kEvalSeed) + " (no CLI form; learning/sgan/navigate.h)";
      r.custom = [&run, &r, &dir, nav, open_loop] {
        const sgan::Generator<float> gen = sgan::load_generator(dir + "/model.ckpt");
        if (open_loop) return sgan::evaluate_open_loop(run.scene, run.test, run.test_csv, gen, nav);
        EvalOptions o;
        o.agent_defaults = eval_agent_defaults(run.scene);
        EvalReport rep = evaluate_controller(run.scene, run.test, run.test_csv, r.key,
                                             sgan::receding_horizon_factory(gen, nav), o);
        return rep;
      };
      evaluate(run, run.methods, r);
      if (run.stop()) return;
    }
  }
}

}  // namespace cg::reproduce
