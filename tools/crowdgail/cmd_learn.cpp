// `crowdgail train` and `crowdgail rollout`: the learner (learning/trainer.h, learning/rollout.h).
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <string>
#include <thread>

#include "learning/config.h"
#include "learning/evaluate.h"
#include "learning/policy.h"
#include "learning/rollout.h"
#include "learning/trainer.h"
#include "sim/util/errors.h"
#include "sim/scene.h"
#include "sim/trajectory.h"
#include "tools/crowdgail/command.h"

namespace {

int default_threads() {
  const unsigned n = std::thread::hardware_concurrency();
  return n == 0 ? 1 : static_cast<int>(n);
}

struct TrainArgs {
  std::string algo, scene, demos, out, config;
  long steps = -1;
  std::uint64_t seed = 1;
  int threads = default_threads();
  bool resume = false, quiet = false;
};

void on_sigint(int) { cg::learn::interrupt_flag().store(true); }

void add_train(CLI::App& app) {
  auto a = std::make_shared<TrainArgs>();
  auto* cmd = app.add_subcommand("train", "Train a policy on expert demonstrations (GAIL/PPO/TRPO, MemoryGAIL, CrowdGAIL, BC)");
  cmd->add_option("--algo", a->algo, "gail-trpo | gail-ppo | gail-ppo-padding | memorygail | crowdgail | bc")
      ->required()
      ->check(CLI::IsMember(cg::learn::algo_names()));
  cmd->add_option("--scene", a->scene, "scene file (scenes/*.toml)")->required();
  cmd->add_option("--demos", a->demos, "demonstration trajectory CSV (crowdgail expert --out)")->required();
  cmd->add_option("--out", a->out, "model directory to write")->required();
  cmd->add_option("--steps", a->steps, "environment (agent-)steps in all (default: the config's)")
      ->check(CLI::Range(0L, 1000000000000L));
  auto* seed = cmd->add_option("--seed", a->seed, "random seed (default 1)");
  cmd->add_option("--threads", a->threads, "rollout threads (results do not depend on it)")->check(CLI::Range(1, 256));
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
      std::fprintf(stderr, "crowdgail train --resume: %s has no checkpoint yet (the run stopped before its first); "
                           "training from the start\n", a->out.c_str());
      r.resume = false;
    }
    r.steps_override = a->steps;
    r.progress = !a->quiet;
    std::signal(SIGINT, on_sigint);
    const cg::learn::TrainSummary s = cg::learn::train(r);
    std::signal(SIGINT, SIG_DFL);
    std::printf("%s: %d iterations, %ld env steps, %.1f s%s; model in %s/model.ckpt\n", a->algo.c_str(), s.iterations,
                s.env_steps, s.wall_seconds, s.interrupted ? " (interrupted, checkpoint saved)" : "", a->out.c_str());
    if (s.interrupted) throw CLI::RuntimeError(130);
  });
}

struct RolloutArgs {
  std::string model, scene, demos, out;
  int rollouts = 0;
  std::uint64_t seed = 0;
  int threads = default_threads();
  bool joint = false;
  bool no_joint = false;
};

void add_rollout(CLI::App& app) {
  auto a = std::make_shared<RolloutArgs>();
  auto* cmd = app.add_subcommand("rollout", "Run a trained policy from each test trajectory's start to its goal");
  cmd->add_option("--model", a->model, "model directory (crowdgail train --out)")->required();
  cmd->add_option("--scene", a->scene, "scene file")->required();
  cmd->add_option("--demos", a->demos, "test trajectory CSV (starts, goals, replayed others)")->required();
  cmd->add_option("--out", a->out, "rollout trajectory CSV to write")->required();
  cmd->add_option("--rollouts", a->rollouts, "average the actions of K stochastic samples per step (default: the mean action)")
      ->check(CLI::Range(0, 1000));
  cmd->add_option("--seed", a->seed, "seed of the stochastic samples");
  cmd->add_option("--threads", a->threads, "threads (results do not depend on it)")->check(CLI::Range(1, 256));
  auto* joint = cmd->add_flag("--joint", a->joint, "run every agent of an episode with the policy at once (default for crowdgail)");
  cmd->add_flag("--no-joint", a->no_joint, "one learned agent per test trajectory, the others replayed (any model)")->excludes(joint);
  cmd->callback([a] {
    const cg::Scene scene = cg::load_scene(a->scene);
    const cg::TrajectorySet demos = cg::read_trajectory_csv(a->demos);
    const cg::learn::NavPolicy policy = cg::learn::NavPolicy::load(a->model + "/model.ckpt");
    cg::learn::PolicyEvalOptions o;
    o.joint = a->joint || (policy.algo() == cg::learn::Algo::CrowdGail && !a->no_joint);
    o.rollouts = a->rollouts;
    o.seed = a->seed;
    o.threads = a->threads;
    const auto eval = cg::learn::evaluate_policy(scene, demos, a->demos, policy, o);
    const bool joint = o.joint;
    const auto& results = eval.results;
    cg::write_trajectory_csv(a->out, eval.report.rollouts);
    int reached = 0, collided = 0, total = 0;
    for (const auto& r : results)
      for (const auto& p : r.paths) reached += p.reached, collided += p.collided, ++total;
    std::printf("%d trajectories (%s): %d reached the goal, %d collided; written to %s\n", total,
                joint ? "joint" : "others replayed", reached, collided, a->out.c_str());
  });
}

void add_learn_commands(CLI::App& app) {
  add_train(app);
  add_rollout(app);
}

}  // namespace
CROWDGAIL_COMMAND(40, add_learn_commands);
