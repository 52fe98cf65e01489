#include "learning/gail/policy_update.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numeric>
#include <vector>

#include "learning/gail/data_parallel.h"

namespace cg::learn {
namespace {

using Mat = Eigen::MatrixXf;
using Row = Eigen::RowVectorXf;
using Net = nn::ActorCritic<float>;

/// Samples r of a minibatch's columns.
auto cols(const Mat& m, SampleRange r) { return m.middleCols(r.from, r.count); }
auto cols(const Row& v, SampleRange r) { return v.segment(r.from, r.count); }

/// Random permutation of 0..n-1 (Fisher-Yates on the rng's engine: portable).
std::vector<Eigen::Index> permutation(Eigen::Index n, nn::Rng& rng) {
  std::vector<Eigen::Index> idx(static_cast<size_t>(n));
  std::iota(idx.begin(), idx.end(), Eigen::Index{0});
  for (Eigen::Index i = n - 1; i > 0; --i) {
    const auto j = static_cast<Eigen::Index>(rng.engine()() % static_cast<std::uint64_t>(i + 1));
    std::swap(idx[static_cast<size_t>(i)], idx[static_cast<size_t>(j)]);
  }
  return idx;
}

void gather(const Mat& src, const std::vector<Eigen::Index>& idx, size_t from, size_t count, Mat& dst) {
  dst.resize(src.rows(), static_cast<Eigen::Index>(count));
  for (size_t k = 0; k < count; ++k) dst.col(static_cast<Eigen::Index>(k)) = src.col(idx[from + k]);
}
void gather(const Row& src, const std::vector<Eigen::Index>& idx, size_t from, size_t count, Row& dst) {
  dst.resize(static_cast<Eigen::Index>(count));
  for (size_t k = 0; k < count; ++k) dst(static_cast<Eigen::Index>(k)) = src(idx[from + k]);
}

/// Calls step(idx, from, count) for every minibatch of `epochs` passes over n samples, each
/// pass in a new random order drawn from `rng` just before it. Returns the minibatch count.
template <class Step>
int for_each_minibatch(int epochs, Eigen::Index n, int minibatch, nn::Rng& rng, Step&& step) {
  const size_t mb = static_cast<size_t>(std::max(1, minibatch));
  int batches = 0;
  for (int e = 0; e < epochs; ++e) {
    const auto idx = permutation(n, rng);
    for (size_t from = 0; from < idx.size(); from += mb, ++batches) step(idx, from, std::min(mb, idx.size() - from));
  }
  return batches;
}

/// grads += coef * dNLL/dθ of the actions `act` (2 x B, the policy's frame) at `obs`: a BC
/// term on the policy mean only (its log-std gradient is left out, the log-std stays PPO's).
void add_bc_term(Net& n, const nn::MatRef<float>& obs, const nn::MatRef<float>& act, double coef) {
  const Eigen::VectorXf others = n.grads();
  n.zero_grad();
  n.bc_loss(obs, act);
  n.grad_log_std().setZero();
  n.grads() = others + static_cast<float>(coef) * n.grads();
}

}  // namespace

void normalise_advantages(Row& a) {
  if (a.size() < 2) return;
  const float mean = a.mean();
  const float var = (a.array() - mean).square().mean();
  a = (a.array() - mean) / (std::sqrt(var) + 1e-8f);
}

double bc_epoch(NavPolicy& policy, nn::Adam<float>& adam, const TrainConfig& cfg, Eigen::Index samples,
                const BcGather& gather_batch, nn::Rng& rng) {
  auto& net = policy.net();
  Mat o, a, m;
  double total = 0;
  auto loss = [&](Net& n, SampleRange r, double* stats) {
    stats[0] = n.bc_loss(cols(o, r), cols(a, r));
    if (cfg.mirror_coef > 0) n.mirror_loss(cols(o, r), cols(m, r), static_cast<float>(cfg.mirror_coef));
  };
  auto minibatch_step = [&](const std::vector<Eigen::Index>& idx, size_t from, size_t count) {
    gather_batch(idx, from, count, o, a, m);
    total += chunked_gradient(net, o.cols(), cfg.grad_chunk, cfg.threads, 1, loss)[0];
    if (cfg.max_grad_norm > 0) nn::clip_grad_norm<float>(net.grads(), cfg.max_grad_norm);
    adam.step(net.params(), net.grads());
  };
  const int batches = for_each_minibatch(1, samples, cfg.minibatch, rng, minibatch_step);
  return batches ? total / batches : 0.0;
}

double bc_epoch(NavPolicy& policy, nn::Adam<float>& adam, const TrainConfig& cfg, const Mat& obs, const Mat& actions,
                const Mat& mirror, nn::Rng& rng) {
  const auto gather_batch = [&](const std::vector<Eigen::Index>& idx, size_t from, size_t count, Mat& o, Mat& a,
                                Mat& m) {
    gather(obs, idx, from, count, o);
    gather(actions, idx, from, count, a);
    if (cfg.mirror_coef > 0) gather(mirror, idx, from, count, m);
  };
  return bc_epoch(policy, adam, cfg, obs.cols(), gather_batch, rng);
}

UpdateStats trpo_update(NavPolicy& policy, const TrainConfig& cfg, const Batch& b) {
  auto& net = policy.net();
  const Eigen::Index P = net.policy_size(), N = net.size();
  Row adv = b.adv;
  normalise_advantages(adv);
  UpdateStats st;
  net.zero_grad();
  const double surrogate_before = net.surrogate_loss(b.obs, b.act, b.logp, adv, true);
  st.policy_loss = surrogate_before;
  const Eigen::VectorXf g = net.grads().head(P);
  const Mat mean_old = net.mean(b.obs);
  const Eigen::VectorXf log_std_old = net.log_std();
  // Conjugate gradient on F x = -g (F: the KL Hessian, by Fisher-vector products).
  Eigen::VectorXf full = Eigen::VectorXf::Zero(N), fv(N);
  auto fvp = [&](const Eigen::VectorXf& v) {
    full.head(P) = v;
    net.fisher_vector_product(b.obs, full, static_cast<float>(cfg.cg_damping), fv);
    return Eigen::VectorXf(fv.head(P));
  };
  Eigen::VectorXf x = Eigen::VectorXf::Zero(P), r = -g, p = r;
  float rr = r.dot(r);
  for (int k = 0; k < cfg.cg_iters && rr > 1e-10f; ++k) {
    const Eigen::VectorXf Ap = fvp(p);
    const float alpha = rr / std::max(p.dot(Ap), 1e-12f);
    x += alpha * p;
    r -= alpha * Ap;
    const float rr_new = r.dot(r);
    p = r + (rr_new / rr) * p;
    rr = rr_new;
  }
  const float shs = 0.5f * x.dot(fvp(x));
  if (!(shs > 0) || !std::isfinite(shs)) {
    st.policy_loss = 0;  // no usable direction: the policy stays, the log shows 0
    return st;
  }
  const Eigen::VectorXf step = x * std::sqrt(static_cast<float>(cfg.max_kl) / shs);
  const Eigen::VectorXf theta0 = net.params().head(P);
  for (int k = 0; k < cfg.line_search_steps; ++k) {
    net.params().head(P) = theta0 + std::ldexp(1.0f, -k) * step;
    const double loss = net.surrogate_loss(b.obs, b.act, b.logp, adv, false);
    const double kl = net.kl_loss(b.obs, mean_old, log_std_old, false);
    if (std::isfinite(loss) && kl <= cfg.accept_kl_ratio * cfg.max_kl && loss < surrogate_before) {
      st.policy_loss = loss;
      st.kl = kl;
      return st;
    }
  }
  net.params().head(P) = theta0;  // no step satisfied the trust region
  return st;
}

double fit_value(NavPolicy& policy, nn::Adam<float>& value_adam, const TrainConfig& cfg, const Batch& b, int epochs,
                 nn::Rng& rng) {
  auto& net = policy.net();
  const Eigen::Index P = net.policy_size(), V = net.size() - P;
  Mat o;
  Row ret;
  double total = 0;
  auto loss = [&](Net& n, SampleRange r, double* stats) { stats[0] = n.value_loss(cols(o, r), cols(ret, r)); };
  auto minibatch_step = [&](const std::vector<Eigen::Index>& idx, size_t from, size_t count) {
    gather(b.obs, idx, from, count, o);
    gather(b.ret, idx, from, count, ret);
    total += chunked_gradient(net, o.cols(), cfg.grad_chunk, cfg.threads, 1, loss)[0];
    Eigen::Ref<Eigen::VectorXf> gv = net.grads().tail(V);
    if (cfg.max_grad_norm > 0) nn::clip_grad_norm<float>(gv, cfg.max_grad_norm);
    value_adam.step(net.params().tail(V), gv);
  };
  const int batches = for_each_minibatch(epochs, b.size(), cfg.minibatch, rng, minibatch_step);
  return batches ? total / batches : 0.0;
}

UpdateStats ppo_update(NavPolicy& policy, nn::Adam<float>& adam, const TrainConfig& cfg, const Batch& b,
                       const SequentialDemoBuffer& demos, const Mat& demo_obs, nn::Rng& rng) {
  auto& net = policy.net();
  nn::PpoConfig pc;
  pc.clip = cfg.clip;
  pc.value_coef = cfg.value_coef;
  pc.entropy_coef = cfg.entropy_coef;
  Mat o, a, m, e, demo_o, demo_a;
  Row lp, adv, ret, vold;
  std::vector<Eigen::Index> bc_idx(static_cast<size_t>(std::max(1, cfg.minibatch)));
  UpdateStats sum;
  auto loss = [&](Net& n, SampleRange r, double* stats) {
    const nn::PpoStats st = n.ppo_loss(cols(o, r), cols(a, r), cols(lp, r), cols(adv, r), cols(ret, r), cols(vold, r), pc);
    stats[0] = st.policy_loss, stats[1] = st.value_loss, stats[2] = st.approx_kl;
    if (cfg.mirror_coef > 0) n.mirror_loss(cols(o, r), cols(m, r), static_cast<float>(cfg.mirror_coef));
    // BC on as many demo samples, and DAgger's on the minibatch's own states labelled by ORCA.
    if (cfg.bc_coef > 0) add_bc_term(n, cols(demo_o, r), cols(demo_a, r), cfg.bc_coef);
    if (cfg.dagger_coef > 0) add_bc_term(n, cols(o, r), cols(e, r), cfg.dagger_coef);
  };
  auto minibatch_step = [&](const std::vector<Eigen::Index>& idx, size_t from, size_t count) {
    gather(b.obs, idx, from, count, o);
    gather(b.act, idx, from, count, a);
    gather(b.logp, idx, from, count, lp);
    gather(b.adv, idx, from, count, adv);
    gather(b.ret, idx, from, count, ret);
    gather(b.values, idx, from, count, vold);
    normalise_advantages(adv);
    if (cfg.mirror_coef > 0) gather(b.mirrored, idx, from, count, m);
    if (cfg.dagger_coef > 0) gather(b.expert_act, idx, from, count, e);
    if (cfg.bc_coef > 0) {
      for (size_t j = 0; j < count; ++j)
        bc_idx[j] = static_cast<Eigen::Index>(rng.engine()() % static_cast<std::uint64_t>(demo_obs.cols()));
      gather(demo_obs, bc_idx, 0, count, demo_o);
      gather(demos.actions(), bc_idx, 0, count, demo_a);
    }
    const std::vector<double> st = chunked_gradient(net, o.cols(), cfg.grad_chunk, cfg.threads, 3, loss);
    if (cfg.max_grad_norm > 0) nn::clip_grad_norm<float>(net.grads(), cfg.max_grad_norm);
    adam.step(net.params(), net.grads());
    sum.policy_loss += st[0];
    sum.value_loss += st[1];
    sum.kl += st[2];
  };
  const int batches = for_each_minibatch(cfg.epochs, b.size(), cfg.minibatch, rng, minibatch_step);
  if (batches) sum.policy_loss /= batches, sum.value_loss /= batches, sum.kl /= batches;
  return sum;
}

}  // namespace cg::learn
