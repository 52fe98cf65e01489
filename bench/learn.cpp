// build/bench/learn: throughput of the neural-network core, one JSON object per line:
//   {"bench":"learn","case":"mlp"|"memorygail","measure":"infer"|"ppo_step"|"disc_step"|
//    "disc_step_gp","batch":B,"threads":1,"metric":"samples_per_s","value":V}
// Policy inference at batch 1 and 256, one PPO step at 256 (forward, clipped surrogate +
// value loss, backward, gradient clipping, Adam) and one discriminator step at 256 (128
// expert + 128 policy; disc_step_gp adds the gradient penalty), float32, one thread,
// median of 5 repetitions of at least 0.2 s each. The machine is shared, so every line also
// carries "cpu_value" (samples per second of this thread's CPU time, CLOCK_THREAD_CPUTIME_ID,
// the figure to compare under load; median of the same 5 repetitions) and "load_avg" (the
// 1-minute load average when the case finished).
// Cases (issue 3): mlp = 5 -> 64 -> 64 -> 2 tanh, value head alike, discriminator
// 7 -> 64 -> 64 -> 1; memorygail = window 8 x 5 through an LSTM of 64, cat(state 5, h) ->
// 64 -> 64 -> 2, value head on the shared LSTM, discriminator with its own LSTM plus the
// action -> 64 -> 64 -> 1.
// sgan / sgan-p (issue 14): Social-GAN SGAN-20V-20 / SGAN-20VP-20 on zara1's train windows
// (assets/eth_ucy/zara1/train), "metric":"ped_traj_per_s": "train_iter" = one training iteration
// (a discriminator step on one batch of 64 windows, a generator step with k = 20 on the next),
// pedestrian-trajectories of both batches per second, the figure the authors' 2,078-2,809
// compares with; "infer_20" = 20 samples for every pedestrian of a batch of 64 windows,
// pedestrian-trajectories (each with its 20 samples) per second. "threads" 1 and 2.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <functional>
#include <string>
#include <vector>

#include "learning/nn/models.h"
#include "learning/nn/optim.h"
#include "learning/sgan/evaluate.h"
#include "learning/sgan/train.h"

using namespace cg::nn;

namespace {

Mat<float> random_batch(Index rows, Index cols, Rng& rng) {
  Mat<float> m(rows, cols);
  for (Index j = 0; j < cols; ++j)
    for (Index i = 0; i < rows; ++i) m(i, j) = static_cast<float>(rng.normal());
  return m;
}

double thread_cpu_seconds() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

double load_average() {
  double load = -1;
  if (FILE* f = std::fopen("/proc/loadavg", "r")) {
    if (std::fscanf(f, "%lf", &load) != 1) load = -1;
    std::fclose(f);
  }
  return load;
}

struct Rate {
  double wall = 0;  ///< samples per wall-clock second (median of 5)
  double cpu = 0;   ///< samples per second of thread CPU time (median of 5)
};

// Median over 5 repetitions of samples/s; each repetition runs `step` until 0.2 s passed.
Rate samples_per_s(Index batch, const std::function<void()>& step) {
  using Clock = std::chrono::steady_clock;
  for (int i = 0; i < 3; ++i) step();  // warm-up: workspaces allocated, caches hot
  std::vector<double> wall, cpu;
  for (int rep = 0; rep < 5; ++rep) {
    long n = 0;
    const auto start = Clock::now();
    const double cpu_start = thread_cpu_seconds();
    double elapsed = 0;
    do {
      step();
      ++n;
      elapsed = std::chrono::duration<double>(Clock::now() - start).count();
    } while (elapsed < 0.2);
    const double cpu_elapsed = thread_cpu_seconds() - cpu_start;
    wall.push_back(static_cast<double>(n * batch) / elapsed);
    cpu.push_back(static_cast<double>(n * batch) / std::max(cpu_elapsed, 1e-9));
  }
  std::sort(wall.begin(), wall.end());
  std::sort(cpu.begin(), cpu.end());
  return {wall[2], cpu[2]};
}

void report(const char* name, const char* measure, Index batch, Rate r) {
  std::printf("{\"bench\":\"learn\",\"case\":\"%s\",\"measure\":\"%s\",\"batch\":%ld,\"threads\":1,"
              "\"metric\":\"samples_per_s\",\"value\":%.0f,\"cpu_value\":%.0f,\"load_avg\":%.2f}\n",
              name, measure, static_cast<long>(batch), r.wall, r.cpu, load_average());
  std::fflush(stdout);
}

void run_case(const char* name, const ActorCriticDef& pdef, const DiscriminatorDef& ddef) {
  Rng rng(1);
  ActorCritic<float> ac(pdef, 1);
  Discriminator<float> disc(ddef, 2);
  const Index rows = pdef.obs.rows();

  for (Index batch : {Index(1), Index(256)}) {
    const Mat<float> obs = random_batch(rows, batch, rng);
    volatile float sink = 0;  // keeps the result observable
    const Rate r = samples_per_s(batch, [&] { sink = sink + ac.mean(obs)(0, 0); });
    report(name, "infer", batch, r);
  }

  const Index B = 256;
  const Mat<float> obs = random_batch(rows, B, rng);
  Mat<float> actions;
  ac.sample(ac.mean(obs), rng, actions);
  Row<float> logp_old;
  ac.log_prob(obs, actions, logp_old);
  const Row<float> adv = random_batch(1, B, rng), ret = random_batch(1, B, rng), v_old = random_batch(1, B, rng);
  Adam<float> adam(ac.size());
  const PpoConfig cfg;
  const Rate ppo = samples_per_s(B, [&] {
    ac.zero_grad();
    ac.ppo_loss(obs, actions, logp_old, adv, ret, v_old, cfg);
    clip_grad_norm<float>(ac.grads(), 0.5);
    adam.step(ac.params(), ac.grads());
  });
  report(name, "ppo_step", B, ppo);

  const Mat<float> expert = random_batch(disc.input_rows(), B / 2, rng);
  const Mat<float> policy = random_batch(disc.input_rows(), B / 2, rng);
  Adam<float> dadam(disc.size());
  for (double lambda : {0.0, 10.0}) {
    const Rate r = samples_per_s(B, [&] {
      disc.zero_grad();
      disc.loss(expert, policy, lambda, rng);
      dadam.step(disc.params(), disc.grads());
    });
    report(name, lambda > 0 ? "disc_step_gp" : "disc_step", B, r);
  }
}

void report_sgan(const char* name, const char* measure, int threads, Index batch, Rate r) {
  std::printf("{\"bench\":\"learn\",\"case\":\"%s\",\"measure\":\"%s\",\"batch\":%ld,\"threads\":%d,"
              "\"metric\":\"ped_traj_per_s\",\"value\":%.0f,\"cpu_value\":%.0f,\"load_avg\":%.2f}\n",
              name, measure, static_cast<long>(batch), threads, r.wall, r.cpu, load_average());
  std::fflush(stdout);
}

void run_sgan(const char* name, bool pooling) {
  cg::SganOptions so;
  const auto windows = cg::sgan::folder_windows(std::string(CROWDGAIL_SCENES_DIR) + "/../assets/eth_ucy/zara1/train", so);
  std::vector<int> first(64), second(64);
  for (int i = 0; i < 64; ++i) first[i] = 37 * i % static_cast<int>(windows.size()), second[i] = (37 * i + 11) % static_cast<int>(windows.size());
  const auto a = cg::sgan::make_batch(windows, first, so.obs_len, so.pred_len);
  const auto b = cg::sgan::make_batch(windows, second, so.obs_len, so.pred_len);
  for (int threads : {1, 2}) {
    cg::sgan::SganLearner learner(cg::sgan::sgan_def(pooling), cg::sgan::SganHyper{}, 1, threads);
    Rng rng(3);
    cg::sgan::SganStepStats st;
    // CPU time of the calling thread only would miss the helper thread: with 2 threads the
    // cpu figure is per CPU-second of the main thread.
    const Rate r = samples_per_s(a.peds() + b.peds(), [&] {
      learner.discriminator_step(a, rng, st);
      learner.generator_step(b, rng, st);
    });
    report_sgan(name, "train_iter", threads, 64, r);
  }
  std::vector<cg::SganWindow> some(windows.begin(), windows.begin() + 64);
  cg::sgan::SampleOptions o;
  o.samples = 20;
  cg::sgan::Generator<float> gen(cg::sgan::sgan_def(pooling), 1);
  volatile float sink = 0;
  const Rate r = samples_per_s(cg::sgan::count_trajectories(some), [&] {
    sink = sink + cg::sgan::sample_windows(gen, some, o)[0][0](0, 0);
  });
  report_sgan(name, "infer_20", 1, 64, r);
}

}  // namespace

int main(int argc, char** argv) {
  // Optional argument: run only the named case (for profiling), e.g. `learn memorygail`.
  const std::string only = argc > 1 ? argv[1] : "";
  if (!only.empty() && only != "mlp" && only != "memorygail" && only != "sgan" && only != "sgan-p") {
    std::fprintf(stderr, "learn: unknown case '%s'; allowed: mlp, memorygail, sgan, sgan-p\n", only.c_str());
    return 2;
  }
  ActorCriticDef mlp;
  mlp.obs = {5, 0, 0};
  mlp.hidden = {64, 64};
  DiscriminatorDef mlp_d;
  mlp_d.obs = mlp.obs;
  mlp_d.hidden = {64, 64};
  if (only.empty() || only == "mlp") run_case("mlp", mlp, mlp_d);

  ActorCriticDef mem;
  mem.obs = {5, 8, 5};
  mem.lstm_hidden = 64;
  mem.hidden = {64, 64};
  DiscriminatorDef mem_d;
  mem_d.obs = mem.obs;
  mem_d.lstm_hidden = 64;
  mem_d.hidden = {64, 64};
  if (only.empty() || only == "memorygail") run_case("memorygail", mem, mem_d);
  if (only.empty() || only == "sgan") run_sgan("sgan", false);
  if (only.empty() || only == "sgan-p") run_sgan("sgan-p", true);
  return 0;
}
