#pragma once
// Steps 2 and 3 of a GAIL iteration: the discriminator update (Eq. 4.1) on expert vs policy
// (observation, action) pairs, with DAC's absorbing samples (Kostrikov et al. 2019), and
// the rewards it gives the policy.
#include <Eigen/Core>

#include "learning/config.h"
#include "learning/demo_buffer.h"
#include "learning/gail/batch.h"
#include "learning/nn/models.h"
#include "learning/nn/optim.h"

namespace cg::learn {

/// The discriminator's layout for `cfg`. Its input rows: [state (state_dim, less the
/// neighbour rows when cfg.disc_neighbours is false); absorbing flag (1, when
/// cfg.absorbing); window; action (2)]; an absorbing sample is all zeros with the flag set.
nn::DiscriminatorDef disc_def(const TrainConfig& cfg);

/// cfg.disc_updates passes over the batch's policy samples in minibatches of cfg.disc_batch
/// policy and as many expert samples, each drawn uniformly from its pool (the samples, plus
/// one absorbing sample per goal ending when cfg.absorbing). Expert = 1, policy = 0.
/// `demo_obs`: the demo buffer's observations, normalised (dim x demos.size()).
/// Returns the last minibatch's statistics.
nn::DiscStats update_discriminator(nn::Discriminator<float>& disc, nn::Adam<float>& adam, const TrainConfig& cfg,
                                   const SequentialDemoBuffer& demos, const Eigen::MatrixXf& demo_obs, const Batch& b,
                                   nn::Rng& rng);

/// b.rewards(k) = reward(D(obs_k, env_act_k)) - penalty_k, the reward of cfg.reward.
void compute_rewards(nn::Discriminator<float>& disc, const TrainConfig& cfg, Batch& b);

/// The value of DAC's absorbing state, reward(D(absorbing)) / (1 - gamma): what a path that
/// reached its goal would collect forever after; 0 without cfg.absorbing.
float absorbing_state_value(nn::Discriminator<float>& disc, const TrainConfig& cfg);

}  // namespace cg::learn
