#include "learning/gail/discriminator.h"

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "learning/gail/data_parallel.h"

namespace cg::learn {
namespace {

using Mat = Eigen::MatrixXf;

/// Where the discriminator's input rows come from (disc_def's layout): the observation's own
/// tuple, its neighbour rows of stage 3 unless cfg.disc_neighbours is false, the absorbing
/// flag (cfg.absorbing), the window, the action.
struct DiscRows {
  int own = 0;         ///< the observation's state rows before the neighbours
  int neighbours = 0;  ///< the observation's neighbour rows (stage 3)
  int window = 0;      ///< the observation's window rows
  bool keep_neighbours = true, absorbing = false;
  /// The discriminator's state rows: the absorbing flag's row.
  int state() const { return own + (keep_neighbours ? neighbours : 0); }
};

DiscRows disc_rows(const TrainConfig& cfg) {
  const ObsSpec spec = cfg.obs_spec();
  const int neighbours = spec.stage == 3 ? spec.neighbour_dim() * spec.neighbours : 0;
  return {spec.state_dim() - neighbours, neighbours, spec.window_len() * ObsSpec::kTuple, cfg.disc_neighbours,
          cfg.absorbing};
}

/// Column `out_col` of `out` from observation column `obs` (normalised, ObsSpec layout) and action `act`.
void put_disc_column(const DiscRows& rows, const float* obs, const float* act, Mat& out, Eigen::Index out_col) {
  float* o = out.col(out_col).data();
  const int sd = rows.state();
  std::copy(obs, obs + sd, o);  // the own tuple, and the neighbours (which follow it) when kept
  int r = sd;
  if (rows.absorbing) o[r++] = 0.0f;
  const float* window = obs + rows.own + rows.neighbours;
  std::copy(window, window + rows.window, o + r);
  r += rows.window;
  o[r] = act[0];
  o[r + 1] = act[1];
}

void put_absorbing_column(Mat& out, Eigen::Index out_col, int state_dim) {
  out.col(out_col).setZero();
  out(state_dim, out_col) = 1.0f;
}

/// Reward of a discriminator logit l, D = sigmoid(l) (numerically stable forms).
float reward_of(RewardKind kind, float l) {
  auto softplus = [](float x) { return x > 0 ? x + std::log1p(std::exp(-x)) : std::log1p(std::exp(x)); };
  switch (kind) {
    case RewardKind::NegLog1mD: return softplus(l);  // -log(1 - D)
    case RewardKind::LogD: return -softplus(-l);     // log D
    case RewardKind::Logit: return l;                // log D - log(1 - D)
  }
  return l;
}

}  // namespace

nn::DiscriminatorDef disc_def(const TrainConfig& cfg) {
  nn::DiscriminatorDef d;
  d.obs = network_obs(cfg.obs_spec());
  d.obs.state_dim = disc_rows(cfg).state();
  if (cfg.absorbing) d.obs.state_dim += 1;
  d.action_dim = 2;
  d.lstm_hidden = cfg.disc_lstm_hidden;
  d.hidden.assign(cfg.disc_hidden.begin(), cfg.disc_hidden.end());
  return d;
}

nn::DiscStats update_discriminator(nn::Discriminator<float>& disc, nn::Adam<float>& adam, const TrainConfig& cfg,
                                   const SequentialDemoBuffer& demos, const Mat& demo_obs, const Batch& b,
                                   nn::Rng& rng) {
  const DiscRows rows = disc_rows(cfg);
  const int sd = rows.state();
  const Eigen::Index N = b.size();
  const Eigen::Index expert_pool = demos.size() + (cfg.absorbing ? demos.goal_endings() : 0);
  const Eigen::Index policy_pool = N + (cfg.absorbing ? b.goal_paths : 0);
  Mat ein(disc.input_rows(), cfg.disc_batch), pin(disc.input_rows(), cfg.disc_batch), interp;
  const bool chunked = cfg.grad_chunk > 0 && cfg.grad_chunk < cfg.disc_batch;
  const bool penalty = cfg.gp_lambda > 0;
  auto loss = [&](nn::Discriminator<float>& d, SampleRange r, double* stats) {
    nn::DiscStats st;
    if (!chunked) {
      st = d.loss(ein, pin, cfg.gp_lambda, rng);
    } else {
      nn::Rng unused;  // the interpolates are drawn before the chunks
      st = d.loss(ein.middleCols(r.from, r.count), pin.middleCols(r.from, r.count), 0.0, unused);
      if (penalty) st.penalty = d.gradient_penalty(interp.middleCols(r.from, r.count), cfg.gp_lambda);
      st.loss = st.bce + st.penalty;
    }
    stats[0] = st.loss, stats[1] = st.bce, stats[2] = st.penalty, stats[3] = st.expert_accuracy,
    stats[4] = st.policy_accuracy;
  };
  nn::DiscStats ds;
  const long steps = static_cast<long>(cfg.disc_updates) * ((N + cfg.disc_batch - 1) / cfg.disc_batch);
  for (long u = 0; u < steps; ++u) {
    for (int j = 0; j < cfg.disc_batch; ++j) {
      const auto e = static_cast<Eigen::Index>(rng.engine()() % static_cast<std::uint64_t>(expert_pool));
      if (e < demos.size())
        put_disc_column(rows, demo_obs.col(e).data(), demos.actions().col(e).data(), ein, j);
      else put_absorbing_column(ein, j, sd);
      const auto p = static_cast<Eigen::Index>(rng.engine()() % static_cast<std::uint64_t>(policy_pool));
      if (p < N) put_disc_column(rows, b.obs.col(p).data(), b.env_act.col(p).data(), pin, j);
      else put_absorbing_column(pin, j, sd);
    }
    if (chunked && penalty) {  // the draws Discriminator::loss makes, in its order
      interp.resize(ein.rows(), ein.cols());
      for (Eigen::Index j = 0; j < ein.cols(); ++j) {
        const auto alpha = static_cast<float>(rng.uniform());
        interp.col(j) = alpha * ein.col(j) + (1.0f - alpha) * pin.col(j);
      }
    }
    const std::vector<double> st = chunked_gradient(disc, ein.cols(), cfg.grad_chunk, cfg.threads, 5, loss);
    ds.loss = st[0], ds.bce = st[1], ds.penalty = st[2], ds.expert_accuracy = st[3], ds.policy_accuracy = st[4];
    if (cfg.max_grad_norm > 0) nn::clip_grad_norm<float>(disc.grads(), 10.0 * cfg.max_grad_norm);
    adam.step(disc.params(), disc.grads());
  }
  return ds;
}

void compute_rewards(nn::Discriminator<float>& disc, const TrainConfig& cfg, Batch& b) {
  const DiscRows rows = disc_rows(cfg);
  const Eigen::Index N = b.size();
  Mat all(disc.input_rows(), N);
  for (Eigen::Index k = 0; k < N; ++k)
    put_disc_column(rows, b.obs.col(k).data(), b.env_act.col(k).data(), all, k);
  const Mat logits = disc.logits(all);
  b.rewards.resize(N);
  for (Eigen::Index k = 0; k < N; ++k) b.rewards(k) = reward_of(cfg.reward, logits(0, k)) - b.penalty(k);
}

float absorbing_state_value(nn::Discriminator<float>& disc, const TrainConfig& cfg) {
  if (!cfg.absorbing) return 0.0f;
  Mat in(disc.input_rows(), 1);
  put_absorbing_column(in, 0, disc_rows(cfg).state());
  return reward_of(cfg.reward, disc.logits(in)(0, 0)) / static_cast<float>(1.0 - cfg.gamma);
}

}  // namespace cg::learn
