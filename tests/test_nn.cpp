// Neural-network core: central-difference gradient checks in double for every layer and
// loss, the Fisher-vector product against finite differences of the KL gradient, Adam
// against a hand-computed step, checkpoints (round trip and every failure class), the
// running normaliser and determinism.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <string>

#include "learning/nn/checkpoint.h"
#include "learning/nn/layers.h"
#include "learning/nn/losses.h"
#include "learning/nn/models.h"
#include "learning/nn/normalizer.h"
#include "learning/nn/optim.h"
#include "sim/util/atomic_file.h"
#include "sim/util/errors.h"
#include "temp_dir.h"
#include "tests/grad_check.h"

using namespace cg::nn;
using Md = Mat<double>;
using Vd = Vec<double>;
using Rd = Row<double>;
namespace fs = std::filesystem;

namespace {

using namespace cg::nn::testing;

std::string temp_path(const std::string& name) {
  const fs::path dir = cg::test::scratch_path("nn");
  fs::create_directories(dir);
  return (dir / name).string();
}

}  // namespace

TEST_CASE("Linear, Tanh and ReLU backward match central differences") {
  Rng rng(1);
  ParamLayout layout;
  Linear<double> lin(4, 3, layout);
  Vd p(layout.size), g = Vd::Zero(layout.size);
  lin.bind(p.data(), g.data());
  lin.init(1.3, rng);
  lin.b() = random_mat(3, 1, rng);
  Md X = random_mat(4, 6, rng), R = random_mat(3, 6, rng), Y, dX;
  auto loss = [&] {
    lin.forward(X, Y);
    return (Y.array() * R.array()).sum();
  };
  loss();
  lin.backward(X, R, &dX);
  CHECK(rel_error(g, numeric_grad(p.data(), p.size(), loss)) < kTol);
  CHECK(rel_error(flat(dX), numeric_grad(X.data(), X.size(), loss)) < kTol);

  Md Z = random_mat(5, 4, rng, 2.0), Rz = random_mat(5, 4, rng), A, dZ;
  auto tanh_loss = [&] {
    Tanh<double>::forward(Z, A);
    return (A.array() * Rz.array()).sum();
  };
  tanh_loss();
  Tanh<double>::backward(A, Rz, dZ);
  CHECK(rel_error(flat(dZ), numeric_grad(Z.data(), Z.size(), tanh_loss)) < kTol);

  for (Index i = 0; i < Z.size(); ++i)  // keep ReLU inputs away from the kink at 0
    if (std::abs(Z(i)) < 0.1) Z(i) = Z(i) < 0 ? -0.5 : 0.5;
  auto relu_loss = [&] {
    ReLU<double>::forward(Z, A);
    return (A.array() * Rz.array()).sum();
  };
  relu_loss();
  ReLU<double>::backward(A, Rz, dZ);
  CHECK(rel_error(flat(dZ), numeric_grad(Z.data(), Z.size(), relu_loss)) < kTol);
  CHECK((dZ.array() == 0).count() == (Z.array() < 0).count());
}

TEST_CASE("orthogonal initialisation is orthogonal and seeded") {
  Rng a(7), b(7);
  Mat<double> W(6, 4), V(6, 4);
  orthogonal_init<double>(MatMap<double>(W.data(), 6, 4), 2.0, a);
  orthogonal_init<double>(MatMap<double>(V.data(), 6, 4), 2.0, b);
  CHECK((W.transpose() * W - 4.0 * Md::Identity(4, 4)).norm() < 1e-12);
  CHECK(W == V);
  Mat<double> U(3, 5);
  orthogonal_init<double>(MatMap<double>(U.data(), 3, 5), 1.0, a);
  CHECK((U * U.transpose() - Md::Identity(3, 3)).norm() < 1e-12);
}

TEST_CASE("MLP backward, R-op and double backward match central differences") {
  for (Activation act : {Activation::Tanh, Activation::ReLU}) {
    CAPTURE(static_cast<int>(act));
    Rng rng(2);
    ParamLayout layout;
    Mlp<double> mlp({4, 6, 5, 1}, act, layout);
    Vd p(layout.size), g = Vd::Zero(layout.size);
    mlp.bind(p.data(), g.data());
    mlp.init(rng, 1.2, 1.0);
    p += 0.1 * random_mat(p.size(), 1, rng);  // non-zero biases
    Md X = random_mat(4, 5, rng), R = random_mat(1, 5, rng), dX;
    auto loss = [&] { return (mlp.forward(X).array() * R.array()).sum(); };
    loss();
    mlp.backward(R, &dX);
    CHECK(rel_error(g, numeric_grad(p.data(), p.size(), loss)) < kTol);
    CHECK(rel_error(flat(dX), numeric_grad(X.data(), X.size(), loss)) < kTol);

    // Forward mode: dY along (v, dX) equals the directional finite difference.
    const Md v = random_mat(p.size(), 1, rng), tX = random_mat(4, 5, rng);
    Md dY;
    mlp.forward(X);
    mlp.jvp(v.data(), &tX, dY);
    const double h = 1e-6;
    p += h * v;
    X += h * tX;
    const Md yp = mlp.forward(X);
    p -= 2 * h * v;
    X -= 2 * h * tX;
    const Md ym = mlp.forward(X);
    p += h * v;
    X += h * tX;
    CHECK(rel_error(flat(dY), flat((yp - ym) / (2 * h))) < kTol);

    // Input gradient against finite differences in x, then its double backward:
    // P = Σ Q ⊙ ∇_x y must differentiate correctly in θ and x.
    mlp.forward(X);
    const Md G = mlp.input_gradient();
    CHECK(rel_error(flat(G), numeric_grad(X.data(), X.size(), [&] { return mlp.forward(X).sum(); })) < kTol);
    const Md Q = random_mat(4, 5, rng);
    auto pen = [&] {
      mlp.forward(X);
      return (mlp.input_gradient().array() * Q.array()).sum();
    };
    g.setZero();
    pen();
    mlp.input_gradient_backward(Q, &dX);
    CHECK(rel_error(g, numeric_grad(p.data(), p.size(), pen)) < kTol);
    if (act == Activation::Tanh) CHECK(rel_error(flat(dX), numeric_grad(X.data(), X.size(), pen)) < kTol);
  }
}

TEST_CASE("LSTM BPTT over a window of 5 and its R-op match central differences") {
  Rng rng(3);
  const Index I = 3, H = 4, T = 5, B = 3;
  ParamLayout layout;
  Lstm<double> lstm(I, H, layout);
  Vd p(layout.size), g = Vd::Zero(layout.size);
  lstm.bind(p.data(), g.data());
  lstm.init(rng);
  p += 0.2 * random_mat(p.size(), 1, rng);
  Md X = random_mat(T * I, B, rng), R = random_mat(H, B, rng), dX;
  auto loss = [&] { return (lstm.forward(X).array() * R.array()).sum(); };
  loss();
  lstm.backward(R, &dX);
  CHECK(rel_error(g, numeric_grad(p.data(), p.size(), loss)) < kTol);
  CHECK(rel_error(flat(dX), numeric_grad(X.data(), X.size(), loss)) < kTol);

  const Md v = random_mat(p.size(), 1, rng), tX = random_mat(T * I, B, rng);
  Md dh;
  lstm.forward(X);
  lstm.jvp(v.data(), &tX, dh);
  const double h = 1e-6;
  p += h * v;
  X += h * tX;
  const Md hp = lstm.forward(X);
  p -= 2 * h * v;
  X -= 2 * h * tX;
  const Md hm = lstm.forward(X);
  CHECK(rel_error(flat(dh), flat((hp - hm) / (2 * h))) < kTol);
}

TEST_CASE("LSTM forward equals the equations written out naively, at batch 1 and batch B") {
  // Guards the fused per-sample gate loops and the one-product input projection: a plain
  // double loop over i, f, g, o with std::exp / std::tanh must give the same h_T.
  Rng rng(31);
  const Index I = 5, H = 8, T = 4, B = 6;
  ParamLayout layout;
  Lstm<double> lstm(I, H, layout);
  Vd p(layout.size), g = Vd::Zero(layout.size);
  lstm.bind(p.data(), g.data());
  lstm.init(rng);
  p += 0.3 * random_mat(p.size(), 1, rng);
  const Md X = random_mat(T * I, B, rng);
  const Eigen::Map<const Md> W(p.data(), 4 * H, I + H);
  const Eigen::Map<const Vd> bias(p.data() + 4 * H * (I + H), 4 * H);
  auto sigmoid = [](double x) { return 1.0 / (1.0 + std::exp(-x)); };
  Md ref(H, B);
  for (Index b = 0; b < B; ++b) {
    Vd h = Vd::Zero(H), c = Vd::Zero(H), xh(I + H);
    for (Index t = 0; t < T; ++t) {
      xh << X.col(b).segment(t * I, I), h;
      const Vd u = W * xh + bias;
      for (Index k = 0; k < H; ++k) {
        c(k) = sigmoid(u(H + k)) * c(k) + sigmoid(u(k)) * std::tanh(u(2 * H + k));
        h(k) = sigmoid(u(3 * H + k)) * std::tanh(c(k));
      }
    }
    ref.col(b) = h;
  }
  CHECK((lstm.forward(X) - ref).cwiseAbs().maxCoeff() < 1e-12);
  for (Index b = 0; b < B; ++b) {
    const Md one = X.col(b);
    CHECK((lstm.forward(one) - ref.col(b)).cwiseAbs().maxCoeff() < 1e-12);
  }
}

namespace {
// h_T of one window by the general path of Lstm::forward, written out: the lazy input
// projection of all steps, Eigen's matrix-vector product W_h h_{t-1} added per step, then
// lstm_cell_forward. The fused batch-1 step must reproduce its bits.
template <class S>
Mat<S> lstm_general_path(const S* w, Index I, Index H, const Mat<S>& X) {
  const Index T = X.rows() / I;
  const Eigen::Map<const Mat<S>> W(w, 4 * H, I + H);
  const S* bias = w + 4 * H * (I + H);
  Mat<S> xh(I + H, T), gates(4 * H, T), c(H, T), tc(H, T), hT(H, 1);
  for (Index t = 0; t < T; ++t) xh.block(0, t, I, 1) = X.middleRows(t * I, I);
  xh.block(I, 0, H, 1).setZero();
  gates.noalias() = W.leftCols(I).lazyProduct(xh.topRows(I));
  for (Index t = 0; t < T; ++t) {
    if (t > 0) gates.col(t).noalias() += W.rightCols(H) * xh.col(t).tail(H);
    S* h = t + 1 < T ? &xh(I, t + 1) : hT.data();
    lstm_cell_forward<S>(H, bias, &gates(0, t), t > 0 ? &c(0, t - 1) : nullptr, &c(0, t), &tc(0, t), h);
  }
  return hT;
}

template <class S>
void check_lstm_b1_bits(Index H, Rng& rng) {
  const Index I = 5, T = 8;
  ParamLayout layout;
  Lstm<S> lstm(I, H, layout);
  Vec<S> p(layout.size), g = Vec<S>::Zero(layout.size);
  lstm.bind(p.data(), g.data());
  lstm.init(rng);
  p += (0.3 * random_mat(p.size(), 1, rng)).template cast<S>();
  // Consecutive windows start their sweeps over the packed W_h in alternating directions (7
  // steps read W_h per window), and new weights are packed again after weights_changed().
  for (int round = 0; round < 2; ++round) {
    for (double scale : {0.5, 3.0, 20.0}) {  // 20: pre-activations below -9 (the logistic's exp branch) and saturated
      const Mat<S> X = (scale * random_mat(T * I, 1, rng)).template cast<S>();
      const Mat<S> ref = lstm_general_path<S>(p.data(), I, H, X);
      const Mat<S> got = lstm.forward(X);
      REQUIRE(got.size() == ref.size());
      CHECK(std::memcmp(got.data(), ref.data(), sizeof(S) * static_cast<std::size_t>(H)) == 0);
    }
    p += (0.3 * random_mat(p.size(), 1, rng)).template cast<S>();
    lstm.weights_changed();
  }
}
}  // namespace

TEST_CASE("LSTM forward at batch 1 (the fused step) gives the general path's bits") {
  // The fused step applies when H is a whole number of packets below 128 (AVX-512: 16 floats;
  // 48 takes a block of two packets and one of one); 13 and 128 (Eigen sums 128 columns in
  // blocks) take the general path itself.
  Rng rng(33);
  for (Index H : {64, 48, 32, 16, 13, 128}) {
    CAPTURE(H);
    check_lstm_b1_bits<float>(H, rng);
    check_lstm_b1_bits<double>(H, rng);
  }
}

TEST_CASE("batch-1 inference after a parameter update uses the new LSTM weights") {
  // The batch-1 LSTM reads a packed copy of W_h; writing through the models' params() (as
  // Adam, TRPO's line search and checkpoint loading do) must make the next call repack it.
  // A copy of the model has never packed anything, so its result is the reference.
  Rng rng(34);
  ActorCriticDef def;
  def.obs = {5, 8, 5};
  def.lstm_hidden = 64;
  def.critic = CriticInput::OwnLstm;
  ActorCritic<float> ac(def, 9);
  DiscriminatorDef ddef;
  ddef.obs = def.obs;
  ddef.lstm_hidden = 64;
  Discriminator<float> disc(ddef, 10);
  const Mat<float> obs = random_mat(def.obs.rows(), 1, rng).cast<float>();
  const Mat<float> x = random_mat(disc.input_rows(), 1, rng).cast<float>();
  for (int update = 0; update < 3; ++update) {
    CAPTURE(update);
    const Mat<float> m = ac.mean(obs);
    const Mat<float> m_ref = ActorCritic<float>(ac).mean(obs);
    CHECK(std::memcmp(m.data(), m_ref.data(), sizeof(float) * static_cast<std::size_t>(m.size())) == 0);
    const float d = disc.logits(x)(0, 0);
    CHECK(std::memcmp(&d, &Discriminator<float>(disc).logits(x)(0, 0), sizeof(float)) == 0);
    ac.params() += (0.05 * random_mat(ac.size(), 1, rng)).cast<float>();
    disc.params() += (0.05 * random_mat(disc.size(), 1, rng)).cast<float>();
  }
}

TEST_CASE("batch-1 fast paths (matrix-vector) equal the batched path in float") {
  // Inference at batch 1 takes Eigen's matrix-vector products; training at batch B the GEMMs.
  // Both must give the same numbers up to float rounding.
  Rng rng(32);
  ActorCriticDef mem;
  mem.obs = {5, 8, 5};
  mem.lstm_hidden = 64;
  ActorCriticDef mlp;
  mlp.obs = {5, 0, 0};
  for (const ActorCriticDef& def : {mem, mlp}) {
    ActorCritic<float> ac(def, 7);
    ac.params() += (0.1 * random_mat(ac.size(), 1, rng)).cast<float>();
    const Mat<float> obs = random_mat(def.obs.rows(), 9, rng).cast<float>();
    const Mat<float> batched = ac.mean(obs);
    for (Index j = 0; j < obs.cols(); ++j) {
      const Mat<float> one = obs.col(j);
      const Mat<float> m = ac.mean(one);
      CHECK((m - batched.col(j)).cwiseAbs().maxCoeff() <= 1e-5f * (1.0f + batched.cwiseAbs().maxCoeff()));
    }
  }
  DiscriminatorDef ddef;
  ddef.obs = {5, 8, 5};
  ddef.lstm_hidden = 64;
  ddef.hidden = {64, 64};
  Discriminator<float> disc(ddef, 8);
  const Mat<float> x = random_mat(disc.input_rows(), 9, rng).cast<float>();
  const Mat<float> batched = disc.logits(x);
  for (Index j = 0; j < x.cols(); ++j) {
    const Mat<float> one = x.col(j);
    CHECK(std::abs(disc.logits(one)(0, 0) - batched(0, j)) <= 1e-5f * (1.0f + std::abs(batched(0, j))));
  }
  // BPTT at batch 1 (matrix-vector) summed over the columns equals BPTT over the whole batch.
  ParamLayout layout;
  Lstm<double> lstm(5, 16, layout);
  Vd p(layout.size), g = Vd::Zero(layout.size);
  lstm.bind(p.data(), g.data());
  lstm.init(rng);
  const Md X = random_mat(8 * 5, 4, rng), R = random_mat(16, 4, rng);
  Md dX;
  lstm.forward(X);
  lstm.backward(R, &dX);
  const Vd g_batch = g;
  g.setZero();
  for (Index j = 0; j < X.cols(); ++j) {
    Md dx1;
    lstm.forward(Md(X.col(j)));
    lstm.backward(Md(R.col(j)), &dx1);
    CHECK((dx1 - dX.col(j)).cwiseAbs().maxCoeff() < 1e-12);
  }
  CHECK((g - g_batch).cwiseAbs().maxCoeff() < 1e-12);
}

TEST_CASE("Gaussian head: log-prob, NLL and KL gradients; entropy and sampling") {
  Rng rng(4);
  Md mu = random_mat(2, 6, rng), a = random_mat(2, 6, rng), mu_old = random_mat(2, 6, rng);
  Vd ls(2), ls_old(2);
  ls << -0.3, 0.4;
  ls_old << 0.1, -0.2;
  const Rd w = random_mat(1, 6, rng);
  Rd logp;
  auto lp_loss = [&] {
    gaussian_log_prob<double>(mu, ls, a, logp);
    return logp.dot(w);
  };
  lp_loss();
  Md dmu;
  Vd dls = Vd::Zero(2);
  gaussian_log_prob_backward<double>(mu, ls, a, w, dmu, dls);
  CHECK(rel_error(flat(dmu), numeric_grad(mu.data(), mu.size(), lp_loss)) < kTol);
  CHECK(rel_error(dls, numeric_grad(ls.data(), 2, lp_loss)) < kTol);
  // Against the closed form for one sample (logp of the unperturbed inputs).
  lp_loss();
  const double z0 = (a(0, 0) - mu(0, 0)) / std::exp(ls(0)), z1 = (a(1, 0) - mu(1, 0)) / std::exp(ls(1));
  CHECK(std::abs(logp(0) - (-0.5 * (z0 * z0 + z1 * z1) - ls.sum() - std::log(2 * M_PI))) < 1e-12);
  CHECK(gaussian_entropy<double>(ls) == doctest::Approx(ls.sum() + 1.0 + std::log(2 * M_PI)).epsilon(1e-12));

  Md dmu2;
  dls.setZero();
  gaussian_nll_loss<double>(mu, ls, a, dmu2, dls);
  auto nll = [&] {
    Md d;
    Vd s = Vd::Zero(2);
    return gaussian_nll_loss<double>(mu, ls, a, d, s);
  };
  CHECK(rel_error(flat(dmu2), numeric_grad(mu.data(), mu.size(), nll)) < kTol);
  CHECK(rel_error(dls, numeric_grad(ls.data(), 2, nll)) < kTol);

  auto kl = [&] {
    Md d;
    Vd s = Vd::Zero(2);
    return gaussian_kl_loss<double>(mu_old, ls_old, mu, ls, d, s);
  };
  dls.setZero();
  gaussian_kl_loss<double>(mu_old, ls_old, mu, ls, dmu2, dls);
  CHECK(rel_error(flat(dmu2), numeric_grad(mu.data(), mu.size(), kl)) < kTol);
  CHECK(rel_error(dls, numeric_grad(ls.data(), 2, kl)) < kTol);
  Rd klrow;
  gaussian_kl<double>(mu, ls, mu, ls, klrow);
  CHECK(klrow.cwiseAbs().maxCoeff() < 1e-15);

  // Sampling: seeded, with the requested moments.
  Rng r1(9), r2(9);
  Md big_mu = Md::Zero(2, 20000), s1, s2;
  gaussian_sample<double>(big_mu, ls, r1, s1);
  gaussian_sample<double>(big_mu, ls, r2, s2);
  CHECK(s1 == s2);
  const double sd0 = std::sqrt(s1.row(0).squaredNorm() / 20000.0);
  CHECK(sd0 == doctest::Approx(std::exp(ls(0))).epsilon(0.03));
}

TEST_CASE("PPO clipped surrogate, TRPO surrogate, value and BCE losses match central differences") {
  Rng rng(5);
  const Index B = 8;
  Rd logp = random_mat(1, B, rng, 0.5), logp_old(B), adv = random_mat(1, B, rng);
  // Ratios spread over both sides of the clip range, none within 1e-2 of a kink.
  const double ratios[B] = {0.5, 0.9, 1.05, 1.3, 0.7, 1.1, 1.25, 0.95};
  for (Index b = 0; b < B; ++b) logp_old(b) = logp(b) - std::log(ratios[b]);
  adv(0) = -1.0;
  adv(3) = 1.0;
  Rd d;
  double cf = 0;
  ppo_clip_loss<double>(logp, logp_old, adv, 0.2, d, &cf);
  auto ppo = [&] {
    Rd t;
    return ppo_clip_loss<double>(logp, logp_old, adv, 0.2, t);
  };
  CHECK(rel_error(d.transpose(), numeric_grad(logp.data(), B, ppo)) < kTol);
  CHECK(cf == doctest::Approx(4.0 / 8.0));  // 0.5, 1.3, 0.7 and 1.25 are outside [0.8, 1.2]
  CHECK(d(0) == 0.0);                       // r < 1-ε with A < 0: the clipped branch is the min
  CHECK(d(3) == 0.0);                       // r > 1+ε with A > 0: likewise
  CHECK(d(1) != 0.0);
  surrogate_loss<double>(logp, logp_old, adv, d);
  auto sur = [&] {
    Rd t;
    return surrogate_loss<double>(logp, logp_old, adv, t);
  };
  CHECK(rel_error(d.transpose(), numeric_grad(logp.data(), B, sur)) < kTol);

  Rd v = random_mat(1, B, rng), ret = random_mat(1, B, rng), v_old = v;
  const double shifts[B] = {0.5, -0.5, 0.1, -0.05, 0.3, -0.3, 0.02, 0.15};
  for (Index b = 0; b < B; ++b) v_old(b) = v(b) - shifts[b];
  for (const Rd* vo : {static_cast<const Rd*>(nullptr), static_cast<const Rd*>(&v_old)}) {
    const RowRef<double> vo_ref = vo ? RowRef<double>(*vo) : RowRef<double>(v);
    const RowRef<double>* vo_ptr = vo ? &vo_ref : nullptr;
    value_loss<double>(v, ret, vo_ptr, 0.2, d);
    auto vl = [&] {
      Rd t;
      return value_loss<double>(v, ret, vo_ptr, 0.2, t);
    };
    CHECK(rel_error(d.transpose(), numeric_grad(v.data(), B, vl)) < kTol);
  }

  Rd logits = random_mat(1, B, rng, 3.0), labels(B);
  for (Index b = 0; b < B; ++b) labels(b) = b % 2;
  const double l = bce_logits_loss<double>(logits, labels, d);
  auto bce = [&] {
    Rd t;
    return bce_logits_loss<double>(logits, labels, t);
  };
  CHECK(rel_error(d.transpose(), numeric_grad(logits.data(), B, bce)) < kTol);
  double direct = 0;
  for (Index b = 0; b < B; ++b) {
    const double s = 1 / (1 + std::exp(-logits(b)));
    direct -= labels(b) * std::log(s) + (1 - labels(b)) * std::log(1 - s);
  }
  CHECK(l == doctest::Approx(direct / B).epsilon(1e-12));
  Rd huge(2), ones = Rd::Ones(2);
  huge << 800.0, -800.0;  // stable far into saturation
  CHECK(std::isfinite(bce_logits_loss<double>(huge, ones, d)));
}

namespace {

ActorCriticDef small_memory_def() {
  ActorCriticDef def;
  def.obs = {3, 5, 2};  // state 3, window 5 x 2
  def.action_dim = 2;
  def.lstm_hidden = 4;
  def.hidden = {5, 4};
  def.init_log_std = -0.2;
  return def;
}

// Gradient of a model-level loss: analytic (grads() after one call) vs central differences.
template <class Model>
double model_grad_error(Model& m, const std::function<double()>& loss) {
  m.zero_grad();
  loss();
  const Vd analytic = m.grads();
  const Vd numeric = numeric_grad(m.params().data(), m.size(), loss);
  return rel_error(analytic, numeric);
}

}  // namespace

TEST_CASE("ActorCritic losses (PPO, value, BC, mirror, KL) match central differences, with and without LSTM") {
  for (bool with_lstm : {true, false}) {
    CAPTURE(with_lstm);
    ActorCriticDef def = small_memory_def();
    if (!with_lstm) def.lstm_hidden = 0;  // the flattened window goes through the MLP
    ActorCritic<double> ac(def, 11);
    Rng rng(6);
    ac.params() += 0.3 * random_mat(ac.size(), 1, rng);
    const Index B = 6;
    const Md obs = random_mat(def.obs.rows(), B, rng);
    Md actions;
    ac.sample(ac.mean(obs), rng, actions);
    Rd logp_old;
    ac.log_prob(obs, actions, logp_old);
    const double ratios[B] = {0.6, 0.9, 1.1, 1.35, 0.97, 1.15};
    for (Index b = 0; b < B; ++b) logp_old(b) -= std::log(ratios[b]);
    const Rd adv = random_mat(1, B, rng), ret = random_mat(1, B, rng), v_old = random_mat(1, B, rng);
    PpoConfig cfg;
    cfg.entropy_coef = 0.01;
    auto ppo = [&] { return ac.ppo_loss(obs, actions, logp_old, adv, ret, v_old, cfg).loss; };
    CHECK(model_grad_error(ac, ppo) < kTol);
    CHECK(model_grad_error(ac, [&] { return ac.surrogate_loss(obs, actions, logp_old, adv, true); }) < kTol);
    CHECK(model_grad_error(ac, [&] { return ac.value_loss(obs, ret); }) < kTol);
    CHECK(model_grad_error(ac, [&] { return ac.bc_loss(obs, actions); }) < kTol);
    const Md mirrored = random_mat(def.obs.rows(), B, rng);
    CHECK(model_grad_error(ac, [&] { return ac.mirror_loss(obs, mirrored, 1.7); }) < kTol);
    const Md mean_old = ac.mean(obs) + 0.2 * random_mat(2, B, rng);
    const Vd ls_old = ac.log_std() + Vd::Constant(2, 0.1);
    CHECK(model_grad_error(ac, [&] { return ac.kl_loss(obs, mean_old, ls_old, true); }) < kTol);
    // The value head's parameters must not move the policy's distribution.
    ac.zero_grad();
    ac.bc_loss(obs, actions);
    CHECK(ac.grads().tail(ac.size() - ac.policy_size()).norm() == 0.0);
  }
}

TEST_CASE("the value loss never trains the actor's LSTM (own critic LSTM, or the actor's h detached)") {
  // Issue 11: with one shared LSTM the value loss of a cold critic rewrote the BC'd memory.
  for (CriticInput critic : {CriticInput::OwnLstm, CriticInput::Detached}) {
    CAPTURE(static_cast<int>(critic));
    ActorCriticDef def = small_memory_def();
    def.critic = critic;
    ActorCritic<double> ac(def, 11);
    Rng rng(8);
    ac.params() += 0.3 * random_mat(ac.size(), 1, rng);
    const Index B = 6, H = def.lstm_hidden, I = def.obs.window_dim;
    const Index actor_lstm = 4 * H * (I + H) + 4 * H;  // W: 4H x (I+H), b: 4H, first in the layout
    const Md obs = random_mat(def.obs.rows(), B, rng);
    Md actions;
    ac.sample(ac.mean(obs), rng, actions);
    Rd logp_old;
    ac.log_prob(obs, actions, logp_old);
    const Rd ret = 5.0 * random_mat(1, B, rng), v_old = random_mat(1, B, rng), zero_adv = Rd::Zero(B);
    // The value loss's gradient lies in the value parameters only, and is the true one there.
    ac.zero_grad();
    ac.value_loss(obs, ret);
    CHECK(ac.grads().head(ac.policy_size()).norm() == 0.0);
    CHECK(ac.grads().tail(ac.size() - ac.policy_size()).norm() > 0.0);
    const Vd analytic = ac.grads().tail(ac.size() - ac.policy_size());
    const Vd numeric = numeric_grad(ac.params().data(), ac.size(), [&] { return ac.value_loss(obs, ret); });
    CHECK(rel_error(analytic, numeric.tail(ac.size() - ac.policy_size())) < kTol);
    // A PPO step with zero advantages is a value-only step: the actor's LSTM stays put.
    PpoConfig cfg;
    const Vd lstm_before = ac.params().head(actor_lstm);
    const Vd policy_before = ac.params().head(ac.policy_size());
    const Vd value_before = ac.params().tail(ac.size() - ac.policy_size());
    Adam<double> adam(ac.size(), AdamConfig{1e-2});
    ac.zero_grad();
    ac.ppo_loss(obs, actions, logp_old, zero_adv, ret, v_old, cfg);
    adam.step(ac.params(), ac.grads());
    CHECK((ac.params().head(actor_lstm).array() == lstm_before.array()).all());
    CHECK((ac.params().head(ac.policy_size()).array() == policy_before.array()).all());
    CHECK((ac.params().tail(ac.size() - ac.policy_size()).array() != value_before.array()).any());
  }
  // Both forms are told apart in the architecture description (the checkpoint header).
  ActorCriticDef own = small_memory_def(), detached = small_memory_def();
  detached.critic = CriticInput::Detached;
  CHECK(ActorCritic<double>(own, 1).size() > ActorCritic<double>(detached, 1).size());
  CHECK(ActorCritic<double>(own, 1).describe() != ActorCritic<double>(detached, 1).describe());
}

TEST_CASE("Fisher-vector product equals finite differences of the KL gradient") {
  for (bool with_lstm : {true, false}) {
    CAPTURE(with_lstm);
    ActorCriticDef def = small_memory_def();
    if (!with_lstm) def.lstm_hidden = 0;
    ActorCritic<double> ac(def, 12);
    Rng rng(7);
    ac.params() += 0.3 * random_mat(ac.size(), 1, rng);
    const Md obs = random_mat(def.obs.rows(), 5, rng);
    const Md mean_old = ac.mean(obs);
    const Vd ls_old = ac.log_std();
    const Vd theta = ac.params();
    const Vd v = random_mat(ac.size(), 1, rng);
    Vd fvp;
    ac.zero_grad();
    ac.fisher_vector_product(obs, v, 0.0, fvp);
    CHECK(ac.grads().norm() == 0.0);  // grads() untouched
    auto kl_grad = [&](double step) {
      ac.params() = theta + step * v;
      ac.zero_grad();
      ac.kl_loss(obs, mean_old, ls_old, true);
      return Vd(ac.grads());
    };
    const double h = 1e-5;
    const Vd numeric = (kl_grad(h) - kl_grad(-h)) / (2 * h);
    ac.params() = theta;
    CHECK(rel_error(fvp, numeric) < kTol);
    Vd damped;
    ac.fisher_vector_product(obs, v, 0.1, damped);
    CHECK((damped - fvp - 0.1 * v).norm() < 1e-12);
  }
}

TEST_CASE("Discriminator BCE with and without gradient penalty matches central differences") {
  for (Index lstm_hidden : {Index(0), Index(4)}) {
    CAPTURE(lstm_hidden);
    DiscriminatorDef def;
    def.obs = {3, 5, 2};
    def.action_dim = 2;
    def.lstm_hidden = lstm_hidden;
    def.hidden = {6, 5};
    Discriminator<double> d(def, 13);
    Rng rng(8);
    d.params() += 0.3 * random_mat(d.size(), 1, rng);
    const Md expert = random_mat(d.input_rows(), 4, rng), policy = random_mat(d.input_rows(), 4, rng);
    for (double lambda : {0.0, 10.0}) {
      CAPTURE(lambda);
      auto loss = [&] {
        Rng interp_rng(99);  // the same interpolates at every evaluation
        return d.loss(expert, policy, lambda, interp_rng).loss;
      };
      CHECK(model_grad_error(d, loss) < kTol);
    }
    Rng r(99);
    const DiscStats st = d.loss(expert, policy, 10.0, r);
    CHECK(st.penalty > 0);
    CHECK(st.loss == doctest::Approx(st.bce + st.penalty));
    CHECK(st.expert_accuracy >= 0);
    CHECK(st.policy_accuracy <= 1);
  }
}

TEST_CASE("Adam matches a hand-computed PyTorch step; clipping scales to the max norm") {
  AdamConfig cfg;
  cfg.lr = 0.1;
  Adam<double> adam(2, cfg);
  Vd p(2), g(2);
  p << 1.0, -2.0;
  g << 0.5, -4.0;
  adam.step(p, g);
  // t = 1: m = 0.1 g, v = 0.001 g², m̂ = g, v̂ = g²: step = lr · g / (|g| + eps) per element.
  CHECK(p(0) == doctest::Approx(1.0 - 0.1 * 0.5 / (0.5 + 1e-8)).epsilon(1e-14));
  CHECK(p(1) == doctest::Approx(-2.0 + 0.1 * 4.0 / (4.0 + 1e-8)).epsilon(1e-14));
  g << 1.0, 2.0;
  adam.step(p, g);
  const double m0 = 0.9 * 0.05 + 0.1 * 1.0, v0 = 0.999 * 0.00025 + 0.001 * 1.0;
  const double step0 = 0.1 / (1 - 0.81) * m0 / (std::sqrt(v0) / std::sqrt(1 - 0.999 * 0.999) + 1e-8);
  CHECK(p(0) == doctest::Approx(1.0 - 0.1 * 0.5 / (0.5 + 1e-8) - step0).epsilon(1e-14));
  CHECK(adam.steps() == 2);

  Vd big(3);
  big << 3.0, 4.0, 0.0;
  CHECK(clip_grad_norm<double>(big, 0.5) == doctest::Approx(5.0));
  CHECK(big.norm() == doctest::Approx(0.5).epsilon(1e-6));
  Vd small(2);
  small << 0.1, 0.1;
  clip_grad_norm<double>(small, 0.5);
  CHECK(small(0) == 0.1);
}

TEST_CASE("RunningNorm: Welford merge equals the direct statistics; clip; round trip") {
  Rng rng(10);
  RunningNorm norm(3, 2.0);
  const Md a = random_mat(3, 50, rng, 3.0), b = random_mat(3, 70, rng, 3.0);
  norm.update<double>(a);
  norm.update<double>(b);
  Md all(3, 120);
  all << a, b;
  const Vd mean = all.rowwise().mean();
  const Vd var = (all.colwise() - mean).rowwise().squaredNorm() / 120.0;
  CHECK((norm.mean() - mean).norm() < 1e-12);
  CHECK((norm.var() - var).norm() < 1e-12);
  Md y;
  norm.normalize<double>(all, y);
  CHECK(y.cwiseAbs().maxCoeff() <= 2.0);
  CHECK(y(0, 0) == doctest::Approx(std::clamp((all(0, 0) - mean(0)) / std::sqrt(var(0) + 1e-8), -2.0, 2.0)));
  Checkpoint ck;
  norm.save(ck, "obs_norm");
  RunningNorm back(3);
  back.load(ck, "obs_norm", "x.ckpt");
  CHECK(back.mean() == norm.mean());
  CHECK(back.var() == norm.var());
  RunningNorm wrong(4);
  CHECK_THROWS_AS(wrong.load(ck, "obs_norm", "x.ckpt"), cg::InputError);
}

TEST_CASE("checkpoints round-trip bit-exactly and reject truncated, corrupt or mismatched files") {
  ActorCriticDef def = small_memory_def();
  ActorCritic<float> ac(def, 21);
  Adam<float> adam(ac.size());
  Rng rng(11);
  const Mat<float> obs = random_mat(def.obs.rows(), 4, rng).cast<float>();
  Mat<float> act;
  ac.sample(ac.mean(obs), rng, act);
  ac.zero_grad();
  ac.bc_loss(obs, act);
  adam.step(ac.params(), ac.grads());
  RunningNorm norm(def.obs.rows());
  norm.update<float>(obs);

  Checkpoint ck;
  ck.header = ac.describe();
  ck.set("algo", "memorygail");
  ck.put("params", ac.params());
  adam.save(ck, "adam");
  norm.save(ck, "obs_norm");
  const std::string path = temp_path("model.ckpt");
  save_checkpoint(path, ck);

  const Checkpoint back = load_checkpoint(path);
  require_header(back, ac.describe(), path);
  ActorCritic<float> restored(def, 999);
  read_array(back, "params", restored.size(), restored.params(), path);
  CHECK(std::memcmp(restored.params().data(), ac.params().data(), sizeof(float) * ac.size()) == 0);
  Adam<float> adam2(ac.size());
  adam2.load(back, "adam", path);
  CHECK(adam2.steps() == 1);
  CHECK(adam2.m() == adam.m());
  CHECK(adam2.v() == adam.v());
  CHECK(*back.find("algo") == "memorygail");
  save_checkpoint(temp_path("again.ckpt"), back);
  CHECK(cg::read_file(temp_path("again.ckpt")) == cg::read_file(path));  // byte-identical

  const std::string bytes = cg::read_file(path);
  auto expect_error = [&](const std::string& content, const std::string& needle) {
    const std::string bad = temp_path("bad.ckpt");
    { std::ofstream(bad, std::ios::binary) << content; }
    try {
      load_checkpoint(bad);
      FAIL("no error for " << needle);
    } catch (const cg::InputError& e) {
      CAPTURE(e.what());
      CHECK(std::string(e.what()).find(bad) == 0);
      CHECK(std::string(e.what()).find(needle) != std::string::npos);
    }
  };
  expect_error("", "bad magic");
  expect_error("hello world, not a checkpoint", "bad magic");
  expect_error(bytes.substr(0, 10), "truncated");
  expect_error(bytes.substr(0, bytes.size() / 2), "checksum");
  expect_error(bytes.substr(0, bytes.size() - 1), "checksum");
  std::string flipped = bytes;
  flipped[bytes.size() / 2] ^= 0x10;
  expect_error(flipped, "checksum");
  std::string newer = bytes;
  newer[8] = 2;
  expect_error(newer, "version 2");
  // A well-formed file (checksum right) whose array claims 2^40 values: refused before allocating.
  {
    std::string huge("CGNNCKPT", 8);
    const auto put = [&](std::uint64_t v, int n) {
      for (int k = 0; k < n; ++k) huge.push_back(static_cast<char>((v >> (8 * k)) & 0xff));
    };
    put(1, 4);  // version
    put(0, 4);  // header entries
    put(1, 4);  // arrays
    put(1, 4);  // name length
    huge += "w";
    put(1ull << 40, 8);                        // count
    std::uint64_t h = 1469598103934665603ull;  // FNV-1a 64, as the writer
    for (unsigned char c : huge) h = (h ^ c) * 1099511628211ull;
    put(h, 8);
    expect_error(huge, "array 'w' longer than the file");
  }
  CHECK_THROWS_AS(load_checkpoint(temp_path("missing.ckpt")), cg::InputError);

  ActorCriticDef other = def;
  other.hidden = {8, 8};
  ActorCritic<float> wider(other, 1);
  try {
    require_header(back, wider.describe(), path);
    FAIL("architecture mismatch not detected");
  } catch (const cg::InputError& e) {
    CHECK(std::string(e.what()).find("'hidden' is '5,4' in the file, expected '8,8'") != std::string::npos);
  }
  CHECK_THROWS_AS(read_array(back, "params", wider.size(), wider.params(), path), cg::InputError);
  CHECK_THROWS_AS(read_array(back, "no_such_array", 3, wider.params(), path), cg::InputError);
  const Vec<float> keep = wider.params();
  Checkpoint nan_ck;
  nan_ck.put("params", std::vector<double>{1.0, std::nan("")});
  save_checkpoint(temp_path("nan.ckpt"), nan_ck);
  Vec<float> out = Vec<float>::Constant(2, 7.f);
  CHECK_THROWS_AS(read_array(load_checkpoint(temp_path("nan.ckpt")), "params", 2, out, path), cg::InputError);
  CHECK(out == Vec<float>::Constant(2, 7.f));  // a failed read leaves the destination alone
  CHECK(wider.params() == keep);
  fs::remove_all(fs::path(path).parent_path());
}

TEST_CASE("same seed, same network and samples; float and double agree") {
  ActorCriticDef def = small_memory_def();
  ActorCritic<float> a(def, 5), b(def, 5), c(def, 6);
  CHECK(a.params() == b.params());
  CHECK(a.params() != c.params());
  ActorCritic<double> d(def, 5);
  CHECK((d.params().cast<float>() - a.params()).norm() == 0.0f);
  Rng rng(3);
  const Md obs = random_mat(def.obs.rows(), 7, rng);
  const Mat<float> mf = a.mean(obs.cast<float>());
  const Md md = d.mean(obs);
  CHECK((mf.cast<double>() - md).cwiseAbs().maxCoeff() < 1e-5);
  ActorCritic<float> copy = a;
  CHECK(copy.mean(obs.cast<float>()) == mf);
  Rng r1(4), r2(4);
  Mat<float> s1, s2;
  a.sample(mf, r1, s1);
  b.sample(mf, r2, s2);
  CHECK(s1 == s2);
}
