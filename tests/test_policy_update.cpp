// The policy-update steps of a GAIL iteration (learning/gail/policy_update.h): the advantage
// normaliser on hand-computed numbers, one TRPO step on a fixed batch, and the chunked
// (data-parallel) gradient of learning/gail/data_parallel.h.
#include <doctest/doctest.h>

#include <cmath>

#include "learning/config.h"
#include "learning/demo_buffer.h"
#include "learning/gail/batch.h"
#include "learning/gail/data_parallel.h"
#include "learning/gail/policy_update.h"
#include "learning/policy.h"

using namespace cg::learn;
namespace nn = cg::nn;

TEST_CASE("advantage normaliser: zero mean, unit population std, hand-computed values") {
  // {1, 2, 3, 6}: mean 3, population variance (4 + 1 + 0 + 9) / 4 = 3.5.
  Eigen::RowVectorXf a(4);
  a << 1, 2, 3, 6;
  normalise_advantages(a);
  const double s = std::sqrt(3.5);
  CHECK(a(0) == doctest::Approx(-2 / s));
  CHECK(a(1) == doctest::Approx(-1 / s));
  CHECK(a(2) == doctest::Approx(0.0).epsilon(1e-6));
  CHECK(a(3) == doctest::Approx(3 / s));
  CHECK(a.mean() == doctest::Approx(0.0).epsilon(1e-6));
  // A constant batch becomes zeros (the 1e-8 keeps it finite); one sample is left alone.
  Eigen::RowVectorXf c = Eigen::RowVectorXf::Constant(5, 2.5f);
  normalise_advantages(c);
  CHECK(c.allFinite());
  CHECK(c.norm() == 0.0f);
  Eigen::RowVectorXf one(1);
  one << 7;
  normalise_advantages(one);
  CHECK(one(0) == 7.0f);
}

TEST_CASE("one TRPO step: KL within the limit, surrogate improved, value head untouched") {
  TrainConfig cfg = default_config(Algo::GailTrpo);
  cfg.policy_hidden = {16, 16};
  cfg.init_log_std = -0.5;
  NavPolicy policy(cfg);
  auto& net = policy.net();
  const Eigen::Index dim = policy.spec().dim(), N = 256;
  nn::Rng rng(3);
  Batch b;
  b.obs = Eigen::MatrixXf::Random(dim, N);
  net.sample(net.mean(b.obs), rng, b.act);
  net.log_prob(b.obs, b.act, b.logp);
  // Advantage: how far the sampled action points along +x (a learnable direction).
  b.adv = b.act.row(0) - Eigen::RowVectorXf::Constant(N, b.act.row(0).mean());
  Eigen::RowVectorXf adv = b.adv;
  normalise_advantages(adv);
  net.zero_grad();
  const double before = net.surrogate_loss(b.obs, b.act, b.logp, adv, false);
  const Eigen::MatrixXf mean_old = net.mean(b.obs);
  const Eigen::VectorXf log_std_old = net.log_std();
  const Eigen::VectorXf value_before = net.params().tail(net.size() - net.policy_size());

  const UpdateStats st = trpo_update(policy, cfg, b);
  const double after = net.surrogate_loss(b.obs, b.act, b.logp, adv, false);
  const double kl = net.kl_loss(b.obs, mean_old, log_std_old, false);
  CHECK(after < before);
  CHECK(st.policy_loss == doctest::Approx(after));
  CHECK(kl > 0);
  CHECK(kl <= cfg.accept_kl_ratio * cfg.max_kl);
  CHECK(st.kl == doctest::Approx(kl));
  // A natural-gradient step spends most of its trust region, not a sliver of it.
  CHECK(kl > 0.1 * cfg.max_kl);
  CHECK((net.params().tail(net.size() - net.policy_size()).array() == value_before.array()).all());
  // The mean moved toward +x, where the advantage is.
  CHECK(net.mean(b.obs).row(0).mean() > mean_old.row(0).mean());
}

TEST_CASE("PPO with dagger_coef: the mean moves to ORCA's labels; without it, zero advantages leave it as it was") {
  TrainConfig cfg = default_config(Algo::GailPpo);
  cfg.policy_hidden = {16, 16};
  cfg.epochs = 50;
  cfg.minibatch = 64;
  const Eigen::Index N = 128;
  auto run = [&](double dagger) {
    TrainConfig c = cfg;
    c.dagger_coef = dagger;
    NavPolicy policy(c);
    auto& net = policy.net();
    nn::Rng rng(4);
    Batch b;
    b.obs = Eigen::MatrixXf::Random(policy.spec().dim(), N);
    net.sample(net.mean(b.obs), rng, b.act);
    net.log_prob(b.obs, b.act, b.logp);
    b.adv = Eigen::RowVectorXf::Zero(N);  // no policy-gradient signal at all
    b.values = b.ret = Eigen::RowVectorXf::Zero(N);
    b.expert_act = Eigen::MatrixXf(2, N);
    b.expert_act.row(0).setConstant(0.5f);  // ORCA's action in the goal frame, every state
    b.expert_act.row(1).setConstant(0.2f);
    const Eigen::MatrixXf before = net.mean(b.obs);
    nn::Adam<float> adam(net.size(), nn::AdamConfig{1e-3});
    const SequentialDemoBuffer no_demos(cg::TrajectorySet{}, policy.spec(), [](int, int) { return DemoAgentInfo{}; });
    ppo_update(policy, adam, c, b, no_demos, Eigen::MatrixXf(), rng);
    const Eigen::MatrixXf after = net.mean(b.obs);
    return std::pair{(before - b.expert_act).squaredNorm() / N, (after - b.expert_act).squaredNorm() / N};
  };
  const auto [off_before, off_after] = run(0.0);
  CHECK(off_after == doctest::Approx(off_before).epsilon(1e-6));
  const auto on = run(1.0);  // not a structured binding: CAPTURE's lambda cannot name one in clang 14
  const double on_before = on.first, on_after = on.second;
  CAPTURE(on_before);
  CAPTURE(on_after);
  CHECK(on_after < 0.5 * on_before);
}

TEST_CASE("bc_epoch on labelled samples: a refit moves the mean to the labels") {
  TrainConfig cfg = default_config(Algo::CrowdGail);
  cfg.policy_hidden = {16, 16};
  cfg.lstm_hidden = 8;
  cfg.minibatch = 64;
  NavPolicy policy(cfg);
  auto& net = policy.net();
  const Eigen::Index N = 256;
  const Eigen::MatrixXf obs = Eigen::MatrixXf::Random(policy.spec().dim(), N);
  // A teacher's labels that depend on the state: (0.6, 0.3 sign(first input)).
  Eigen::MatrixXf labels(2, N);
  for (Eigen::Index k = 0; k < N; ++k) labels.col(k) << 0.6f, obs(0, k) > 0 ? 0.3f : -0.3f;
  const double before = (net.mean(obs) - labels).squaredNorm() / N;
  nn::Adam<float> adam(net.size(), nn::AdamConfig{1e-3});
  nn::Rng rng(6);
  double first = 0, last = 0;
  for (int e = 0; e < 100; ++e) {
    last = bc_epoch(policy, adam, cfg, obs, labels, Eigen::MatrixXf(), rng);
    if (e == 0) first = last;
  }
  const double after = (net.mean(obs) - labels).squaredNorm() / N;
  CAPTURE(before);
  CAPTURE(after);
  CHECK(after < 0.2 * before);
  CHECK(last < first);  // the NLL falls
}

TEST_CASE("chunked gradients: the minibatch's gradient up to rounding, the same bytes on any thread count") {
  TrainConfig cfg = default_config(Algo::MemoryGail);
  cfg.policy_hidden = {16, 16};
  cfg.lstm_hidden = 8;
  NavPolicy policy(cfg);
  auto& net = policy.net();
  const Eigen::Index dim = policy.spec().dim(), B = 100;  // chunks of 32: 32, 32, 32, 4
  nn::Rng rng(5);
  const Eigen::MatrixXf obs = Eigen::MatrixXf::Random(dim, B);
  Eigen::MatrixXf act;
  net.sample(net.mean(obs), rng, act);
  auto loss = [&](nn::ActorCritic<float>& n, SampleRange r, double* stats) {
    stats[0] = n.bc_loss(obs.middleCols(r.from, r.count), act.middleCols(r.from, r.count));
  };
  // Whole: the gradient as one product, what chunk 0 and a chunk of at least B compute.
  net.zero_grad();
  const double whole_loss = net.bc_loss(obs, act);
  const Eigen::VectorXf whole = net.grads();
  for (int chunk : {0, 100, 1000}) {
    CHECK(chunked_gradient(net, B, chunk, 1, 1, loss)[0] == whole_loss);
    CHECK((net.grads().array() == whole.array()).all());
  }
  // Four chunks weighted 32/100, ..., 4/100: the same gradient to float rounding.
  const double chunked_loss = chunked_gradient(net, B, 32, 1, 1, loss)[0];
  const Eigen::VectorXf one_thread = net.grads();
  CHECK(chunked_loss == doctest::Approx(whole_loss).epsilon(1e-6));
  CHECK((one_thread - whole).norm() <= 1e-5f * whole.norm());
  CHECK((one_thread.array() != whole.array()).any());  // the chunk path ran: other rounding
  for (int threads : {2, 3}) {
    CHECK(chunked_gradient(net, B, 32, threads, 1, loss)[0] == chunked_loss);
    CHECK((net.grads().array() == one_thread.array()).all());
  }
}
