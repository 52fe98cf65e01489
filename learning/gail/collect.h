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

/// The normalised mirror images (learning/observation.h) of raw observations (dim x N).
void normalised_mirror(const NavPolicy& policy, const Eigen::MatrixXf& raw, Eigen::MatrixXf& out);

}  // namespace cg::learn
