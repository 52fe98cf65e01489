#pragma once
// Step 1 of a GAIL iteration (stable-baselines3's collect_rollouts): the policy's
// stochastic rollouts from every demonstration's start, as one Batch.
#include <span>

#include "learning/config.h"
#include "learning/gail/batch.h"
#include "learning/policy.h"
#include "learning/rollout.h"
#include "sim/scene.h"
#include "sim/trajectory.h"

namespace cg::learn {

/// Runs `demo_tasks` (plus cfg.scene_episodes generated episodes per pass) with `policy`
/// in passes until at least cfg.steps_per_iter samples are in; pass k of `iteration` draws
/// from task_seed(cfg.seed, iteration * 1000 + k). Fills every field up to `penalty`, the
/// normalised `obs`, `finals` and `mirrored`, and the applied `env_act`. Thread-independent.
Batch collect_rollouts(const Scene& scene, const TrajectorySet& demos, std::span<const RolloutTask> demo_tasks,
                       const TrainConfig& cfg, const NavPolicy& policy, int iteration, int threads);

/// Steps 1-2 of a DAgger round (Ross, Gordon & Bagnell 2011): the policy's joint rollouts
/// with the mean action (as at test; nothing ends at a contact) of `demo_tasks` plus
/// cfg.scene_episodes generated episodes drawn from task_seed(cfg.seed ^ 0xDA66E5, round),
/// every decision labelled with ORCA's action (the scene's [orca], radius_margin +
/// cfg.dagger_margin; LearnedPath::expert_actions). Thread-independent.
struct LabelledStates {
  Eigen::MatrixXf raw;     ///< dim x N, the observations as the policy saw them.
  Eigen::MatrixXf labels;  ///< 2 x N, ORCA's actions there (policy frame, units of v_pref).
  int walks = 0, collided = 0, reached = 0;
};
LabelledStates collect_labelled_states(const Scene& scene, const TrajectorySet& demos,
                                       std::span<const RolloutTask> demo_tasks, const TrainConfig& cfg,
                                       const NavPolicy& policy, int round, int threads);

/// The normalised mirror images (learning/observation.h) of raw observations (dim x N).
void normalised_mirror(const NavPolicy& policy, const Eigen::MatrixXf& raw, Eigen::MatrixXf& out);

}  // namespace cg::learn
