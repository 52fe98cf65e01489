#pragma once
// Social-GAN on navigation test cases (docs/social_gan.md, "Social-GAN as a navigation
// method"; `crowdgail reproduce`'s circle crossing): a generator trained on trajectory windows
// (data.h, trajectory_windows) evaluated two ways, each labelled in the tables:
//  - the CrowdGAIL paper's protocol, open loop: the first obs_len steps of every agent of a
//    test episode observed, pred_len steps predicted; success when the last predicted
//    position is within the agent's radius of its goal (the paper reports 0.00);
//  - a receding-horizon policy in the World: predict, execute the first predicted step,
//    observe again (the first obs_len - 1 steps follow the demonstration, to fill the
//    observation), among log-replayed neighbours, as every single-agent method is evaluated.
// Social-GAN sees no goal: it continues the motion it observed.
#include <cstdint>

#include "learning/sgan/model.h"
#include "sim/eval/baselines.h"

namespace cg::sgan {

struct NavOptions {
  /// Noise draws per prediction; their predicted displacements are averaged (the paper's 3
  /// averaged stochastic rollouts, as learned policies are evaluated: learning/evaluate.h).
  int samples = 3;
  std::uint64_t seed = 0;
};

/// The paper's open-loop protocol on every (episode, agent) of `test` (each needs a row at
/// steps 0 .. obs_len; InputError naming test_path otherwise). Scored by score_rollout
/// against the demonstration's steps obs_len .. obs_len + pred_len - 1 (ADE/FDE over the
/// predicted horizon); goal_reached (the paper's success) = the last predicted position is
/// within the agent's radius of its goal; outcome Collision when a predicted position overlaps
/// another agent's recorded one at the same step, else Success when some predicted position
/// reaches the goal, else Timeout (not reached within the horizon). Rollouts: the observed
/// steps, then the predicted ones (velocities by finite differences). Deterministic.
EvalReport evaluate_open_loop(const Scene& scene, const TrajectorySet& test, const std::string& test_path,
                              const Generator<float>& generator, const NavOptions& options);

/// The receding-horizon policy for evaluate_controller (sim/eval/baselines.h): each
/// controller owns a copy of the generator. At step t >= obs_len - 1 the pedestrians of the
/// window are the agents active for the last obs_len steps (the evaluated one included); the
/// action is the mean first predicted displacement / (v_pref dt). Noise of (episode, agent,
/// step, sample) from learn::task_seed, so the rollouts do not depend on thread counts.
ControllerFactory receding_horizon_factory(const Generator<float>& generator, const NavOptions& options);

}  // namespace cg::sgan
