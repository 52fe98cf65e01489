// `crowdgail train --algo ALGO --scene FILE --demos TRAIN.csv --out MODEL_DIR [--steps N] [--seed S]
//  [--threads T] [--config CFG.toml] [--resume] [--quiet]`: trains a policy (learning/trainer.h).
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>

#include "learning/config.h"
#include "learning/trainer.h"
#include "sim/util/errors.h"
#include "sim/util/ranks.h"
#include "tools/crowdgail/command.h"

namespace {

struct TrainOptions {
  std::string algo, scene, demos, out, config;
  long steps = -1;
  std::uint64_t seed = 1;
  int threads = cg::cli::default_threads();
  bool resume = false, quiet = false;
};

void add_train_command(CLI::App& app) {
  auto a = std::make_shared<TrainOptions>();
  auto* cmd =
      app.add_subcommand("train", "Train a policy on expert demonstrations (GAIL/PPO/TRPO, MemoryGAIL, CrowdGAIL, BC)");
  cmd->add_option("--algo", a->algo, "gail-trpo | gail-ppo | gail-ppo-padding | memorygail | crowdgail | bc")
      ->required()
      ->check(CLI::IsMember(cg::learn::algo_names()));
  cmd->add_option("--scene", a->scene, "scene file (scenes/*.toml)")->required();
  cmd->add_option("--demos", a->demos, "demonstration trajectory CSV (crowdgail expert --out)")->required();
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
    cg::learn::TrainRequest r;
    r.scene_path = a->scene;
    r.demos_path = a->demos;
    r.out_dir = a->out;
    r.config = cg::learn::default_config(cg::learn::parse_algo(a->algo));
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
