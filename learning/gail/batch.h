#pragma once
// One GAIL iteration's samples: what collect_rollouts gathers, the discriminator scores,
// GAE annotates and the policy update consumes (learning/trainer.cpp runs the steps).
#include <vector>

#include <Eigen/Core>

#include "learning/gail/gae.h"

namespace cg::learn {

/// N samples of P paths; dim = the observation size (ObsSpec::dim()).
struct Batch {
  Eigen::MatrixXf raw;                            ///< dim x N, observations as observed.
  Eigen::MatrixXf obs;                            ///< dim x N, normalised by the policy's running normaliser.
  Eigen::MatrixXf act;                            ///< 2 x N, actions as sampled (what log pi was taken of).
  Eigen::MatrixXf env_act;                        ///< 2 x N, the actions as the World applied them (LearnedPath::applied).
  Eigen::MatrixXf finals;                         ///< dim x P, normalised observation after each path's last step.
  Eigen::MatrixXf mirrored;                       ///< dim x N, normalised mirror of raw (only when mirror_coef > 0).
  Eigen::MatrixXf expert_act;                     ///< 2 x N, ORCA's action at each sample (only when dagger_coef > 0).
  Eigen::RowVectorXf logp, values, penalty;       ///< N: log pi(a|s), V(s) at sampling time; social penalty (>= 0).
  Eigen::RowVectorXf rewards;                     ///< N: discriminator reward minus the penalty.
  Eigen::RowVectorXf adv, ret;                    ///< N: GAE advantages and value targets.
  Eigen::RowVectorXf final_values;                ///< P: V of `finals`.
  std::vector<PathSpan> paths;                    ///< P, in task order (more than `walks` when contacts cut returns).
  int walks = 0;                                  ///< learned agents' episodes, one per LearnedPath.
  int reached = 0, collided = 0, goal_paths = 0;  ///< walks that reached / collided / ended at the goal.
  Eigen::Index size() const { return act.cols(); }
};

}  // namespace cg::learn
