#pragma once
// Evaluating a trained policy exactly as the baselines are evaluated (sim/eval/baselines.h):
// from every test trajectory's start to its goal, scored against the demonstration with
// the same metrics (ADE, FDE, success, collisions, comfort, ...), into the same report.
#include <cstdint>
#include <string>

#include "learning/policy.h"
#include "learning/rollout.h"
#include "sim/eval/baselines.h"

namespace cg::learn {

struct PolicyEvalOptions {
  bool joint = false;      ///< every agent of an episode learned at once (CrowdGAIL's default).
  int rollouts = 0;        ///< K > 0: average K stochastic samples per step; 0: mean action.
  std::uint64_t seed = 0;  ///< seed of the stochastic samples.
  int threads = 1;         ///< results do not depend on it.
};

struct PolicyEval {
  EvalReport report;                ///< metrics and the learned agents' rollouts.
  std::vector<TaskResult> results;  ///< raw rollouts (audit events included).
};

/// Throws InputError (naming demos_path) when the demos' time step is not the scene's.
/// Under MPI the ranks share the rollouts out and rank 0 alone scores them: the other
/// ranks get an empty PolicyEval (collective).
PolicyEval evaluate_policy(const Scene& scene, const TrajectorySet& demos, const std::string& demos_path,
                           const NavPolicy& policy, const PolicyEvalOptions& options);

}  // namespace cg::learn
