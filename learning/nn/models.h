#pragma once
// The learner's networks, each with ONE flat parameter vector:
//  - ActorCritic: Gaussian policy (mean from an MLP, state-independent log-std) and a value
//    head, optionally with an LSTM over an observation window (MemoryGAIL, Eq. 3.2-3.4:
//    h = LSTM(window), cat(state_t, h) -> MLP -> action). The value loss never trains the
//    actor's LSTM: the critic reads either its own LSTM or the actor's h with the gradient
//    stopped (sb3-contrib RecurrentPPO's enable_critic_lstm / shared_lstm).
//  - Discriminator: logit of "this (observation, action) pair is the expert's", optionally
//    with its own LSTM over the window; BCE (Eq. 4.1) with an optional gradient penalty.
// Observation columns: [state (state_dim rows); window (window_len*window_dim rows, oldest
// step first)]. Without an LSTM the whole column is fed to the MLPs (a flattened window,
// as gail-ppo-padding does); with one, the window goes through the LSTM and the MLPs see
// cat(state, h_T).
#include <string>
#include <utility>
#include <vector>

#include "learning/nn/layers.h"
#include "learning/nn/losses.h"

namespace cg::nn {

/// Architecture description as ordered key/value pairs (stored in checkpoint headers).
using Description = std::vector<std::pair<std::string, std::string>>;

struct ObsSpec {
  Index state_dim = 5;   ///< rows fed straight to the MLPs
  Index window_len = 0;  ///< T, steps in the window (0: no window)
  Index window_dim = 0;  ///< I, features per window step
  Index rows() const { return state_dim + window_len * window_dim; }
};

/// What the value head reads when the actor has an LSTM.
enum class CriticInput {
  OwnLstm,   ///< cat(state, h'_T) of a second LSTM of the critic's own.
  Detached,  ///< cat(state, h_T) of the actor's LSTM, with no gradient into it.
};

struct ActorCriticDef {
  ObsSpec obs;
  Index action_dim = 2;                       ///< A
  Index lstm_hidden = 0;                      ///< H of the actor's LSTM (and the critic's own); 0: no LSTM
  CriticInput critic = CriticInput::OwnLstm;  ///< with an LSTM: the value head's input
  std::vector<Index> hidden{64, 64};          ///< hidden sizes of the policy and value MLPs
  Activation activation = Activation::Tanh;
  double init_log_std = 0.0;  ///< initial log σ of every action dimension
};

struct PpoConfig {
  double clip = 0.2;          ///< ε of Eq. 4.2
  double value_coef = 0.5;    ///< weight of the value loss
  double entropy_coef = 0.0;  ///< weight of the entropy bonus (subtracted)
  double value_clip = 0.0;    ///< > 0: clipped value loss around v_old
};

struct PpoStats {
  double loss = 0, policy_loss = 0, value_loss = 0, entropy = 0;
  double clip_fraction = 0;  ///< share of samples with r outside [1-ε, 1+ε]
  double approx_kl = 0;      ///< mean (logp_old - logp), nats
};

template <class S>
class ActorCritic {
 public:
  explicit ActorCritic(const ActorCriticDef& def, std::uint64_t seed = 0);
  ActorCritic(const ActorCritic& other);
  ActorCritic& operator=(const ActorCritic& other);

  const ActorCriticDef& def() const { return def_; }
  Description describe() const;
  /// All parameters: [LSTM | policy MLP | log-std | critic LSTM (CriticInput::OwnLstm) |
  /// value MLP]. The policy's parameters (those the action distribution depends on) are the
  /// prefix of length policy_size(); the value loss's gradient lies in the rest. The
  /// non-const overload tells the LSTMs that their weights may change (Lstm::weights_changed):
  /// call it again for writes after a batch-1 inference, do not keep the reference across one.
  Vec<S>& params() {
    lstm_.weights_changed();
    critic_lstm_.weights_changed();
    return params_;
  }
  const Vec<S>& params() const { return params_; }
  Vec<S>& grads() { return grads_; }
  void zero_grad() { grads_.setZero(); }
  Index size() const { return params_.size(); }
  Index policy_size() const { return value_offset_; }
  VecMap<S> log_std() { return {params_.data() + log_std_offset_, def_.action_dim}; }
  VecMap<S> grad_log_std() { return {grads_.data() + log_std_offset_, def_.action_dim}; }

  /// Inference: obs (rows x B) -> action mean (A x B); the value head is not run.
  const Mat<S>& mean(const MatRef<S>& obs);
  /// Training forward: mean (A x B) and value (1 x B), cached for backward().
  void forward(const MatRef<S>& obs);
  const Mat<S>& mean() const { return pi_.output(); }
  const Mat<S>& value() const { return v_.output(); }
  /// Accumulates dθ from dL/dmean (A x B, null: none) and dL/dvalue (1 x B, null: none) of
  /// the preceding forward(); log-std gradients go to grad_log_std() directly.
  void backward(const Mat<S>* dmean, const Mat<S>* dvalue);
  /// a = mean + σ ⊙ ε with ε from rng (A x B).
  void sample(const MatRef<S>& mean, Rng& rng, Mat<S>& actions) const;

  /// PPO loss (Eq. 4.2 + value + entropy): forward, loss, backward into grads().
  /// obs: rows x B, actions: A x B, logp_old/adv/ret/v_old: 1 x B.
  PpoStats ppo_loss(const MatRef<S>& obs, const MatRef<S>& actions, const RowRef<S>& logp_old, const RowRef<S>& adv,
                    const RowRef<S>& ret, const RowRef<S>& v_old, const PpoConfig& cfg);
  /// TRPO surrogate -mean(r A) (value head untouched); gradient into grads() if `grad`.
  double surrogate_loss(const MatRef<S>& obs, const MatRef<S>& actions, const RowRef<S>& logp_old, const RowRef<S>& adv,
                        bool grad);
  /// Value loss ½ mean (V - R)² alone (TRPO fits the value head with Adam); grad into grads().
  double value_loss(const MatRef<S>& obs, const RowRef<S>& ret);
  /// Mirror-symmetry loss (Yu, Turk & Liu 2018): weight · mean_b ‖μ(o_b) − M μ(m_b)‖², with
  /// m_b the mirrored observation of o_b and M = diag(1, -1) the action mirror (A = 2).
  /// obs, mirrored: rows x B. Gradient (through both evaluations) added into grads().
  double mirror_loss(const MatRef<S>& obs, const MatRef<S>& mirrored, S weight);
  /// Behaviour cloning: -mean log π(a|s); gradient into grads().
  double bc_loss(const MatRef<S>& obs, const MatRef<S>& actions);
  /// log π(a|s) per column (1 x B) under the current parameters.
  void log_prob(const MatRef<S>& obs, const MatRef<S>& actions, Row<S>& logp);
  /// mean_b KL(old ‖ θ) given the old means (A x B) and log-std (A); gradient into grads().
  double kl_loss(const MatRef<S>& obs, const MatRef<S>& mean_old, const VecRef<S>& log_std_old, bool grad);
  /// TRPO's Fisher-vector product at the current parameters, out = F v + damping v with
  /// F = mean_b J_bᵀ M J_b, J_b = ∂(μ_b, log σ)/∂θ, M = diag(1/σ², 2) (the Hessian of
  /// KL(old ‖ θ) at θ = old). J v by one forward-mode (R-op) pass, Jᵀ(M J v) by one
  /// backward pass. v, out: size(); grads() is left untouched.
  void fisher_vector_product(const MatRef<S>& obs, const VecRef<S>& v, S damping, Vec<S>& out);

 private:
  /// The layout; then, if `initialise`, the initial parameters from `seed` (copies skip it:
  /// they take the parameters of the network they copy).
  void build(std::uint64_t seed, bool initialise = true);
  void bind(S* grads);
  const Mat<S>& features(const MatRef<S>& obs);
  const Mat<S>& value_features(const MatRef<S>& obs);
  bool own_critic_lstm() const { return def_.lstm_hidden > 0 && def_.critic == CriticInput::OwnLstm; }

  ActorCriticDef def_;
  std::uint64_t seed_ = 0;
  Lstm<S> lstm_, critic_lstm_;
  Mlp<S> pi_, v_;
  Index log_std_offset_ = 0, value_offset_ = 0;
  Vec<S> params_, grads_;
  Mat<S> pair_, obs_, feat_, vfeat_, dfeat_, dfeat_v_, dh_, dmean_, dvalue_, tfeat_, tmean_, tmp_;
  Row<S> logp_, dlogp_, dv_;
};

struct DiscriminatorDef {
  ObsSpec obs;
  Index action_dim = 2;
  Index lstm_hidden = 0;  ///< H of the discriminator's own LSTM; 0: none
  std::vector<Index> hidden{100, 100};
  Activation activation = Activation::Tanh;
};

struct DiscStats {
  double loss = 0, bce = 0, penalty = 0;
  double expert_accuracy = 0;  ///< share of expert samples with D > 0.5
  double policy_accuracy = 0;  ///< share of policy samples with D < 0.5
};

/// D(x) = σ(logit(x)) = P(expert | x). Input columns: [observation (obs.rows()); action (A)].
/// The MLP's input z is x itself without an LSTM, and cat(state, h_T, action) with one.
template <class S>
class Discriminator {
 public:
  explicit Discriminator(const DiscriminatorDef& def, std::uint64_t seed = 0);
  Discriminator(const Discriminator& other);
  Discriminator& operator=(const Discriminator& other);

  const DiscriminatorDef& def() const { return def_; }
  Description describe() const;
  Index input_rows() const { return def_.obs.rows() + def_.action_dim; }
  /// As ActorCritic::params(): the non-const overload marks the LSTM's weights changed.
  Vec<S>& params() {
    lstm_.weights_changed();
    return params_;
  }
  const Vec<S>& params() const { return params_; }
  Vec<S>& grads() { return grads_; }
  void zero_grad() { grads_.setZero(); }
  Index size() const { return params_.size(); }

  /// Logits (1 x B) of input (input_rows() x B).
  const Mat<S>& logits(const MatRef<S>& input);
  /// Eq. 4.1 as a loss to minimise: mean_E[-log D] + mean_π[-log(1 - D)] (expert label 1,
  /// policy label 0), plus, if gp_lambda > 0, the zero-centred gradient penalty
  /// λ mean_j ‖∇_z D(x̂_j)‖² on interpolates x̂_j = α_j x_E,j + (1 - α_j) x_π,j, α_j ~ U(0,1)
  /// from rng (pairs column j of both batches; needs equal batch sizes). ∇_z is taken with
  /// respect to the MLP's input z (= x without an LSTM). Gradient into grads().
  DiscStats loss(const MatRef<S>& expert, const MatRef<S>& policy, double gp_lambda, Rng& rng);
  /// The penalty term alone on given interpolates (input_rows() x N); gradient into grads().
  double gradient_penalty(const MatRef<S>& interp, double gp_lambda);

 private:
  /// The layout; then, if `initialise`, the initial parameters from `seed` (copies skip it:
  /// they take the parameters of the network they copy).
  void build(std::uint64_t seed, bool initialise = true);
  const Mat<S>& features(const MatRef<S>& input);
  void backward_features(const Mat<S>& dz);

  DiscriminatorDef def_;
  std::uint64_t seed_ = 0;
  Lstm<S> lstm_;
  Mlp<S> mlp_;
  Vec<S> params_, grads_;
  Mat<S> input_, feat_, dfeat_, dlogit_m_, interp_, dg_;
  Row<S> labels_, dlogits_;
};

}  // namespace cg::nn
