#pragma once
// Goal-conditioned trajectory prediction on the ETH/UCY windows (sim/eval/eth_ucy.h), with the
// TRUE ENDPOINT as the goal: privileged information, as in the "oracle endpoint" rows of
// goal-conditioned predictors (PECNet, Y-Net). Not comparable with Social-GAN's or the
// constant-velocity model's numbers, which see no future (docs/evaluation.md, section 5).
//
// For each scored pedestrian of a window: a Box2D World (dt = 0.4 s) with the pedestrian at
// its last observed position x_{obs_len-1}, driven by the policy toward
// g = true_endpoint(track) at v_pref = PredictionSpeed::of(track) (its observed speed,
// clamped), its observed points x_0 .. x_{obs_len-2} as the history the observation window
// is built from (the policy's clock reads t = k 0.4 s at x_k, so x_{obs_len-1} is at
// (obs_len - 1) 0.4 s); every other pedestrian present at that frame replayed kinematically
// from its recorded positions (held at its last one when its track ends; pedestrians who
// enter later are left out). The rollout is learning/rollout.h's run_task; the predicted
// positions are scored with prediction_errors, as the CVM's.
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "learning/policy.h"
#include "sim/eval/eth_ucy.h"
#include "sim/eval/goal_protocol.h"

namespace cg::learn {

struct PredictionOptions {
  int obs_len = 8;    ///< observed steps (3.2 s)
  int pred_len = 12;  ///< predicted steps at most (4.8 s)
  /// 1: the mean action (deterministic); K > 1: K stochastic rollouts (one policy sample per
  /// step), the best kept by `best`.
  int samples = 1;
  BestOfK best = BestOfK::MinAde;
  std::uint64_t seed = 0;  ///< seed of the samples: trajectory i's sample s draws from task_seed(seed, i K + s).
  int threads = 1;         ///< windows in parallel; results do not depend on it.
  double radius = 0.3;     ///< m: every pedestrian's body (the importer's default).
  PredictionSpeed speed;   ///< v_pref of the predicted pedestrian.
};

/// The predictions of one window's scored tracks: [track][sample] -> pred_len positions (m);
/// after the agent stops at its goal (within `radius`), the stop position repeats.
/// `window.present` must be filled from frame obs_len - 1 (add_present_pedestrians);
/// `first_trajectory` is the index of the window's first track among all scored ones (seeding).
std::vector<std::vector<std::vector<Vec2>>> predict_window(const SganWindow& window, NavPolicy& policy,
                                                           const PredictionOptions& options,
                                                           std::uint64_t first_trajectory);

/// Errors of the policy on one test scene's windows (each with `present` filled), pooled as
/// the CVM's (pool_sample_errors).
SganSceneResult evaluate_policy_prediction(const std::vector<SganWindow>& windows, const NavPolicy& policy,
                                           const PredictionOptions& options, const std::string& scene_name);

/// The goal protocol (sim/eval/goal_protocol.h) with a policy: the pedestrian of case `c` starts
/// at x_{obs_len-1} with its observed points before it as the history window (the policy's clock
/// reads k 0.4 s at x_k), v_pref = c.v_pref, heading for c.goal (privileged) among the replayed
/// others; the mean action (averaged with `ensemble`'s members', RolloutOptions::ensemble); the
/// rollout ends at the goal or after c.max_steps steps. Returns its path in local steps, as
/// run_goal_rule does.
AgentTrajectory run_goal_policy(const Scene& scene, const GoalCase& c, NavPolicy& policy,
                                std::span<NavPolicy> ensemble = {});
/// run_goal_policy on every case and its scores, cases on up to `threads` threads, each with its
/// own copy of the policies (results do not depend on it); rollouts (local steps) to `rollouts`.
std::vector<GoalMetrics> evaluate_goal_policy(const Scene& scene, std::span<const GoalCase> cases,
                                              const NavPolicy& policy, int threads,
                                              std::vector<AgentTrajectory>* rollouts = nullptr,
                                              std::span<const NavPolicy> ensemble = {});

}  // namespace cg::learn
