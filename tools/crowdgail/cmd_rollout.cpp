// `crowdgail rollout --model MODEL_DIR --scene FILE --demos TEST.csv --out ROLLOUT.csv
//  [--rollouts K] [--seed S] [--threads T] [--joint | --no-joint]`: runs a trained policy from
// each test trajectory's start to its goal (learning/evaluate.h, learning/rollout.h).
#include <cstdio>
#include <memory>
#include <string>

#include "learning/evaluate.h"
#include "learning/policy.h"
#include "sim/scene.h"
#include "sim/trajectory.h"
#include "sim/util/ranks.h"
#include "tools/crowdgail/command.h"

namespace {

struct RolloutOptions {
  std::string model, scene, demos, out;
  int rollouts = 0;
  std::uint64_t seed = 0;
  int threads = cg::cli::default_threads();
  bool joint = false;
  bool no_joint = false;
};

void add_rollout_command(CLI::App& app) {
  auto a = std::make_shared<RolloutOptions>();
  auto* cmd = app.add_subcommand("rollout", "Run a trained policy from each test trajectory's start to its goal");
  cmd->add_option("--model", a->model, "model directory (crowdgail train --out)")->required();
  cmd->add_option("--scene", a->scene, "scene file")->required();
  cmd->add_option("--demos", a->demos, "test trajectory CSV (starts, goals, replayed others)")->required();
  cmd->add_option("--out", a->out, "rollout trajectory CSV to write")->required();
  cmd->add_option("--rollouts", a->rollouts,
                  "average the actions of K stochastic samples per step (default: the mean action)")
      ->check(CLI::Range(0, 1000));
  cmd->add_option("--seed", a->seed, "seed of the stochastic samples");
  cmd->add_option("--threads", a->threads, "threads (results do not depend on it; default: all cores)")
      ->check(CLI::Range(1, 256));
  auto* joint = cmd->add_flag("--joint", a->joint,
                              "run every agent of an episode with the policy at once (default for crowdgail)");
  cmd->add_flag("--no-joint", a->no_joint, "one learned agent per test trajectory, the others replayed (any model)")
      ->excludes(joint);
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
    if (!cg::ranks::is_root()) return;  // under MPI rank 0 writes what one process would
    cg::write_trajectory_csv(a->out, eval.report.rollouts, a->threads);
    int reached = 0, collided = 0, total = 0;
    for (const auto& r : results)
      for (const auto& p : r.paths) reached += p.reached, collided += p.collided, ++total;
    std::printf("%d trajectories (%s): %d reached the goal, %d collided; written to %s\n", total,
                joint ? "joint" : "others replayed", reached, collided, a->out.c_str());
  });
}

}  // namespace
CROWDGAIL_COMMAND(50, add_rollout_command);
