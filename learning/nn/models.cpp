// ActorCritic and Discriminator of learning/nn/models.h.
#include "learning/nn/models.h"

#include <cassert>
#include <cmath>
#include <stdexcept>

namespace cg::nn {

namespace {

const double kSqrt2 = std::sqrt(2.0);

std::vector<Index> mlp_sizes(Index in, const std::vector<Index>& hidden, Index out) {
  std::vector<Index> sizes{in};
  sizes.insert(sizes.end(), hidden.begin(), hidden.end());
  sizes.push_back(out);
  return sizes;
}

std::string join(const std::vector<Index>& v) {
  std::string s;
  for (std::size_t k = 0; k < v.size(); ++k) {
    if (k) s += ',';
    s += std::to_string(v[k]);
  }
  return s;
}

const char* name(Activation a) { return a == Activation::Tanh ? "tanh" : "relu"; }

void describe_obs(const ObsSpec& obs, Description& d) {
  d.emplace_back("obs.state_dim", std::to_string(obs.state_dim));
  d.emplace_back("obs.window_len", std::to_string(obs.window_len));
  d.emplace_back("obs.window_dim", std::to_string(obs.window_dim));
}

void check_obs(const ObsSpec& obs, Index lstm_hidden, Index action_dim) {
  if (obs.state_dim < 0 || obs.window_len < 0 || obs.window_dim < 0 || action_dim < 1 || obs.rows() < 1)
    throw std::invalid_argument("nn: observation and action sizes must be positive");
  if (lstm_hidden > 0 && (obs.window_len < 1 || obs.window_dim < 1))
    throw std::invalid_argument("nn: an LSTM needs an observation window (window_len, window_dim >= 1)");
}

// A 1 x B matrix seen as a row vector, without a copy.
template <class S>
Eigen::Map<const Row<S>> as_row(const Mat<S>& m) {
  return {m.data(), m.size()};
}

}  // namespace

// ================================================================ ActorCritic

template <class S>
ActorCritic<S>::ActorCritic(const ActorCriticDef& def, std::uint64_t seed) : def_(def), seed_(seed) {
  build(seed);
}

template <class S>
ActorCritic<S>::ActorCritic(const ActorCritic& o) : def_(o.def_), seed_(o.seed_) {
  build(seed_, false);
  params_ = o.params_;
  grads_ = o.grads_;
}

template <class S>
ActorCritic<S>& ActorCritic<S>::operator=(const ActorCritic& o) {
  if (this != &o) {
    def_ = o.def_;
    seed_ = o.seed_;
    build(seed_, false);
    params_ = o.params_;
    grads_ = o.grads_;
  }
  return *this;
}

template <class S>
void ActorCritic<S>::build(std::uint64_t seed, bool initialise) {
  check_obs(def_.obs, def_.lstm_hidden, def_.action_dim);
  const Index H = def_.lstm_hidden, A = def_.action_dim;
  ParamLayout layout;
  if (H > 0) lstm_ = Lstm<S>(def_.obs.window_dim, H, layout);
  const Index feat = H > 0 ? def_.obs.state_dim + H : def_.obs.rows();
  pi_ = Mlp<S>(mlp_sizes(feat, def_.hidden, A), def_.activation, layout);
  log_std_offset_ = layout.take(A);
  value_offset_ = layout.size;
  if (own_critic_lstm()) critic_lstm_ = Lstm<S>(def_.obs.window_dim, H, layout);
  v_ = Mlp<S>(mlp_sizes(feat, def_.hidden, 1), def_.activation, layout);
  params_.setZero(layout.size);
  grads_.setZero(layout.size);
  bind(grads_.data());
  if (!initialise) return;
  // Initialisation as in the PPO reference implementations (orthogonal, gain √2 on hidden
  // layers, 0.01 on the policy output so the first actions are near the mean, 1 on the value).
  Rng rng(seed);
  if (H > 0) lstm_.init(rng);
  pi_.init(rng, kSqrt2, 0.01);
  if (own_critic_lstm()) critic_lstm_.init(rng);
  v_.init(rng, kSqrt2, 1.0);
  log_std().setConstant(static_cast<S>(def_.init_log_std));
}

template <class S>
void ActorCritic<S>::bind(S* grads) {
  if (def_.lstm_hidden > 0) lstm_.bind(params_.data(), grads);
  pi_.bind(params_.data(), grads);
  if (own_critic_lstm()) critic_lstm_.bind(params_.data(), grads);
  v_.bind(params_.data(), grads);
}

template <class S>
Description ActorCritic<S>::describe() const {
  Description d{{"model", "actor_critic"}};
  describe_obs(def_.obs, d);
  d.emplace_back("action_dim", std::to_string(def_.action_dim));
  d.emplace_back("lstm_hidden", std::to_string(def_.lstm_hidden));
  d.emplace_back("critic", def_.critic == CriticInput::OwnLstm ? "own_lstm" : "detached");
  d.emplace_back("hidden", join(def_.hidden));
  d.emplace_back("activation", name(def_.activation));
  d.emplace_back("params", std::to_string(params_.size()));
  return d;
}

/// out = cat(state, h): (state_dim + H) x batch, the heads' input (state part, then the
/// LSTM's last hidden state h: H x batch).
namespace {
template <class S, class StateBlock>
void stack_state_and_memory(const StateBlock& state, const Mat<S>& h, Mat<S>& out) {
  out.resize(state.rows() + h.rows(), state.cols());
  out.topRows(state.rows()) = state;
  out.bottomRows(h.rows()) = h;
}
}  // namespace

template <class S>
const Mat<S>& ActorCritic<S>::features(const MatRef<S>& obs) {
  assert(obs.rows() == def_.obs.rows());
  const Index H = def_.lstm_hidden, sd = def_.obs.state_dim;
  if (H == 0) {
    feat_ = obs;
    return feat_;
  }
  stack_state_and_memory(obs.topRows(sd), lstm_.forward(obs.bottomRows(obs.rows() - sd)), feat_);
  return feat_;
}

/// The value head's input: cat(state, h'_T) of the critic's LSTM, or (Detached, and
/// without an LSTM) the actor's features of the same observations, which must be current.
template <class S>
const Mat<S>& ActorCritic<S>::value_features(const MatRef<S>& obs) {
  if (!own_critic_lstm()) return feat_;
  const Index sd = def_.obs.state_dim;
  stack_state_and_memory(obs.topRows(sd), critic_lstm_.forward(obs.bottomRows(obs.rows() - sd)), vfeat_);
  return vfeat_;
}

template <class S>
const Mat<S>& ActorCritic<S>::mean(const MatRef<S>& obs) {
  return pi_.forward(features(obs));
}

template <class S>
void ActorCritic<S>::forward(const MatRef<S>& obs) {
  pi_.forward(features(obs));
  v_.forward(value_features(obs));
}

template <class S>
void ActorCritic<S>::backward(const Mat<S>* dmean, const Mat<S>* dvalue) {
  const Index H = def_.lstm_hidden;
  if (dmean) {
    pi_.backward(*dmean, H > 0 ? &dfeat_ : nullptr);
    if (H > 0) lstm_.backward(dfeat_.bottomRows(H), nullptr);
  }
  if (dvalue) {
    // The value's gradient stops at its own features: into the critic's LSTM, never the actor's.
    v_.backward(*dvalue, own_critic_lstm() ? &dfeat_v_ : nullptr);
    if (own_critic_lstm()) critic_lstm_.backward(dfeat_v_.bottomRows(H), nullptr);
  }
}

template <class S>
void ActorCritic<S>::sample(const MatRef<S>& mean, Rng& rng, Mat<S>& actions) const {
  gaussian_sample<S>(mean, CVecMap<S>(params_.data() + log_std_offset_, def_.action_dim), rng, actions);
}

template <class S>
PpoStats ActorCritic<S>::ppo_loss(const MatRef<S>& obs, const MatRef<S>& actions, const RowRef<S>& logp_old,
                                  const RowRef<S>& adv, const RowRef<S>& ret, const RowRef<S>& v_old,
                                  const PpoConfig& cfg) {
  const Index B = obs.cols();
  forward(obs);
  PpoStats st;
  gaussian_log_prob<S>(mean(), log_std(), actions, logp_);
  st.policy_loss = ppo_clip_loss<S>(logp_, logp_old, adv, static_cast<S>(cfg.clip), dlogp_, &st.clip_fraction);
  gaussian_log_prob_backward<S>(mean(), log_std(), actions, dlogp_, dmean_, grad_log_std());
  st.entropy = gaussian_entropy<S>(log_std());
  grad_log_std().array() -= static_cast<S>(cfg.entropy_coef);  // d(-c H)/dlog σ_k = -c
  st.value_loss = nn::value_loss<S>(as_row(value()), ret, cfg.value_clip > 0 ? &v_old : nullptr,
                                    static_cast<S>(cfg.value_clip), dv_);
  dvalue_ = Eigen::Map<const Mat<S>>(dv_.data(), 1, B) * static_cast<S>(cfg.value_coef);
  backward(&dmean_, &dvalue_);
  st.loss = st.policy_loss + cfg.value_coef * st.value_loss - cfg.entropy_coef * st.entropy;
  st.approx_kl = static_cast<double>((logp_old - logp_).sum()) / static_cast<double>(B);
  return st;
}

template <class S>
double ActorCritic<S>::surrogate_loss(const MatRef<S>& obs, const MatRef<S>& actions, const RowRef<S>& logp_old,
                                      const RowRef<S>& adv, bool grad) {
  const Mat<S>& mu = mean(obs);
  gaussian_log_prob<S>(mu, log_std(), actions, logp_);
  const S loss = nn::surrogate_loss<S>(logp_, logp_old, adv, dlogp_);
  if (grad) {
    gaussian_log_prob_backward<S>(mu, log_std(), actions, dlogp_, dmean_, grad_log_std());
    backward(&dmean_, nullptr);
  }
  return loss;
}

template <class S>
double ActorCritic<S>::value_loss(const MatRef<S>& obs, const RowRef<S>& ret) {
  if (!own_critic_lstm()) features(obs);
  const Mat<S>& v = v_.forward(value_features(obs));
  const S loss = nn::value_loss<S>(as_row(v), ret, nullptr, S(0), dv_);
  dvalue_ = Eigen::Map<const Mat<S>>(dv_.data(), 1, obs.cols());
  backward(nullptr, &dvalue_);
  return loss;
}

template <class S>
double ActorCritic<S>::mirror_loss(const MatRef<S>& obs, const MatRef<S>& mirrored, S weight) {
  assert(def_.action_dim == 2 && obs.rows() == mirrored.rows() && obs.cols() == mirrored.cols());
  const Index B = obs.cols();
  // One pass over [o | m] (rows x 2B) so one backward serves both evaluations.
  pair_.resize(obs.rows(), 2 * B);
  pair_.leftCols(B) = obs;
  pair_.rightCols(B) = mirrored;
  forward(pair_);
  const Mat<S>& mu = mean();
  // d_b = μ(o_b) − M μ(m_b);  L = w/B Σ_b ‖d_b‖²;  dL/dμ(o_b) = 2w/B d_b, dL/dμ(m_b) = −2w/B M d_b.
  Mat<S> d = mu.leftCols(B);
  d.row(0) -= mu.rightCols(B).row(0);
  d.row(1) += mu.rightCols(B).row(1);
  const S scale = S(2) * weight / static_cast<S>(B);
  dmean_.resize(2, 2 * B);
  dmean_.leftCols(B) = scale * d;
  dmean_.rightCols(B).row(0) = -scale * d.row(0);
  dmean_.rightCols(B).row(1) = scale * d.row(1);
  backward(&dmean_, nullptr);
  return static_cast<double>(weight * d.squaredNorm() / static_cast<S>(B));
}

template <class S>
double ActorCritic<S>::bc_loss(const MatRef<S>& obs, const MatRef<S>& actions) {
  const Mat<S>& mu = mean(obs);
  const S loss = gaussian_nll_loss<S>(mu, log_std(), actions, dmean_, grad_log_std());
  backward(&dmean_, nullptr);
  return loss;
}

template <class S>
void ActorCritic<S>::log_prob(const MatRef<S>& obs, const MatRef<S>& actions, Row<S>& logp) {
  gaussian_log_prob<S>(mean(obs), log_std(), actions, logp);
}

template <class S>
double ActorCritic<S>::kl_loss(const MatRef<S>& obs, const MatRef<S>& mean_old, const VecRef<S>& log_std_old,
                               bool grad) {
  const Mat<S>& mu = mean(obs);
  Vec<S> dls = Vec<S>::Zero(def_.action_dim);
  const S kl = gaussian_kl_loss<S>(mean_old, log_std_old, mu, log_std(), dmean_, dls);
  if (grad) {
    grad_log_std() += dls;
    backward(&dmean_, nullptr);
  }
  return kl;
}

template <class S>
void ActorCritic<S>::fisher_vector_product(const MatRef<S>& obs, const VecRef<S>& v, S damping, Vec<S>& out) {
  assert(v.size() == size());
  const Index H = def_.lstm_hidden, B = obs.cols(), A = def_.action_dim;
  mean(obs);
  // J v: the directional derivative of μ along v (R-op through LSTM and MLP).
  if (H > 0) {
    lstm_.jvp(v.data(), nullptr, dh_);
    tfeat_.setZero(feat_.rows(), B);
    tfeat_.bottomRows(H) = dh_;
    pi_.jvp(v.data(), &tfeat_, tmean_);
  } else {
    pi_.jvp(v.data(), nullptr, tmean_);
  }
  // M J v / B, M_μ = 1/σ²; then Jᵀ by the ordinary backward pass, into `out`.
  const Vec<S> inv_var = (S(-2) * log_std().array()).exp() / static_cast<S>(B);
  tmean_.array().colwise() *= inv_var.array();
  out.setZero(size());
  bind(out.data());
  backward(&tmean_, nullptr);
  bind(grads_.data());
  // log σ enters μ-independent: its Fisher block is 2 I (mean over the batch of 2 I).
  out.segment(log_std_offset_, A) += S(2) * v.segment(log_std_offset_, A);
  out += damping * v;
}

// ================================================================ Discriminator

template <class S>
Discriminator<S>::Discriminator(const DiscriminatorDef& def, std::uint64_t seed) : def_(def), seed_(seed) {
  build(seed);
}

template <class S>
Discriminator<S>::Discriminator(const Discriminator& o) : def_(o.def_), seed_(o.seed_) {
  build(seed_, false);
  params_ = o.params_;
  grads_ = o.grads_;
}

template <class S>
Discriminator<S>& Discriminator<S>::operator=(const Discriminator& o) {
  if (this != &o) {
    def_ = o.def_;
    seed_ = o.seed_;
    build(seed_, false);
    params_ = o.params_;
    grads_ = o.grads_;
  }
  return *this;
}

template <class S>
void Discriminator<S>::build(std::uint64_t seed, bool initialise) {
  check_obs(def_.obs, def_.lstm_hidden, def_.action_dim);
  const Index H = def_.lstm_hidden;
  ParamLayout layout;
  if (H > 0) lstm_ = Lstm<S>(def_.obs.window_dim, H, layout);
  const Index z = H > 0 ? def_.obs.state_dim + H + def_.action_dim : input_rows();
  mlp_ = Mlp<S>(mlp_sizes(z, def_.hidden, 1), def_.activation, layout);
  params_.setZero(layout.size);
  grads_.setZero(layout.size);
  if (H > 0) lstm_.bind(params_.data(), grads_.data());
  mlp_.bind(params_.data(), grads_.data());
  if (!initialise) return;
  Rng rng(seed);
  if (H > 0) lstm_.init(rng);
  mlp_.init(rng, kSqrt2, 1.0);
}

template <class S>
Description Discriminator<S>::describe() const {
  Description d{{"model", "discriminator"}};
  describe_obs(def_.obs, d);
  d.emplace_back("action_dim", std::to_string(def_.action_dim));
  d.emplace_back("lstm_hidden", std::to_string(def_.lstm_hidden));
  d.emplace_back("hidden", join(def_.hidden));
  d.emplace_back("activation", name(def_.activation));
  d.emplace_back("params", std::to_string(params_.size()));
  return d;
}

template <class S>
const Mat<S>& Discriminator<S>::features(const MatRef<S>& x) {
  assert(x.rows() == input_rows());
  const Index H = def_.lstm_hidden, sd = def_.obs.state_dim, A = def_.action_dim;
  if (H == 0) {
    feat_ = x;
    return feat_;
  }
  const Mat<S>& h = lstm_.forward(x.middleRows(sd, def_.obs.window_len * def_.obs.window_dim));
  feat_.resize(sd + H + A, x.cols());
  feat_.topRows(sd) = x.topRows(sd);
  feat_.middleRows(sd, H) = h;
  feat_.bottomRows(A) = x.bottomRows(A);
  return feat_;
}

template <class S>
void Discriminator<S>::backward_features(const Mat<S>& dz) {
  if (def_.lstm_hidden > 0) lstm_.backward(dz.middleRows(def_.obs.state_dim, def_.lstm_hidden), nullptr);
}

template <class S>
const Mat<S>& Discriminator<S>::logits(const MatRef<S>& input) {
  return mlp_.forward(features(input));
}

template <class S>
DiscStats Discriminator<S>::loss(const MatRef<S>& expert, const MatRef<S>& policy, double gp_lambda, Rng& rng) {
  const Index ne = expert.cols(), np = policy.cols();
  const bool lstm = def_.lstm_hidden > 0;
  // One forward over [expert | policy].
  input_.resize(input_rows(), ne + np);
  input_.leftCols(ne) = expert;
  input_.rightCols(np) = policy;
  const Mat<S>& l = logits(input_);
  Eigen::Map<const Row<S>> le(l.data(), ne), lp(l.data() + ne, np);
  dlogit_m_.resize(1, ne + np);
  DiscStats st;
  // Eq. 4.1: E_E[-log D] + E_π[-log(1 - D)], each a mean over its own batch.
  labels_.setOnes(ne);
  st.bce = bce_logits_loss<S>(le, labels_, dlogits_);
  dlogit_m_.leftCols(ne) = dlogits_;
  labels_.setZero(np);
  st.bce += bce_logits_loss<S>(lp, labels_, dlogits_);
  dlogit_m_.rightCols(np) = dlogits_;
  st.expert_accuracy = static_cast<double>((le.array() > S(0)).count()) / static_cast<double>(ne);
  st.policy_accuracy = static_cast<double>((lp.array() < S(0)).count()) / static_cast<double>(np);
  mlp_.backward(dlogit_m_, lstm ? &dfeat_ : nullptr);
  backward_features(dfeat_);
  if (gp_lambda > 0) {
    if (ne != np)
      throw std::invalid_argument("nn: the gradient penalty pairs expert and policy samples: equal batch sizes needed");
    interp_.resize(input_rows(), ne);
    for (Index j = 0; j < ne; ++j) {
      const S alpha = static_cast<S>(rng.uniform());
      interp_.col(j) = alpha * expert.col(j) + (S(1) - alpha) * policy.col(j);
    }
    st.penalty = gradient_penalty(interp_, gp_lambda);
  }
  st.loss = st.bce + st.penalty;
  return st;
}

template <class S>
double Discriminator<S>::gradient_penalty(const MatRef<S>& interp, double gp_lambda) {
  const Index n = interp.cols();
  logits(interp);
  const Mat<S>& G = mlp_.input_gradient();  // ∇_z D: z x n
  const S lambda = static_cast<S>(gp_lambda);
  const S penalty = lambda * G.colwise().squaredNorm().sum() / static_cast<S>(n);
  // P = λ/n Σ_j ‖G_j‖²  =>  dP/dG = 2λ/n G, then back through the input gradient itself.
  dg_ = (S(2) * lambda / static_cast<S>(n)) * G;
  mlp_.input_gradient_backward(dg_, def_.lstm_hidden > 0 ? &dfeat_ : nullptr);
  backward_features(dfeat_);
  return penalty;
}

template class ActorCritic<float>;
template class ActorCritic<double>;
template class Discriminator<float>;
template class Discriminator<double>;

}  // namespace cg::nn
