// Social-GAN (learning/sgan/): central-difference gradient checks in double for the step-wise
// LSTM, the pooling module, the variety loss and both networks end to end; the pooling module
// against its definition written out pair by pair; the batch builder; determinism.
#include <doctest/doctest.h>

#include <unistd.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <functional>

#include "temp_dir.h"
#include "learning/nn/checkpoint.h"
#include "learning/sgan/evaluate.h"
#include "learning/sgan/layers.h"
#include "learning/sgan/lstm_step.h"
#include "learning/sgan/model.h"
#include "learning/sgan/navigate.h"
#include "learning/sgan/train.h"
#include "sim/episode.h"
#include "sim/util/errors.h"
#include "tests/cli_util.h"
#include "tests/grad_check.h"

using namespace cg::sgan;
using cg::test::run_cli;
using cg::test::slurp;
using cg::nn::Rng;
using Md = Mat<double>;
using Vd = Vec<double>;

namespace {

using namespace cg::nn::testing;

/// Small dimensions so that central differences over every parameter stay fast.
SganDef small_def(bool pooling) {
  SganDef d = sgan_def(pooling);
  d.obs_len = 3;
  d.pred_len = 4;
  d.embed = 4;
  d.encoder_h = 6;
  d.decoder_h = 7;
  d.noise = 3;
  d.mlp = 5;
  d.pool_mlp = 9;
  d.bottleneck = 3;
  d.disc_h = 5;
  return d;
}

const SceneRanges kScenes{{0, 3}, {3, 7}};  // two scenes of 3 and 4 pedestrians

namespace fs = std::filesystem;

/// A small split: train = hotel's val uni_examples file, val and test = its zara01 file.
std::string mini_split() {
  const fs::path dir = cg::test::scratch_path("sgan") / "mini";
  const fs::path src = fs::path(CROWDGAIL_ASSETS_DIR) / "eth_ucy" / "hotel" / "val";
  for (const char* split : {"train", "val", "test"}) fs::create_directories(dir / split);
  fs::copy_file(src / "uni_examples_val.txt", dir / "train" / "a.txt", fs::copy_options::overwrite_existing);
  fs::copy_file(src / "crowds_zara01_val.txt", dir / "val" / "b.txt", fs::copy_options::overwrite_existing);
  fs::copy_file(src / "crowds_zara01_val.txt", dir / "test" / "b.txt", fs::copy_options::overwrite_existing);
  return dir.string();
}

SganTrainRequest quick_run(const std::string& out, long iterations, int threads) {
  SganTrainRequest r;
  r.dataset = mini_split();
  r.out_dir = out;
  r.iterations = iterations;
  r.threads = threads;
  r.progress = false;
  r.hyper.checkpoint_every = 2;
  r.hyper.batch = 8;
  r.hyper.k = 3;
  return r;
}

std::vector<double> array_of(const std::string& path, const std::string& name) {
  return *cg::nn::load_checkpoint(path).array(name);
}

}  // namespace

TEST_CASE("LstmSteps: BPTT from every step's output matches central differences (params, inputs, h0)") {
  const Index I = 3, H = 4, B = 5, T = 4;
  ParamLayout layout;
  layout.take(2);  // the cell's slice need not start at 0
  LstmSteps<double> cell(I, H, layout);
  Vd p(layout.size), g = Vd::Zero(layout.size);
  cell.bind(p.data(), g.data());
  Rng rng(1);
  p = Vd::Random(layout.size) * 0.8;
  Md h0 = random_mat(H, B, rng), X = random_mat(I, T * B, rng), R = random_mat(H, T * B, rng);
  auto loss = [&] {
    cell.start(h0, T);
    double l = 0;
    for (Index t = 0; t < T; ++t) l += (R.middleCols(t * B, B).array() * cell.step(X.middleCols(t * B, B)).array()).sum();
    return l;
  };
  loss();
  Md dX(I, T * B), dx, dh0;
  for (Index t = T; t-- > 0;) {
    cell.backward_step(R.middleCols(t * B, B), dx);
    dX.middleCols(t * B, B) = dx;
  }
  cell.finish_backward(dh0);
  CHECK(rel_error(g, numeric_grad(p.data(), p.size(), loss)) < kTol);
  CHECK(g.head(2).isZero());
  CHECK(rel_error(flat(dX), numeric_grad(X.data(), X.size(), loss)) < kTol);
  CHECK(rel_error(flat(dh0), numeric_grad(h0.data(), h0.size(), loss)) < kTol);
}

namespace {

/// lstm_step against Eigen's product and nn::lstm_cell_forward column by column, for H units,
/// K inputs, B columns (B % 4 != 0: the short last block); in place (x = h) when K = H.
template <class S>
void check_lstm_step(Index H, Index K, Index B, double tol) {
  CAPTURE(H);
  CAPTURE(K);
  CAPTURE(B);
  using M = Mat<S>;
  const M W = M::Random(4 * H, K), in = M::Random(4 * H, B) * S(2), x = M::Random(K, B) * S(2), cp = M::Random(H, B);
  const Vec<S> b = Vec<S>::Random(4 * H);
  M ref = in, rc(H, B), rtc(H, B), rh(H, B);
  ref.noalias() += W * x;
  for (Index j = 0; j < B; ++j) cg::nn::lstm_cell_forward<S>(H, b.data(), &ref(0, j), &cp(0, j), &rc(0, j), &rtc(0, j), &rh(0, j));
  M gates(4 * H, B), c(H, B), tc(H, B), h(H, B);
  lstm_step<S>(H, B, W.data(), K, x.data(), K, in.data(), b.data(), gates.data(), cp.data(), c.data(), tc.data(),
               h.data(), H);
  CHECK((gates - ref).cwiseAbs().maxCoeff() < tol);
  CHECK((c - rc).cwiseAbs().maxCoeff() < tol);
  CHECK((tc - rtc).cwiseAbs().maxCoeff() < tol);
  CHECK((h - rh).cwiseAbs().maxCoeff() < tol);
  M y(4 * H, B);
  columns_product<S>(4 * H, K, B, W.data(), x.data(), K, in.data(), y.data());
  const M ry = in + W * x;
  CHECK((y - ry).cwiseAbs().maxCoeff() < tol * (1 + ry.cwiseAbs().maxCoeff()));
  if (K == H) {  // in place, c' = c, no input part, tc not kept: the sampler's use
    M hh = x, cc = cp, g2(4 * H, B), r2 = W * x;
    for (Index j = 0; j < B; ++j) cg::nn::lstm_cell_forward<S>(H, b.data(), &r2(0, j), &cp(0, j), &rc(0, j), &rtc(0, j), &rh(0, j));
    lstm_step<S>(H, B, W.data(), K, hh.data(), H, nullptr, b.data(), g2.data(), cc.data(), cc.data(), nullptr,
                 hh.data(), H);
    CHECK((hh - rh).cwiseAbs().maxCoeff() < tol);
    CHECK((cc - rc).cwiseAbs().maxCoeff() < tol);
  }
}

}  // namespace

TEST_CASE("lstm_step (fused product and cell) and columns_product equal Eigen's product and nn's cell") {
  // The released sizes in float (decoder 32 on [x; h] of 48, discriminator 48, the sampler in
  // place), the backward's transposed shapes, and sizes whose rows leave every panel width
  // and a scalar tail (double).
  check_lstm_step<float>(32, 48, 37, 2e-5);
  check_lstm_step<float>(48, 48, 41, 2e-5);
  check_lstm_step<float>(32, 32, 9, 2e-5);
  check_lstm_step<float>(12, 128, 6, 1e-4);
  for (Index H : {1, 3, 4, 5, 7, 16})
    for (Index K : {Index(0), Index(1), Index(7), H}) check_lstm_step<double>(H, K, 11, 1e-12);
}

TEST_CASE("DisplacementEncoder equals Linear then nn::Lstm, and its gradients match central differences") {
  const Index E = 4, H = 5, N = 6, T = 4;
  ParamLayout layout;
  layout.take(3);  // the slice need not start at 0
  DisplacementEncoder<double> enc(E, H, layout);
  Vd p(layout.size), g = Vd::Zero(layout.size);
  enc.bind(p.data(), g.data());
  Rng rng(4);
  for (Index i = 0; i < p.size(); ++i) p(i) = 0.6 * rng.normal();
  Md X = random_mat(2 * T, N, rng), R = random_mat(H, N, rng);

  // The unfolded definition on the same parameters: the same layout as Linear(2, E) then Lstm(E, H).
  ParamLayout plain;
  plain.take(3);
  cg::nn::Linear<double> embed(2, E, plain);
  cg::nn::Lstm<double> lstm(E, H, plain);
  REQUIRE(plain.size == layout.size);
  Vd g2 = Vd::Zero(plain.size);
  embed.bind(p.data(), g2.data());
  lstm.bind(p.data(), g2.data());
  Md e;
  embed.forward(cg::nn::CMatMap<double>(X.data(), 2, T * N), e);  // E x (T N), column i T + t
  const Md h_plain = lstm.forward(cg::nn::CMatMap<double>(e.data(), E * T, N));
  CHECK((enc.forward(X) - h_plain).norm() < 1e-12);

  auto loss = [&] { return (R.array() * enc.forward(X).array()).sum(); };
  loss();
  Md dX;
  enc.backward(R, &dX);
  CHECK(rel_error(g, numeric_grad(p.data(), p.size(), loss)) < kTol);
  CHECK(g.head(3).isZero());
  CHECK(rel_error(flat(dX), numeric_grad(X.data(), X.size(), loss)) < kTol);

  // The input gradient of the last steps alone: the same rows, zeros above, no parameter gradient.
  const Index first = 2;
  loss();
  const Vd before = g;
  Md dlate;
  enc.input_backward(R, first, dlate);
  CHECK(g == before);
  REQUIRE(dlate.rows() == 2 * T);
  CHECK(dlate.topRows(2 * first).isZero(0));
  CHECK((dlate.bottomRows(2 * (T - first)) - dX.bottomRows(2 * (T - first))).norm() < 1e-12);
}

TEST_CASE("SocialPooling equals its definition pair by pair, and its gradients match central differences") {
  const Index E = 4, Hd = 5, M = 11, Bn = 6, N = 7;
  ParamLayout layout;
  SocialPooling<double> pool(E, Hd, M, Bn, layout);
  Vd p(layout.size), g = Vd::Zero(layout.size);
  pool.bind(p.data(), g.data());
  Rng rng(2);
  for (Index i = 0; i < p.size(); ++i) p(i) = 0.7 * rng.normal();
  Md h = random_mat(Hd, N, rng), pos = random_mat(2, N, rng, 3.0), R = random_mat(Bn, N, rng);
  const Md& out = pool.forward(h, pos, kScenes);

  // The authors' formulation: embed p_j - p_i, concatenate h_j, MLP with ReLU after both
  // layers, max over j of the same scene.
  for (const auto& [s, e] : kScenes)
    for (Index i = s; i < e; ++i) {
      Vd best = Vd::Constant(Bn, -1e300);
      for (Index j = s; j < e; ++j) {
        Vd in(E + Hd);
        in.head(E) = pool.embedding().W() * (pos.col(j) - pos.col(i)) + pool.embedding().b();
        in.tail(Hd) = h.col(j);
        const Vd z = (pool.layer1().W() * in + pool.layer1().b()).cwiseMax(0.0);
        best = best.cwiseMax((pool.layer2().W() * z + pool.layer2().b()).cwiseMax(0.0));
      }
      CHECK((best - out.col(i)).norm() < 1e-12);
    }

  auto loss = [&] { return (R.array() * pool.forward(h, pos, kScenes).array()).sum(); };
  loss();
  Md dh = Md::Zero(Hd, N);
  pool.backward(R, &dh);
  CHECK(rel_error(g, numeric_grad(p.data(), p.size(), loss)) < kTol);
  CHECK(rel_error(flat(dh), numeric_grad(h.data(), h.size(), loss)) < kTol);
}

TEST_CASE("SocialPooling at the released sizes gives the bytes of its pre-activations formed in full and Eigen's W_2 z") {
  // The forward builds z a block at a time and sums W_2 z in Eigen's GEMM order (layers.cpp);
  // here z is formed for all n² pairs and multiplied by Eigen, as before that change. Scenes
  // of 1 .. 13 and 42 pedestrians cover n² mod 4 = 0, 1 and Eigen's column blocks; the two
  // widths are the discriminator's (512 -> 48) and the generator's (512 -> 8).
  using Mf = Mat<float>;
  SceneRanges scenes;
  Index N = 0;
  for (Index n : {2, 1, 3, 4, 5, 6, 7, 13, 42, 9, 10, 11}) scenes.emplace_back(N, N + n), N += n;
  // With this machine's caches Eigen sums all 512 terms in one block; with small caches set
  // (restored below) it cuts the depth into blocks of 136 and the columns into smaller blocks.
  const std::ptrdiff_t l1 = Eigen::l1CacheSize(), l2 = Eigen::l2CacheSize(), l3 = Eigen::l3CacheSize();
  for (int caches = 0; caches < 4; ++caches) {
    const Index Bn = caches % 2 ? 8 : 48;
    if (caches >= 2) Eigen::setCpuCacheSizes(8 * 1024, 64 * 1024, 256 * 1024);
    CAPTURE(Bn);
    CAPTURE(caches);
    const Index E = 16, Hd = Bn == 48 ? 48 : 32, M = 512;
    ParamLayout layout;
    SocialPooling<float> pool(E, Hd, M, Bn, layout);
    Vec<float> p(layout.size), g = Vec<float>::Zero(layout.size);
    pool.bind(p.data(), g.data());
    Rng rng(5);
    for (Index i = 0; i < p.size(); ++i) p(i) = static_cast<float>(0.2 * rng.normal());
    const Mf h = random_mat(Hd, N, rng).cast<float>(), pos = random_mat(2, N, rng, 3.0).cast<float>();
    const Mf out = pool.forward(h, pos, scenes);
    const auto W1 = pool.layer1().W();
    const Mf u = (W1.leftCols(E) * pool.embedding().W()) * pos;
    Mf a = u;
    a.noalias() += W1.rightCols(Hd) * h;
    Vec<float> c = W1.leftCols(E) * pool.embedding().b();
    c += pool.layer1().b();
    Mf expect(Bn, N);
    for (const auto& [s, e] : scenes) {
      const Index n = e - s;
      Mf z(M, n * n), v(Bn, n * n);
      for (Index i = 0; i < n; ++i) {
        const Vec<float> shift = c - u.col(s + i);
        z.middleCols(i * n, n) = (a.middleCols(s, n).colwise() + shift).cwiseMax(0.0f);
      }
      v.noalias() = pool.layer2().W() * z;
      for (Index i = 0; i < n; ++i)
        expect.col(s + i) = (v.middleCols(i * n, n).rowwise().maxCoeff() + pool.layer2().b()).cwiseMax(0.0f);
    }
    CHECK(std::memcmp(out.data(), expect.data(), sizeof(float) * static_cast<size_t>(out.size())) == 0);
  }
  Eigen::setCpuCacheSizes(l1, l2, l3);
}

TEST_CASE("variety loss: min over samples per scene, normalised by pedestrians x steps; its gradient") {
  const Index T = 3, N = 7;
  Rng rng(3);
  std::vector<Md> samples;
  for (int k = 0; k < 4; ++k) samples.push_back(random_mat(2 * T, N, rng));
  Md truth = random_mat(2 * T, N, rng);
  std::vector<int> best;
  Md dbest;
  const double l = variety_loss<double>(samples, truth, kScenes, best, dbest);
  // By hand: each scene's best sample and its mean squared error per (pedestrian, step).
  double expect = 0;
  for (size_t s = 0; s < kScenes.size(); ++s) {
    const auto [b, e] = kScenes[s];
    double lowest = 1e300;
    int arg = -1;
    for (int k = 0; k < 4; ++k) {
      double err = 0;
      for (Index i = b; i < e; ++i)
        for (Index r = 0; r < 2 * T; ++r) err += std::pow(samples[k](r, i) - truth(r, i), 2);
      if (err < lowest) lowest = err, arg = k;
    }
    CHECK(best[s] == arg);
    expect += lowest / static_cast<double>((e - b) * T);
  }
  CHECK(l == doctest::Approx(expect).epsilon(1e-12));
  // The gradient with respect to every sample: dbest at the chosen one's columns, 0 elsewhere.
  for (int k = 0; k < 4; ++k) {
    Md analytic = Md::Zero(2 * T, N);
    for (size_t s = 0; s < kScenes.size(); ++s)
      if (best[s] == k) analytic.middleCols(kScenes[s].first, kScenes[s].second - kScenes[s].first) =
                            dbest.middleCols(kScenes[s].first, kScenes[s].second - kScenes[s].first);
    auto f = [&] {
      std::vector<int> b2;
      Md d2;
      return variety_loss<double>(samples, truth, kScenes, b2, d2);
    };
    CHECK(rel_error(flat(analytic), numeric_grad(samples[k].data(), samples[k].size(), f)) < kTol);
  }
}

TEST_CASE("Generator: encoder, pooling, context, noise and decoder backward match central differences") {
  for (bool pooling : {false, true}) {
    CAPTURE(pooling);
    const SganDef d = small_def(pooling);
    Generator<double> gen(d, 4);
    Rng rng(5);
    const Index N = 7;
    Md obs_rel = random_mat(2 * d.obs_len, N, rng, 0.4), last = random_mat(2, N, rng, 2.0);
    Md z = random_mat(d.noise, 2, rng), R = random_mat(2 * d.pred_len, N, rng);
    auto loss = [&] {
      Md h0;
      initial_state<double>(gen.encode(obs_rel, last, kScenes), z, kScenes, h0);
      return (R.array() * gen.decode(h0, obs_rel.bottomRows(2)).array()).sum();
    };
    loss();
    gen.zero_grad();
    Md dh0;
    gen.decode_backward(R, dh0);
    gen.encode_backward(dh0.topRows(gen.context_size()));
    CHECK(rel_error(gen.grads(), numeric_grad(gen.params().data(), gen.size(), loss)) < kTol);
  }
}

TEST_CASE("TrajectoryDiscriminator (local and global, ReLU on the score or not) matches central differences") {
  for (bool global : {false, true})
    for (bool relu : {false, true}) {
      CAPTURE(global);
      CAPTURE(relu);
      SganDef d = small_def(global);
      d.disc_output_relu = relu;
      TrajectoryDiscriminator<double> disc(d, 6);
      Rng rng(7);
      const Index N = 7;
      Md traj = random_mat(2 * (d.obs_len + d.pred_len), N, rng, 0.4), first = random_mat(2, N, rng, 2.0);
      Md R = random_mat(1, N, rng);
      auto loss = [&] { return (R.array() * disc.forward(traj, first, kScenes).array()).sum(); };
      loss();
      disc.zero_grad();
      Md dtraj;
      disc.backward(R, &dtraj);
      CHECK(rel_error(disc.grads(), numeric_grad(disc.params().data(), disc.size(), loss)) < kTol);
      CHECK(rel_error(flat(dtraj), numeric_grad(traj.data(), traj.size(), loss)) < kTol);
      // The generator's step asks for the predicted rows only.
      loss();
      Md dpred;
      const bool passes = !relu || (disc.forward(traj, first, kScenes).array() > 0).any();
      CHECK(disc.predicted_backward(R, dpred) == passes);  // whether some score passes a gradient
      const Index O2 = 2 * d.obs_len, P2 = 2 * d.pred_len;
      CHECK(dpred.topRows(O2).isZero(0));
      CHECK((dpred.bottomRows(P2) - dtraj.bottomRows(P2)).norm() < 1e-12);
      if (relu) {
        // A dead discriminator (every ReLU'd score 0): no gradient, and it says so (the generator
        // step then skips its own backward of the adversarial term).
        disc.params()(disc.size() - 1) = -1e3;  // the score's bias, the last parameter
        loss();
        CHECK_FALSE(disc.predicted_backward(R, dpred));
        CHECK(dpred.rows() == traj.rows());
        CHECK(dpred.isZero(0));
      }
    }
}

TEST_CASE("networks are seeded and copies are independent") {
  const SganDef d = sgan_def(true);
  Generator<float> a(d, 11), b(d, 11), c(d, 12);
  CHECK(a.params() == b.params());
  CHECK(a.params() != c.params());
  Generator<float> copy = a;
  copy.params()(0) += 1.0f;
  CHECK(copy.params()(0) != a.params()(0));
  // Released configuration's sizes: SGAN-20VP-20's generator holds the pooling MLP 48 -> 512 -> 8.
  CHECK(a.size() > Generator<float>(sgan_def(false), 1).size() + 48 * 512);
}

TEST_CASE("the authors' ADE/FDE rule (per window, min over samples of the sums) and the per-pedestrian best") {
  // One window, two pedestrians standing at x = 0 and x = 10 for 1 + 2 steps; two samples.
  cg::SganWindow w;
  for (double x : {0.0, 10.0}) w.tracks.push_back({x, std::vector<cg::Vec2>(3, cg::Vec2{x, 0.0})});
  Mat<float> s0(4, 2), s1(4, 2);  // (2 pred) x peds, absolute positions
  s0 << 1, 10, 0, 0, 1, 10, 0, 0;  // ped 0 off by 1 at both steps, ped 1 exact
  s1 << 0, 13, 0, 0, 0, 13, 0, 0;  // ped 0 exact, ped 1 off by 3
  const SganMetrics m = score_predictions({w}, {{s0, s1}}, 1, 2);
  // Window sums of per-step errors: sample 0: 2, sample 1: 6 -> min 2, over 2 peds x 2 steps.
  CHECK(m.ade == doctest::Approx(0.5));
  CHECK(m.fde == doctest::Approx(0.5));  // final errors summed: 1 vs 3
  CHECK(m.ade_per_ped == doctest::Approx(0.0));  // each pedestrian has an exact sample
  CHECK(m.fde_per_ped == doctest::Approx(0.0));
  CHECK(m.trajectories == 2);
}

TEST_CASE("training: same bytes whatever the thread count; --resume continues exactly; bad inputs") {
  const fs::path root = cg::test::scratch_path("sgan");
  const std::string a = (root / "a").string(), b = (root / "b").string(), c = (root / "c").string();
  SganTrainRequest r = quick_run(a, 4, 1);
  const SganTrainSummary sa = train_sgan(r);
  CHECK(sa.iterations == 4);
  CHECK(sa.best_iteration > 0);
  r = quick_run(b, 4, 3);
  train_sgan(r);
  CHECK(array_of(a + "/model.ckpt", "generator.params") == array_of(b + "/model.ckpt", "generator.params"));
  CHECK(array_of(a + "/state.ckpt", "disc.params") == array_of(b + "/state.ckpt", "disc.params"));
  // Two iterations, then resumed to four: the same networks as the straight run.
  r = quick_run(c, 2, 1);
  train_sgan(r);
  r = quick_run(c, 4, 1);
  r.resume = true;
  CHECK(train_sgan(r).iterations == 4);
  CHECK(array_of(a + "/state.ckpt", "generator.params") == array_of(c + "/state.ckpt", "generator.params"));
  CHECK(array_of(a + "/state.ckpt", "disc.params") == array_of(c + "/state.ckpt", "disc.params"));
  // The trained generator loads and samples; a policy checkpoint is refused.
  const Generator<float> gen = load_generator(a + "/model.ckpt");
  cg::SganOptions so;
  const auto windows = folder_windows(r.dataset + "/test", so);
  SampleOptions o;
  o.samples = 3;
  const auto p1 = sample_windows(gen, windows, o);
  o.threads = 2;
  const auto p2 = sample_windows(gen, windows, o);
  CHECK(p1.size() == windows.size());
  CHECK(p1[0][2] == p2[0][2]);
  cg::nn::Checkpoint other;
  other.set("model", "policy");
  cg::nn::save_checkpoint(c + "/other.ckpt", other);
  CHECK_THROWS_AS(load_generator(c + "/other.ckpt"), cg::InputError);
  r = quick_run((root / "d").string(), 2, 1);
  r.dataset = (root / "nowhere").string();
  CHECK_THROWS_AS(train_sgan(r), cg::InputError);
  fs::remove_all(root);
}

TEST_CASE("crowdgail train --algo sgan and eval --protocol sgan from the command line") {
  const fs::path root = cg::test::scratch_path("sgan_cli");
  fs::create_directories(root);
  const std::string data = mini_split(), model = (root / "m").string(), log = (root / "log.txt").string();
  REQUIRE(run_cli("train --algo sgan --dataset " + data + " --out " + model + " --iterations 3 --threads 1 --quiet",
                  log) == 0);
  CHECK(fs::exists(model + "/model.ckpt"));
  CHECK(slurp(model + "/train_log.csv").rfind("iteration,epoch,wall_s,ped_traj_per_s", 0) == 0);
  const std::string json = (root / "m.json").string(), pred = (root / "p.csv").string();
  REQUIRE(run_cli("eval --protocol sgan --dataset " + data + " --model " + model + " --samples 2 --json " + json +
                      " --out " + pred,
                  log) == 0);
  CHECK(slurp(json).find("\"ade_per_ped\"") != std::string::npos);
  const std::string csv = slurp(pred);
  CHECK(csv.rfind("window,sample,ped,step,x,y\n0,0,", 0) == 0);
  // Bad inputs: exit 2 with a message, nothing written.
  CHECK(run_cli("train --algo sgan --out " + (root / "x").string(), log) == 2);
  CHECK(slurp(log).find("--dataset") != std::string::npos);
  CHECK(run_cli("train --algo sgan --dataset " + (root / "none").string() + " --out " + (root / "y").string(), log) == 2);
  CHECK(!fs::exists(root / "y" / "model.ckpt"));
  CHECK(run_cli("eval --protocol track --dataset " + data + " --model " + model, log) == 2);
  fs::remove_all(root);
}

TEST_CASE("Generator::sample (fused, no caches) equals decode; trajectory_windows follows the loader rule") {
  for (bool pooling : {false, true}) {
    CAPTURE(pooling);
    Generator<double> gen(small_def(pooling), 11);
    Rng rng(12);
    const Index N = 7;
    Md obs = random_mat(2 * gen.def().obs_len, N, rng), last = random_mat(2, N, rng);
    const Md ctx = gen.encode(obs, last, kScenes);
    Md z = random_mat(gen.def().noise, 2, rng), h0;
    initial_state<double>(ctx, z, kScenes, h0);
    const Md decoded = gen.decode(h0, obs.bottomRows(2));
    Md sampled, first;
    gen.sample(h0, obs.bottomRows(2), gen.def().pred_len, sampled);
    CHECK((sampled - decoded).cwiseAbs().maxCoeff() < 1e-12);
    gen.sample(h0, obs.bottomRows(2), 1, first);  // the receding horizon's one step
    CHECK((first - decoded.topRows(2)).cwiseAbs().maxCoeff() < 1e-12);
  }
  // Episode 3: agents 0 and 1 at steps 0..20, agent 2 at steps 5..20 only; episode 4: one agent.
  cg::TrajectorySet set;
  auto track = [&](int episode, int agent, int from, int to) {
    cg::AgentTrajectory t;
    t.episode = episode;
    t.agent = agent;
    for (int s = from; s <= to; ++s) t.points.push_back({s, 0.25 * s, {0.1 * s + agent, -0.2 * s}, {}});
    set.trajectories.push_back(t);
  };
  track(3, 0, 0, 20);
  track(3, 1, 0, 20);
  track(3, 2, 5, 20);
  track(4, 0, 0, 30);
  const auto w = trajectory_windows(set, cg::SganOptions{});
  REQUIRE(w.size() == 2);  // starts 0 and 1 of episode 3; episode 4 has a lone agent
  CHECK(w[1].start == 1);
  REQUIRE(w[1].tracks.size() == 2);
  CHECK(w[1].tracks[1].ped == 1);
  CHECK(w[1].tracks[1].positions[0].x == doctest::Approx(0.1 + 1));
  CHECK(w[1].tracks[1].positions[19].y == doctest::Approx(-0.2 * 20));
}

TEST_CASE("Social-GAN on navigation test cases: the paper's open loop, the receding horizon, deterministic") {
  const cg::Scene scene = cg::load_scene(std::string(CROWDGAIL_SCENES_DIR) + "/circle_crossing.toml");
  cg::EpisodeOptions eo;
  eo.audit = false;
  const cg::TrajectorySet test = cg::merge_trajectories(cg::run_episodes(scene, 100, 2, eo, 1));
  const Generator<float> gen(sgan_def(true), 5);
  NavOptions o;
  const cg::EvalReport a = evaluate_open_loop(scene, test, "test.csv", gen, o);
  REQUIRE(a.items.size() == test.trajectories.size());
  REQUIRE(a.rollouts.trajectories.size() == test.trajectories.size());
  const int obs = gen.def().obs_len, pred = gen.def().pred_len;
  for (size_t k = 0; k < test.trajectories.size(); ++k) {
    const cg::AgentTrajectory &demo = test.trajectories[k], &roll = a.rollouts.trajectories[k];
    REQUIRE(roll.points.size() == static_cast<size_t>(obs + pred));
    CHECK(roll.points[obs - 1].position.x == demo.points[obs - 1].position.x);  // observed: the demonstration
    double ade = 0;  // over the predicted horizon, against the demonstration's same steps
    for (int s = obs; s < obs + pred; ++s) ade += norm(roll.points[s].position - demo.points[s].position) / pred;
    CHECK(a.items[k].ade == doctest::Approx(ade).epsilon(1e-12));
    CHECK(a.items[k].fde == doctest::Approx(norm(roll.points.back().position - demo.points[obs + pred - 1].position)));
    CHECK(a.items[k].goal_reached == (norm(roll.points.back().position - demo.goal) < demo.radius));
  }
  const cg::EvalReport a2 = evaluate_open_loop(scene, test, "test.csv", gen, o);
  CHECK(cg::format_trajectory_csv(a.rollouts) == cg::format_trajectory_csv(a2.rollouts));

  cg::EvalOptions eval;
  eval.agent_defaults = cg::eval_agent_defaults(scene);
  const auto run = [&] {
    return cg::evaluate_controller(scene, test, "test.csv", "social_gan_receding", receding_horizon_factory(gen, o),
                                   eval);
  };
  const cg::EvalReport r = run();
  REQUIRE(r.items.size() == test.trajectories.size());
  // The first obs_len - 1 steps fill the observation along the demonstration.
  const cg::AgentTrajectory &demo = test.trajectories[0], &roll = r.rollouts.trajectories[0];
  REQUIRE(roll.points.size() > static_cast<size_t>(obs));
  CHECK(norm(roll.points[3].position - demo.points[3].position) < 1e-3);
  CHECK(cg::format_trajectory_csv(r.rollouts) == cg::format_trajectory_csv(run().rollouts));

  cg::TrajectorySet short_set = test;
  short_set.trajectories[0].points.resize(static_cast<size_t>(obs));  // nothing left to score
  CHECK_THROWS_AS(evaluate_open_loop(scene, short_set, "test.csv", gen, o), cg::InputError);
}
