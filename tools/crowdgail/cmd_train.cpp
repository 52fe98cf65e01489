// `crowdgail train --algo ALGO --scene FILE --demos TRAIN.csv --out MODEL_DIR [--steps N] [--seed S]
//  [--threads T] [--config CFG.toml] [--resume] [--quiet]`: trains a policy (learning/trainer.h);
// `crowdgail train --algo sgan|sgan-p --dataset DIR/<scene> --out MODEL_DIR [--iterations N] ...`:
// Social-GAN on an ETH/UCY split (learning/sgan/train.h).
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>

#include "learning/config.h"
#include "learning/demo_buffer.h"
#include "learning/trainer.h"
#include "sim/scene.h"
#include "sim/trajectory.h"
#include "sim/util/errors.h"
#include "sim/util/ranks.h"
#include "tools/crowdgail/command.h"
#include "tools/crowdgail/sgan_cli.h"

namespace {

struct TrainOptions {
  std::string algo, scene, demos, out, config, dataset;
  long steps = -1, iterations = -1;
  std::uint64_t seed = 1;
  int threads = cg::cli::default_threads();
  bool resume = false, quiet = false;
};

void add_train_command(CLI::App& app) {
  auto a = std::make_shared<TrainOptions>();
  auto* cmd =
      app.add_subcommand("train", "Train a policy on expert demonstrations (GAIL/PPO/TRPO, MemoryGAIL, CrowdGAIL, BC)");
  std::vector<std::string> algos = cg::learn::algo_names();
  algos.insert(algos.end(), {"sgan", "sgan-p"});
  cmd->add_option("--algo", a->algo,
                  "gail-trpo | gail-ppo | gail-ppo-padding | memorygail | crowdgail | bc | sgan | sgan-p "
                  "(Social-GAN SGAN-20V-20 / SGAN-20VP-20)")
      ->required()
      ->check(CLI::IsMember(algos));
  cmd->add_option("--scene", a->scene, "scene file (scenes/*.toml); not with sgan");
  cmd->add_option("--demos", a->demos, "demonstration trajectory CSV (crowdgail expert --out); not with sgan");
  cmd->add_option("--dataset", a->dataset, "sgan: one ETH/UCY scene folder with train/ and val/ (assets/eth_ucy/zara1)");
  cmd->add_option("--iterations", a->iterations, "sgan: iterations in all (default: 200 epochs, int(200 windows / 64))")
      ->check(CLI::Range(0L, 100000000L));
  cmd->add_option("--out", a->out, "model directory to write")->required();
  cmd->add_option("--steps", a->steps, "environment (agent-)steps in all (default: the config's)")
      ->check(CLI::Range(0L, 1000000000000L));
  auto* seed = cmd->add_option("--seed", a->seed, "random seed (default 1)");
  cmd->add_option("--threads", a->threads, "rollout threads (results do not depend on it; default: all cores)")
      ->check(CLI::Range(1, 256));
  cmd->add_option("--config", a->config, "TOML file of hyper-parameters over the algorithm's defaults");
  cmd->add_flag("--resume", a->resume, "continue the run saved in --out");
  cmd->add_flag("--quiet", a->quiet, "no progress line");
  cmd->callback([a, seed] {
    const bool sgan = a->algo == "sgan" || a->algo == "sgan-p";
    if (sgan) {
      if (a->dataset.empty()) throw cg::InputError({"--dataset"}, "required with --algo " + a->algo);
      if (!a->scene.empty() || !a->demos.empty() || !a->config.empty() || a->steps >= 0)
        throw cg::InputError({"--algo " + a->algo}, "takes --dataset (and --iterations), not --scene/--demos/--config/--steps");
      cg::cli::run_sgan_train({a->algo, a->dataset, a->out, a->seed, a->threads, a->resume, a->quiet, a->iterations});
      return;
    }
    if (a->scene.empty() || a->demos.empty())
      throw cg::InputError({"--algo " + a->algo}, "--scene and --demos are required");
    if (!a->dataset.empty() || a->iterations >= 0)
      throw cg::InputError({"--dataset"}, "--dataset and --iterations are for --algo sgan|sgan-p");
    cg::learn::TrainRequest r;
    r.scene_path = a->scene;
    r.demos_path = a->demos;
    r.out_dir = a->out;
    // The defaults adapt to the scene (a recording's people at 0.4 s, or generated agents)
    // and to demonstrations of people on a scene with generators (no DAgger teacher for
    // them: learn::without_teacher); --config overrides them.
    r.scene = std::make_shared<const cg::Scene>(cg::load_scene(a->scene));  // train() reuses what is read here
    r.config = cg::learn::default_config(cg::learn::parse_algo(a->algo), *r.scene);
    if (r.config.dagger_rounds > 0) {
      r.demos = std::make_shared<const cg::TrajectorySet>(cg::read_trajectory_csv(a->demos));
      if (cg::learn::recorded_people(*r.scene, *r.demos)) cg::learn::without_teacher(r.config);
    }
    if (!a->config.empty()) cg::learn::apply_config_file(a->config, r.config);
    r.config.algo = cg::learn::parse_algo(a->algo);
    if (seed->count() > 0 || a->config.empty()) r.config.seed = a->seed;
    r.threads = a->threads;
    r.resume = a->resume;
    // Killed before its first checkpoint, a run has nothing to resume: "rerun the same
    // command with --resume" still works, from the start.
    std::error_code ec;
    if (r.resume && !std::filesystem::is_regular_file(std::filesystem::path(a->out) / "state.ckpt", ec)) {
      std::fprintf(stderr,
                   "crowdgail train --resume: %s has no checkpoint yet (the run stopped before its first); "
                   "training from the start\n",
                   a->out.c_str());
      r.resume = false;
    }
    r.steps_override = a->steps;
    r.progress = !a->quiet && cg::ranks::is_root();  // one progress line per MPI job
    cg::learn::TrainSummary s;
    {
      const cg::cli::SigintScope sigint;
      s = cg::learn::train(r);
    }
    std::printf("%s: %d iterations, %ld env steps, %.1f s%s; model in %s/model.ckpt\n", a->algo.c_str(), s.iterations,
                s.env_steps, s.wall_seconds, s.interrupted ? " (interrupted, checkpoint saved)" : "", a->out.c_str());
    if (s.interrupted) throw CLI::RuntimeError(130);
  });
}

}  // namespace
CROWDGAIL_COMMAND(40, add_train_command);
