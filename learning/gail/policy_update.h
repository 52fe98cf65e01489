#pragma once
// Steps 5 and 6 of a GAIL iteration: the policy update, PPO-clip (Eq. 4.2; stable-baselines3's
// PPO.train) or TRPO (Schulman et al. 2015), and the value fit; and the behaviour-cloning
// epoch of `bc` and of every variant's warm start.
#include <functional>
#include <vector>

#include <Eigen/Core>

#include "learning/config.h"
#include "learning/demo_buffer.h"
#include "learning/gail/batch.h"
#include "learning/nn/optim.h"
#include "learning/policy.h"

namespace cg::learn {

/// In place: a <- (a - mean a) / (std a + 1e-8), the population std (N >= 2; fewer is left
/// as is). PPO applies it per minibatch, TRPO to the whole batch.
void normalise_advantages(Eigen::RowVectorXf& a);

/// Averages over the update's minibatches (TRPO: of its one step).
struct UpdateStats {
  double policy_loss = 0, value_loss = 0, kl = 0;
};

/// PPO: cfg.epochs passes over the batch in random minibatches of cfg.minibatch, each one
/// Adam step on the clipped surrogate + value loss (b.ret and b.values in the value head's units) (+ the mirror loss, +
/// cfg.bc_coef times the BC loss on as many demo samples drawn from `demo_obs`, the normalised demo buffer, + cfg.dagger_coef
/// times the BC loss toward b.expert_act at the minibatch's own samples). Advantages are normalised per minibatch.
UpdateStats ppo_update(NavPolicy& policy, nn::Adam<float>& adam, const TrainConfig& cfg, const Batch& b,
                       const SequentialDemoBuffer& demos, const Eigen::MatrixXf& demo_obs, nn::Rng& rng);

/// TRPO's policy step: the natural gradient by cfg.cg_iters conjugate-gradient iterations
/// on Fisher-vector products, scaled to the KL radius cfg.max_kl, then a backtracking line
/// search that accepts the first step improving the surrogate within
/// cfg.accept_kl_ratio * max_kl. No acceptable step leaves the policy as it was. Fills
/// policy_loss and kl.
UpdateStats trpo_update(NavPolicy& policy, const TrainConfig& cfg, const Batch& b);

/// The value fit (TRPO's, and every variant's warm-up): `epochs` passes of Adam steps on
/// the value parameters alone (those after the policy's) toward b.ret, which must be in
/// the value head's units. Returns the mean value loss.
double fit_value(NavPolicy& policy, nn::Adam<float>& value_adam, const TrainConfig& cfg, const Batch& b, int epochs,
                 nn::Rng& rng);

/// One behaviour-cloning pass over labelled samples in random minibatches (maximum
/// likelihood of `actions`, + the mirror loss when cfg.mirror_coef > 0): the demo buffer,
/// or the DAgger aggregate. `obs`: dim x N observations, normalised; `actions`: 2 x N, the
/// labels in the policy's frame and unit; `mirror`: the observations' normalised mirror
/// (used only when mirror_coef > 0). Returns the mean negative log-likelihood.
double bc_epoch(NavPolicy& policy, nn::Adam<float>& adam, const TrainConfig& cfg, const Eigen::MatrixXf& obs,
                const Eigen::MatrixXf& actions, const Eigen::MatrixXf& mirror, nn::Rng& rng);
/// The same pass over `samples` samples held elsewhere (the DAgger aggregate's blocks):
/// gather(idx, from, count, obs, actions, mirror) fills one minibatch's columns, mirror only
/// when cfg.mirror_coef > 0. The same minibatches, in the same order, as the overload above.
using BcGather = std::function<void(const std::vector<Eigen::Index>& idx, size_t from, size_t count,
                                    Eigen::MatrixXf& obs, Eigen::MatrixXf& actions, Eigen::MatrixXf& mirror)>;
double bc_epoch(NavPolicy& policy, nn::Adam<float>& adam, const TrainConfig& cfg, Eigen::Index samples,
                const BcGather& gather, nn::Rng& rng);

}  // namespace cg::learn
