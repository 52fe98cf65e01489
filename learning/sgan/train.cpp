// Social-GAN's training loop (train.h): the two steps of an iteration, then the schedule,
// validation, log and checkpoints, the only files written.
#include "learning/sgan/train.h"

#include <unistd.h>

#include <algorithm>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <numeric>
#include <optional>
#include <sstream>
#include <thread>

#include "learning/nn/checkpoint.h"
#include "learning/nn/losses.h"
#include "learning/rollout.h"
#include "learning/sgan/evaluate.h"
#include "learning/trainer.h"
#include "sim/util/atomic_file.h"
#include "sim/util/errors.h"

namespace cg::sgan {
namespace {

using Clock = std::chrono::steady_clock;
using MatF = Mat<float>;

/// noise x scenes standard normal draws.
MatF draw_noise(Index noise, size_t scenes, nn::Rng& rng) {
  MatF z(noise, static_cast<Index>(scenes));
  for (Index j = 0; j < z.cols(); ++j)
    for (Index i = 0; i < noise; ++i) z(i, j) = static_cast<float>(rng.normal());
  return z;
}

/// Mean BCE on scores with one label for all; dscores = dL/dscores.
double bce(const MatF& scores, float label, nn::Row<float>& dscores) {
  const nn::Row<float> s = scores.row(0);
  const nn::Row<float> y = nn::Row<float>::Constant(s.size(), label);
  return nn::bce_logits_loss<float>(s, y, dscores);
}

/// Runs a() and b() on two threads when `two`, else one after the other; a() on a new thread.
template <class A, class B>
void both(bool two, A&& a, B&& b) {
  if (!two) {
    a();
    b();
    return;
  }
  std::thread t(std::forward<A>(a));
  b();
  t.join();
}

}  // namespace

SganLearner::SganLearner(const SganDef& d, const SganHyper& h, std::uint64_t seed, int threads)
    : def(d),
      hyper(h),
      gen(d, seed),
      disc(d, seed + 7919),
      gen_adam(gen.size(), nn::AdamConfig{h.g_lr}),
      disc_adam(disc.size(), nn::AdamConfig{h.d_lr}),
      threads_(std::clamp(threads, 1, h.k)),
      helper_gen_(gen),
      helper_disc_(disc) {}

void SganLearner::discriminator_step(const SganBatch& b, nn::Rng& rng, SganStepStats& st) {
  const Index N = b.peds(), L2 = 2 * (def.obs_len + def.pred_len);
  const MatF z = draw_noise(def.noise, b.scenes.size(), rng);
  // The authors' labels: real ~ U(0.7, 1.2) (one draw per step); fake = zeros_like * U = 0.
  const auto real_label = static_cast<float>(hyper.real_label_min +
                                             (hyper.real_label_max - hyper.real_label_min) * rng.uniform());
  // Real and fake are two halves with their own copy of D (the same whatever the thread
  // count): the gradients are summed in that order. Fake: one sample per pedestrian.
  helper_disc_.params() = disc.params();
  double lr = 0, lf = 0;
  both(
      threads_ > 1,
      [&] {
        MatF h0, pred;
        initial_state<float>(gen.encode(b.obs_rel, b.last_pos, b.scenes), z, b.scenes, h0);
        gen.sample(h0, b.obs_rel.bottomRows(2), def.pred_len, pred);
        MatF fake(L2, N);
        fake.topRows(2 * def.obs_len) = b.obs_rel;
        fake.bottomRows(2 * def.pred_len) = pred;
        const MatF& scores = helper_disc_.forward(fake, b.first_pos, b.scenes);
        nn::Row<float> df;
        lf = bce(scores, 0.0f, df);
        st.d_fake = scores.mean();
        helper_disc_.zero_grad();
        helper_disc_.backward(df, nullptr);
      },
      [&] {
        const MatF& scores = disc.forward(b.traj_rel, b.first_pos, b.scenes);
        nn::Row<float> dr;
        lr = bce(scores, real_label, dr);
        st.d_real = scores.mean();
        disc.zero_grad();
        disc.backward(dr, nullptr);
      });
  disc.grads() += helper_disc_.grads();
  disc_adam.step(disc.params(), disc.grads());
  st.d_loss = lr + lf;
}

void SganLearner::generator_step(const SganBatch& b, nn::Rng& rng, SganStepStats& st) {
  const Index N = b.peds(), T2 = 2 * def.pred_len, O2 = 2 * def.obs_len;
  const MatF ctx = gen.encode(b.obs_rel, b.last_pos, b.scenes);
  // k samples, forward only: the variety loss needs them all, its gradient only the best.
  std::vector<MatF> z(static_cast<size_t>(hyper.k)), samples(static_cast<size_t>(hyper.k));
  for (auto& zk : z) zk = draw_noise(def.noise, b.scenes.size(), rng);
  const auto label = static_cast<float>(hyper.real_label_min +
                                        (hyper.real_label_max - hyper.real_label_min) * rng.uniform());
  // Thread w decodes samples w, w + threads, ... (sample() is const: one generator for all).
  auto decode_share = [&](int w) {
    MatF h0w;
    for (int k = w; k < hyper.k; k += threads_) {
      initial_state<float>(ctx, z[static_cast<size_t>(k)], b.scenes, h0w);
      gen.sample(h0w, b.obs_rel.bottomRows(2), def.pred_len, samples[static_cast<size_t>(k)]);
    }
  };
  std::vector<std::thread> pool;
  for (int w = 1; w < threads_; ++w) pool.emplace_back(decode_share, w);
  decode_share(0);
  for (auto& t : pool) t.join();
  std::vector<int> best;
  MatF dbest;
  st.g_l2 = hyper.l2_weight * variety_loss<float>(samples, b.pred_rel, b.scenes, best, dbest);
  // The differentiated passes, two halves (the same whatever the thread count): each scene's
  // best sample through the variety loss, on a copy of the generator; the last sample (whose
  // trajectories the authors give the discriminator) through D's score, on the generator.
  const auto S = static_cast<Index>(b.scenes.size());
  MatF z_best(def.noise, S);
  for (Index s = 0; s < S; ++s) z_best.col(s) = z[static_cast<size_t>(best[static_cast<size_t>(s)])].col(s);
  helper_gen_.params() = gen.params();
  MatF dh0_best, dh0_last;
  bool adversarial = false;
  both(
      threads_ > 1,
      [&] {
        MatF h0;
        initial_state<float>(ctx, z_best, b.scenes, h0);
        helper_gen_.decode(h0, b.obs_rel.bottomRows(2));
        helper_gen_.zero_grad();
        helper_gen_.decode_backward(dbest * static_cast<float>(hyper.l2_weight), dh0_best);
      },
      [&] {
        MatF h0;
        initial_state<float>(ctx, z.back(), b.scenes, h0);
        MatF fake(O2 + T2, N);
        fake.topRows(O2) = b.obs_rel;
        fake.bottomRows(T2) = gen.decode(h0, b.obs_rel.bottomRows(2));
        const MatF& scores = disc.forward(fake, b.first_pos, b.scenes);
        nn::Row<float> dscores;
        st.g_adv = bce(scores, label, dscores);
        MatF dfake;
        // D's own gradients are discarded: its step zeroes them first. When no score passes a
        // gradient (a discriminator whose ReLU'd scores are all 0, SGAN-20VP-20's usual state),
        // the adversarial term sends nothing into the generator: its backward would add zeros.
        adversarial = disc.predicted_backward(dscores, dfake);
        gen.zero_grad();
        if (adversarial) gen.decode_backward(dfake.bottomRows(T2), dh0_last);
      });
  gen.grads() += helper_gen_.grads();
  const Index C = gen.context_size();
  if (adversarial) gen.encode_backward(dh0_best.topRows(C) + dh0_last.topRows(C));
  else gen.encode_backward(dh0_best.topRows(C));
  if (hyper.g_clip > 0) nn::clip_grad_norm<float>(gen.grads(), hyper.g_clip);
  gen_adam.step(gen.params(), gen.grads());
}

namespace {

// ------------------------------------------------------------------ the inputs and the schedule

std::string algo_name(bool pooling) { return pooling ? "sgan-p" : "sgan"; }

/// Batch g of the run: epoch g / per_epoch reshuffles all windows (a permutation drawn from
/// the seed and the epoch alone), the last batch of an epoch may be short (the authors'
/// DataLoader keeps it). Stateless, so a resumed run draws the same batches.
class Schedule {
 public:
  Schedule(int windows, int batch, std::uint64_t seed) : windows_(windows), batch_(batch), seed_(seed) {}
  int per_epoch() const { return (windows_ + batch_ - 1) / batch_; }
  std::vector<int> batch(long g) {
    const long epoch = g / per_epoch();
    if (epoch != epoch_) {
      order_.resize(static_cast<size_t>(windows_));
      std::iota(order_.begin(), order_.end(), 0);
      nn::Rng rng(learn::task_seed(seed_ ^ 0x5CA7, static_cast<std::uint64_t>(epoch)));
      for (size_t i = order_.size(); i > 1; --i)
        std::swap(order_[i - 1], order_[static_cast<size_t>(rng.engine()() % i)]);
      epoch_ = epoch;
    }
    const size_t from = static_cast<size_t>(g % per_epoch()) * static_cast<size_t>(batch_);
    return {order_.begin() + static_cast<long>(from),
            order_.begin() + static_cast<long>(std::min(order_.size(), from + static_cast<size_t>(batch_)))};
  }

 private:
  int windows_, batch_;
  std::uint64_t seed_;
  long epoch_ = -1;
  std::vector<int> order_;
};

struct Counters {
  long iteration = 0;
  double wall_seconds = 0;
  long best_iteration = 0;
  double best_ade = INFINITY, best_fde = INFINITY;
};

/// Checkpoints hold finite numbers only: "no best yet" (infinity) is stored as -1.
double none_if_inf(double v) { return std::isfinite(v) ? v : -1.0; }

std::vector<std::pair<std::string, std::string>> model_header(const SganDef& def, bool pooling) {
  std::vector<std::pair<std::string, std::string>> h{{"model", "social_gan"}, {"algo", algo_name(pooling)}};
  for (const auto& [k, v] : def.describe()) h.emplace_back("gen." + k, v);
  return h;
}

void save_model(const std::string& path, const SganDef& def, bool pooling, const Vec<float>& params,
                const Counters& c) {
  nn::Checkpoint ckpt;
  for (const auto& [k, v] : model_header(def, pooling)) ckpt.set(k, v);
  ckpt.set("best_iteration", std::to_string(c.best_iteration));
  ckpt.put<float>("generator.params", params);
  nn::save_checkpoint(path, ckpt);
}

void save_state(const std::string& dir, const SganLearner& l, bool pooling, std::uint64_t seed, const Vec<float>& best,
                const Counters& c) {
  nn::Checkpoint ckpt;
  for (const auto& [k, v] : model_header(l.def, pooling)) ckpt.set(k, v);
  ckpt.set("state.seed", std::to_string(seed));
  ckpt.put("state.counters", std::vector<double>{static_cast<double>(c.iteration), static_cast<double>(c.best_iteration),
                                                 c.wall_seconds, none_if_inf(c.best_ade), none_if_inf(c.best_fde)});
  ckpt.put<float>("generator.params", l.gen.params());
  ckpt.put<float>("disc.params", l.disc.params());
  ckpt.put<float>("best.params", best);
  l.gen_adam.save(ckpt, "gen_adam");
  l.disc_adam.save(ckpt, "disc_adam");
  nn::save_checkpoint(dir + "/state.ckpt", ckpt);
}

void restore_state(const std::string& path, bool pooling, SganLearner& l, Vec<float>& best, Counters& c,
                   std::uint64_t& seed) {
  const nn::Checkpoint ckpt = nn::load_checkpoint(path);
  nn::require_header(ckpt, model_header(l.def, pooling), path);
  const std::string* sd = ckpt.find("state.seed");
  const auto [end, err] = sd ? std::from_chars(sd->data(), sd->data() + sd->size(), seed)
                             : std::from_chars_result{nullptr, std::errc::invalid_argument};
  if (err != std::errc() || end != sd->data() + sd->size())
    throw InputError({path, 0, 0}, "resume state has no valid 'state.seed'");
  nn::read_array<float>(ckpt, "generator.params", l.gen.size(), l.gen.params(), path);
  nn::read_array<float>(ckpt, "disc.params", l.disc.size(), l.disc.params(), path);
  nn::read_array<float>(ckpt, "best.params", l.gen.size(), best, path);
  l.gen_adam.load(ckpt, "gen_adam", path);
  l.disc_adam.load(ckpt, "disc_adam", path);
  Vec<double> counters;
  nn::read_array<double>(ckpt, "state.counters", 5, counters, path);
  c.iteration = static_cast<long>(counters(0));
  c.best_iteration = static_cast<long>(counters(1));
  c.wall_seconds = counters(2);
  c.best_ade = counters(3) < 0 ? INFINITY : counters(3);  // -1: no validation yet
  c.best_fde = counters(4) < 0 ? INFINITY : counters(4);
  if (c.iteration < 0 || c.best_iteration < 0 || c.best_iteration > c.iteration)
    throw InputError({path, 0, 0}, "resume state has invalid counters (iteration, best iteration)");
}

const char* kLogHeader = "iteration,epoch,wall_s,ped_traj_per_s,d_loss,d_real,d_fake,g_adv,g_l2,val_ade,val_fde,best\n";

/// The log rows of a resumed run up to its checkpoint's iteration (the rest were never saved
/// with a checkpoint).
std::string resumed_log(const std::string& path, long iteration) {
  std::string out = kLogHeader;
  if (!std::filesystem::exists(path)) return out;
  std::istringstream in(read_file(path));
  std::string line;
  std::getline(in, line);
  while (std::getline(in, line)) {
    char* end = nullptr;
    const long it = std::strtol(line.c_str(), &end, 10);
    if (end != line.c_str() && *end == ',' && it <= iteration) out += line + "\n";
  }
  return out;
}

std::vector<SganWindow> split_windows(const std::string& dataset, const std::string& split, const SganOptions& o) {
  const std::string dir = (std::filesystem::path(dataset) / split).string();
  if (!std::filesystem::is_directory(dir))
    throw InputError({dataset, 0, 0}, "no " + split + "/ folder; --dataset takes one scene of a leave-one-out split "
                                      "(e.g. assets/eth_ucy/zara1, with train/, val/ and test/)");
  std::vector<SganWindow> w = folder_windows(dir, o);
  if (w.empty()) throw InputError({dir, 0, 0}, "no Social-GAN window (20 frames with 2 or more pedestrians)");
  return w;
}

}  // namespace

SganTrainSummary train_sgan(const SganTrainRequest& req) {
  const SganDef def = sgan_def(req.pooling);
  SganOptions so;
  so.obs_len = def.obs_len;
  so.pred_len = def.pred_len;
  return train_sgan(split_windows(req.dataset, "train", so), split_windows(req.dataset, "val", so), req);
}

SganTrainSummary train_sgan(const std::vector<SganWindow>& train, const std::vector<SganWindow>& val,
                            const SganTrainRequest& req) {
  if (train.empty()) throw std::invalid_argument("train_sgan: no training windows");
  const SganDef def = sgan_def(req.pooling);
  const SganHyper& hy = req.hyper;
  const long total = req.iterations >= 0 ? req.iterations
                                         : static_cast<long>(hy.epochs * static_cast<double>(train.size()) / hy.batch);
  std::uint64_t seed = req.seed;
  SganLearner learner(def, hy, seed, req.threads);
  Vec<float> best = learner.gen.params();
  Counters c;
  const std::string state = req.out_dir + "/state.ckpt", log_path = req.out_dir + "/train_log.csv";
  if (req.resume) restore_state(state, req.pooling, learner, best, c, seed);
  std::string log = req.resume ? resumed_log(log_path, c.iteration) : std::string(kLogHeader);

  std::error_code ec;
  std::filesystem::create_directories(req.out_dir, ec);
  if (ec) throw std::runtime_error(req.out_dir + ": cannot create directory: " + ec.message());

  Schedule schedule(static_cast<int>(train.size()), hy.batch, seed);
  SampleOptions vo;
  vo.samples = 1;
  vo.seed = seed ^ 0x7A1;  // the same noise at every validation
  vo.threads = req.threads;
  const bool tty = ::isatty(STDERR_FILENO) != 0;
  if (req.progress)
    std::fprintf(stderr, "%s: %zu train windows (%ld trajectories), %zu val windows; %ld iterations (%.0f epochs of %d)\n",
                 algo_name(req.pooling).c_str(), train.size(), count_trajectories(train), val.size(), total, hy.epochs,
                 schedule.per_epoch());

  const auto t0 = Clock::now();
  const double wall_before = c.wall_seconds;
  auto wall = [&] { return wall_before + std::chrono::duration<double>(Clock::now() - t0).count(); };
  SganStepStats sum;
  long peds = 0, steps = 0;
  auto interval_start = Clock::now();
  // The log first: killed before the state, the log holds rows the state has not reached
  // (resumed_log drops them), never a state whose rows are missing.
  auto checkpoint = [&] {
    c.wall_seconds = wall();
    write_file_atomic(log_path, log);
    save_state(req.out_dir, learner, req.pooling, seed, best, c);
    save_model(req.out_dir + "/model.ckpt", def, req.pooling, best, c);
  };
  while (c.iteration < total && !learn::interrupt_flag().load()) {
    SganStepStats st;
    nn::Rng rng(learn::task_seed(seed ^ 0x56A9, static_cast<std::uint64_t>(c.iteration)));
    const SganBatch bd = make_batch(train, schedule.batch(2 * c.iteration), def.obs_len, def.pred_len);
    learner.discriminator_step(bd, rng, st);
    const SganBatch bg = make_batch(train, schedule.batch(2 * c.iteration + 1), def.obs_len, def.pred_len);
    learner.generator_step(bg, rng, st);
    ++c.iteration;
    if (!std::isfinite(st.d_loss + st.g_adv + st.g_l2) || !learner.gen.params().allFinite() ||
        !learner.disc.params().allFinite())
      throw learn::TrainingDiverged(static_cast<int>(c.iteration), "losses or parameters",
                                    "training diverged at iteration " + std::to_string(c.iteration) +
                                        ": a loss or a parameter is not finite; " + req.out_dir +
                                        "/ keeps the last checkpoint");
    sum.d_loss += st.d_loss, sum.d_real += st.d_real, sum.d_fake += st.d_fake, sum.g_adv += st.g_adv,
        sum.g_l2 += st.g_l2;
    peds += bd.peds() + bg.peds();
    ++steps;
    const bool validate = c.iteration % hy.checkpoint_every == 0 || c.iteration == total;
    if (!validate) continue;
    // Validation: one sample per pedestrian, the authors' check_accuracy ADE; keep the best.
    const double secs = std::chrono::duration<double>(Clock::now() - interval_start).count();
    SganMetrics m;
    m.ade = m.fde = NAN;
    if (!val.empty()) m = score_predictions(val, sample_windows(learner.gen, val, vo), def.obs_len, def.pred_len);
    const bool improved = val.empty() || m.ade < c.best_ade;
    if (improved) {
      c.best_ade = m.ade, c.best_fde = m.fde, c.best_iteration = c.iteration;
      best = learner.gen.params();
    }
    char row[512];
    const double n = static_cast<double>(steps);
    std::snprintf(row, sizeof row, "%ld,%.3f,%.3f,%.1f,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%d\n", c.iteration,
                  static_cast<double>(2 * c.iteration) / schedule.per_epoch(), wall(), peds / std::max(secs, 1e-9),
                  sum.d_loss / n, sum.d_real / n, sum.d_fake / n, sum.g_adv / n, sum.g_l2 / n, m.ade, m.fde,
                  improved ? 1 : 0);
    log += row;
    if (req.progress) {
      const double rate = peds / std::max(secs, 1e-9), it_rate = n / std::max(secs, 1e-9);
      std::fprintf(stderr,
                   "%siter %ld/%ld | %.0f ped-traj/s | D %.3f | G adv %.3f l2 %.3f | val ADE %.3f FDE %.3f (best %.3f @ "
                   "%ld) | ETA %.1f min%s",
                   tty ? "\r\033[K" : "", c.iteration, total, rate, sum.d_loss / n, sum.g_adv / n, sum.g_l2 / n, m.ade,
                   m.fde, c.best_ade, c.best_iteration, (total - c.iteration) / it_rate / 60.0,
                   tty ? "" : "\n");
      std::fflush(stderr);
    }
    checkpoint();
    sum = {};
    peds = steps = 0;
    interval_start = Clock::now();
  }
  if (req.progress && tty) std::fprintf(stderr, "\n");
  SganTrainSummary s;
  s.interrupted = learn::interrupt_flag().load();
  checkpoint();
  s.iterations = c.iteration;
  s.wall_seconds = c.wall_seconds;
  s.best_iteration = c.best_iteration;
  s.best_val_ade = c.best_ade;
  s.best_val_fde = c.best_fde;
  return s;
}

Generator<float> load_generator(const std::string& path) {
  const nn::Checkpoint ckpt = nn::load_checkpoint(path);
  const std::string* model = ckpt.find("model");
  const std::string* algo = ckpt.find("algo");
  if (!model || *model != "social_gan" || !algo || (*algo != "sgan" && *algo != "sgan-p"))
    throw InputError({path, 0, 0}, "not a Social-GAN model (crowdgail train --algo sgan|sgan-p writes one)");
  const bool pooling = *algo == "sgan-p";
  const SganDef def = sgan_def(pooling);
  nn::require_header(ckpt, model_header(def, pooling), path);
  Generator<float> gen(def, 0);
  nn::read_array<float>(ckpt, "generator.params", gen.size(), gen.params(), path);
  return gen;
}

}  // namespace cg::sgan
