#include "learning/trainer.h"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <map>
#include <numeric>
#include <sstream>

#include "learning/demo_buffer.h"
#include "learning/nn/checkpoint.h"
#include "learning/nn/models.h"
#include "learning/nn/optim.h"
#include "learning/policy.h"
#include "learning/rollout.h"
#include "sim/util/atomic_file.h"
#include "sim/util/errors.h"
#include "sim/scene.h"
#include "sim/trajectory.h"

namespace cg::learn {

std::atomic<bool>& interrupt_flag() {
  static std::atomic<bool> flag{false};
  return flag;
}

namespace {

using Clock = std::chrono::steady_clock;
using Mat = Eigen::MatrixXf;
using Row = Eigen::RowVectorXf;

// ------------------------------------------------------------------ discriminator input
// Rows: [state (state_dim); absorbing flag (1, when enabled); window; action (2)]. An
// absorbing sample (DAC, Kostrikov et al. 2019) is all zeros with the flag set.
nn::DiscriminatorDef disc_def(const TrainConfig& cfg) {
  nn::DiscriminatorDef d;
  d.obs = network_obs(cfg.obs_spec());
  if (cfg.absorbing) d.obs.state_dim += 1;
  d.action_dim = 2;
  d.lstm_hidden = cfg.disc_lstm_hidden;
  d.hidden.assign(cfg.disc_hidden.begin(), cfg.disc_hidden.end());
  return d;
}

/// Column `out_col` of `out` from observation column `obs` (normalised) and action `act`.
void put_disc_column(const ObsSpec& spec, bool absorbing, const float* obs, const float* act,
                     Mat& out, Eigen::Index out_col) {
  const int sd = spec.state_dim(), wd = spec.window_len() * ObsSpec::kTuple;
  float* o = out.col(out_col).data();
  std::copy(obs, obs + sd, o);
  int r = sd;
  if (absorbing) o[r++] = 0.0f;
  std::copy(obs + sd, obs + sd + wd, o + r);
  r += wd;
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
    case RewardKind::NegLog1mD: return softplus(l);    // -log(1 - D)
    case RewardKind::LogD: return -softplus(-l);       // log D
    case RewardKind::Logit: return l;                  // log D - log(1 - D)
  }
  return l;
}

// ------------------------------------------------------------------ one iteration's data
struct PathSpan {
  Eigen::Index begin = 0, length = 0;
  EndKind end = EndKind::Timeout;
};

struct Batch {
  Mat raw, obs, act, env_act, finals;  // obs/finals normalised
  Mat mirrored;                        // normalised mirror of raw (mirror_coef > 0)
  Row logp, values, penalty, rewards, adv, ret, final_values;
  std::vector<PathSpan> paths;
  int reached = 0, collided = 0, goal_paths = 0;
  Eigen::Index size() const { return act.cols(); }
};

void append_results(const std::vector<TaskResult>& results, int dim, std::vector<float>& raw,
                    std::vector<float>& act, std::vector<float>& logp, std::vector<float>& values,
                    std::vector<float>& penalty, std::vector<float>& finals, Batch& b) {
  for (const TaskResult& r : results) {
    for (const LearnedPath& p : r.paths) {
      if (p.steps == 0) continue;
      PathSpan span;
      span.begin = static_cast<Eigen::Index>(logp.size());
      span.length = p.steps;
      span.end = p.end;
      b.paths.push_back(span);
      raw.insert(raw.end(), p.obs.begin(), p.obs.end());
      act.insert(act.end(), p.actions.begin(), p.actions.end());
      logp.insert(logp.end(), p.logp.begin(), p.logp.end());
      values.insert(values.end(), p.values.begin(), p.values.end());
      penalty.insert(penalty.end(), p.penalty.begin(), p.penalty.end());
      if (p.final_obs.size() == static_cast<size_t>(dim)) finals.insert(finals.end(), p.final_obs.begin(), p.final_obs.end());
      else finals.insert(finals.end(), static_cast<size_t>(dim), 0.0f);
      b.reached += p.reached ? 1 : 0;
      b.collided += p.collided ? 1 : 0;
      b.goal_paths += p.end == EndKind::Goal ? 1 : 0;
    }
  }
}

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

void normalise_advantages(Row& a) {
  if (a.size() < 2) return;
  const float mean = a.mean();
  const float var = (a.array() - mean).square().mean();
  a = (a.array() - mean) / (std::sqrt(var) + 1e-8f);
}

// ------------------------------------------------------------------ the training state
struct State {
  TrainConfig cfg;
  NavPolicy policy;
  nn::Discriminator<float> disc;
  nn::Adam<float> adam;        // policy (PPO: all parameters; TRPO: unused) / BC
  nn::Adam<float> value_adam;  // TRPO's value-head fit (the value suffix only)
  nn::Adam<float> disc_adam;
  int iteration = 0;
  long env_steps = 0;
  double wall_seconds = 0;

  explicit State(const TrainConfig& c)
      : cfg(c), policy(c), disc(disc_def(c), c.seed + 7919),
        adam(policy.net().size(), nn::AdamConfig{c.lr}),
        value_adam(policy.net().size() - policy.net().policy_size(), nn::AdamConfig{c.lr}),
        disc_adam(disc.size(), nn::AdamConfig{c.disc_lr}) {}
};

void save_state(const std::string& dir, const State& s) {
  nn::Checkpoint ckpt;
  s.policy.save(ckpt);
  ckpt.set("state.iteration", std::to_string(s.iteration));
  ckpt.set("state.env_steps", std::to_string(s.env_steps));
  ckpt.set("state.wall_seconds", std::to_string(s.wall_seconds));
  for (const auto& [k, v] : s.disc.describe()) ckpt.set("disc." + k, v);
  ckpt.put<float>("disc.params", s.disc.params());
  s.adam.save(ckpt, "adam");
  s.value_adam.save(ckpt, "value_adam");
  s.disc_adam.save(ckpt, "disc_adam");
  nn::save_checkpoint(dir + "/state.ckpt", ckpt);
  s.policy.save(dir + "/model.ckpt");
}

long header_long(const nn::Checkpoint& c, const std::string& key, const std::string& path) {
  const std::string* v = c.find(key);
  try {
    if (v) return std::stol(*v);
  } catch (const std::exception&) {
  }
  throw InputError({path, 0, 0}, "resume state has no valid '" + key + "'");
}

void load_state(const std::string& dir, State& s) {
  const std::string path = dir + "/state.ckpt";
  const nn::Checkpoint ckpt = nn::load_checkpoint(path);
  nn::require_header(ckpt, [&] {
    std::vector<std::pair<std::string, std::string>> e;
    for (const auto& [k, v] : s.disc.describe()) e.emplace_back("disc." + k, v);
    for (const auto& [k, v] : s.policy.net().describe()) e.emplace_back("net." + k, v);
    return e;
  }(), path);
  nn::read_array<float>(ckpt, "policy.params", s.policy.net().size(), s.policy.net().params(), path);
  s.policy.norm().load(ckpt, "policy.norm", path);
  nn::read_array<float>(ckpt, "disc.params", s.disc.size(), s.disc.params(), path);
  s.adam.load(ckpt, "adam", path);
  s.value_adam.load(ckpt, "value_adam", path);
  s.disc_adam.load(ckpt, "disc_adam", path);
  s.iteration = static_cast<int>(header_long(ckpt, "state.iteration", path));
  s.env_steps = header_long(ckpt, "state.env_steps", path);
  if (const std::string* w = ckpt.find("state.wall_seconds")) s.wall_seconds = std::atof(w->c_str());
}

/// The normalised mirror images (learning/observation.h) of raw observations (dim x N).
void normalised_mirror(const NavPolicy& policy, const Mat& raw, Mat& out) {
  Mat m = raw;
  for (Eigen::Index k = 0; k < m.cols(); ++k)
    mirror_observation(policy.spec(), std::span<float>(m.col(k).data(), static_cast<size_t>(m.rows())));
  policy.normalize(m, out);
}

// ------------------------------------------------------------------ behaviour cloning
/// `demo_mirror`: the normalised mirror of demo_obs when mirror_coef > 0 (else unused).
double bc_epoch(State& s, const SequentialDemoBuffer& demos, const Mat& demo_obs, const Mat& demo_mirror,
                nn::Adam<float>& adam, nn::Rng& rng) {
  auto& net = s.policy.net();
  const auto idx = permutation(demo_obs.cols(), rng);
  const size_t mb = static_cast<size_t>(std::max(1, s.cfg.minibatch));
  Mat o, a, m;
  double total = 0;
  int batches = 0;
  for (size_t from = 0; from < idx.size(); from += mb) {
    const size_t count = std::min(mb, idx.size() - from);
    gather(demo_obs, idx, from, count, o);
    gather(demos.actions(), idx, from, count, a);
    net.zero_grad();
    total += net.bc_loss(o, a);
    if (s.cfg.mirror_coef > 0) {
      gather(demo_mirror, idx, from, count, m);
      net.mirror_loss(o, m, static_cast<float>(s.cfg.mirror_coef));
    }
    if (s.cfg.max_grad_norm > 0) nn::clip_grad_norm<float>(net.grads(), s.cfg.max_grad_norm);
    adam.step(net.params(), net.grads());
    ++batches;
  }
  return batches ? total / batches : 0.0;
}

// ------------------------------------------------------------------ TRPO (Schulman et al. 2015)
struct TrpoStats {
  double surrogate_before = 0, surrogate_after = 0, kl = 0;
  int backtracks = -1;  // -1: no acceptable step
};

TrpoStats trpo_step(State& s, const Batch& b, Row adv) {
  auto& net = s.policy.net();
  const Eigen::Index P = net.policy_size(), N = net.size();
  normalise_advantages(adv);
  TrpoStats st;
  net.zero_grad();
  st.surrogate_before = net.surrogate_loss(b.obs, b.act, b.logp, adv, true);
  const Eigen::VectorXf g = net.grads().head(P);
  const Mat mean_old = net.mean(b.obs);
  const Eigen::VectorXf log_std_old = net.log_std();
  // Conjugate gradient on F x = -g (F: the KL Hessian, by Fisher-vector products).
  Eigen::VectorXf full = Eigen::VectorXf::Zero(N), fv(N);
  auto fvp = [&](const Eigen::VectorXf& v) {
    full.head(P) = v;
    net.fisher_vector_product(b.obs, full, static_cast<float>(s.cfg.cg_damping), fv);
    return Eigen::VectorXf(fv.head(P));
  };
  Eigen::VectorXf x = Eigen::VectorXf::Zero(P), r = -g, p = r;
  float rr = r.dot(r);
  for (int k = 0; k < s.cfg.cg_iters && rr > 1e-10f; ++k) {
    const Eigen::VectorXf Ap = fvp(p);
    const float alpha = rr / std::max(p.dot(Ap), 1e-12f);
    x += alpha * p;
    r -= alpha * Ap;
    const float rr_new = r.dot(r);
    p = r + (rr_new / rr) * p;
    rr = rr_new;
  }
  const float shs = 0.5f * x.dot(fvp(x));
  if (!(shs > 0) || !std::isfinite(shs)) return st;
  const Eigen::VectorXf step = x * std::sqrt(static_cast<float>(s.cfg.max_kl) / shs);
  const Eigen::VectorXf theta0 = net.params().head(P);
  for (int k = 0; k < s.cfg.line_search_steps; ++k) {
    net.params().head(P) = theta0 + std::ldexp(1.0f, -k) * step;
    const double loss = net.surrogate_loss(b.obs, b.act, b.logp, adv, false);
    const double kl = net.kl_loss(b.obs, mean_old, log_std_old, false);
    if (std::isfinite(loss) && kl <= s.cfg.accept_kl_ratio * s.cfg.max_kl && loss < st.surrogate_before) {
      st.surrogate_after = loss;
      st.kl = kl;
      st.backtracks = k;
      return st;
    }
  }
  net.params().head(P) = theta0;  // no step satisfied the trust region
  st.surrogate_after = st.surrogate_before;
  return st;
}

double fit_value(State& s, const Batch& b, nn::Rng& rng) {
  auto& net = s.policy.net();
  const Eigen::Index P = net.policy_size(), V = net.size() - P;
  const size_t mb = static_cast<size_t>(std::max(1, s.cfg.minibatch));
  Mat o;
  Row ret;
  double total = 0;
  int batches = 0;
  for (int e = 0; e < s.cfg.value_epochs; ++e) {
    const auto idx = permutation(b.size(), rng);
    for (size_t from = 0; from < idx.size(); from += mb) {
      const size_t count = std::min(mb, idx.size() - from);
      gather(b.obs, idx, from, count, o);
      gather(b.ret, idx, from, count, ret);
      net.zero_grad();
      total += net.value_loss(o, ret);
      Eigen::Ref<Eigen::VectorXf> gv = net.grads().tail(V);
      if (s.cfg.max_grad_norm > 0) nn::clip_grad_norm<float>(gv, s.cfg.max_grad_norm);
      s.value_adam.step(net.params().tail(V), gv);
      ++batches;
    }
  }
  return batches ? total / batches : 0.0;
}

// ------------------------------------------------------------------ logging
struct LogRow {
  int iteration;
  long env_steps;
  double wall, steps_per_s, disc_loss, disc_expert_acc, disc_policy_acc, mean_reward, success, collision,
      policy_loss, value_loss, kl, log_std;
};

std::string log_csv(const std::vector<LogRow>& rows) {
  std::ostringstream o;
  o << "iteration,env_steps,wall_s,steps_per_s,disc_loss,disc_expert_acc,disc_policy_acc,mean_reward,"
       "success_rate,collision_rate,policy_loss,value_loss,kl,log_std\n";
  o.precision(6);
  for (const LogRow& r : rows)
    o << r.iteration << ',' << r.env_steps << ',' << r.wall << ',' << r.steps_per_s << ',' << r.disc_loss << ','
      << r.disc_expert_acc << ',' << r.disc_policy_acc << ',' << r.mean_reward << ',' << r.success << ','
      << r.collision << ',' << r.policy_loss << ',' << r.value_loss << ',' << r.kl << ',' << r.log_std << '\n';
  return o.str();
}

std::vector<LogRow> read_log(const std::string& path) {
  std::vector<LogRow> rows;
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);
  while (std::getline(in, line)) {
    LogRow r{};
    char c;
    std::istringstream s(line);
    if (s >> r.iteration >> c >> r.env_steps >> c >> r.wall >> c >> r.steps_per_s >> c >> r.disc_loss >> c >>
        r.disc_expert_acc >> c >> r.disc_policy_acc >> c >> r.mean_reward >> c >> r.success >> c >> r.collision >>
        c >> r.policy_loss >> c >> r.value_loss >> c >> r.kl >> c >> r.log_std)
      rows.push_back(r);
  }
  return rows;
}

std::string duration(double s) {
  char buf[32];
  if (!std::isfinite(s) || s < 0) return "?";
  if (s >= 3600) std::snprintf(buf, sizeof buf, "%dh%02dm", static_cast<int>(s / 3600), static_cast<int>(s / 60) % 60);
  else if (s >= 60) std::snprintf(buf, sizeof buf, "%dm%02ds", static_cast<int>(s / 60), static_cast<int>(s) % 60);
  else std::snprintf(buf, sizeof buf, "%.0fs", s);
  return buf;
}

/// Appends `count` joint tasks on episodes drawn from the scene's generators; their seeds
/// come from `pass_seed` with bit 63 set, disjoint from the small seeds of demo sets.
void add_scene_episodes(const Scene& scene, int count, std::uint64_t pass_seed, std::vector<RolloutTask>& tasks) {
  for (int k = 0; k < count; ++k) {
    RolloutTask t;
    t.scene_seed = task_seed(pass_seed ^ 0x5CE7E5EEDull, static_cast<std::uint64_t>(k)) | (1ull << 63);
    t.episode = -1 - k;
    const auto agents = resolve_agents(scene, *t.scene_seed);
    for (const AgentDef& a : agents) t.learned.push_back(a.id);
    tasks.push_back(std::move(t));
  }
}

}  // namespace

TrainSummary train(const TrainRequest& req) {
  namespace fs = std::filesystem;
  const Scene scene = load_scene(req.scene_path);
  const TrajectorySet demos = read_trajectory_csv(req.demos_path);
  if (demos.trajectories.empty()) throw InputError({req.demos_path, 0, 0}, "no trajectories to learn from");
  std::error_code ec;
  fs::create_directories(req.out_dir, ec);
  if (ec) throw std::runtime_error(req.out_dir + ": cannot create directory: " + ec.message());

  TrainConfig cfg = req.config;
  if (req.resume) {
    const std::string saved = req.out_dir + "/config.toml";
    if (!fs::exists(saved)) throw InputError({saved, 0, 0}, "--resume: no saved configuration here; train without --resume first");
    cfg = default_config(cfg.algo);
    apply_config_file(saved, cfg);
  }
  if (req.steps_override >= 0) cfg.total_steps = req.steps_override;
  cfg.threads = req.threads;
  validate(cfg, {req.resume ? req.out_dir + "/config.toml" : std::string("the training configuration")});
  write_file_atomic(req.out_dir + "/config.toml", to_toml(cfg));

  State s(cfg);
  const ObsSpec spec = cfg.obs_spec();
  const int dim = spec.dim();
  std::vector<LogRow> log;
  if (req.resume) {
    load_state(req.out_dir, s);
    log = read_log(req.out_dir + "/train_log.csv");
  }

  // v_pref per (episode, agent), from the scene (the CSV does not hold it).
  std::map<std::pair<int, int>, double> v_pref;
  for (int ep : demos.episodes()) {
    const auto trajs = demos.episode(ep);
    const auto defs = demo_agent_defs(scene, trajs);
    for (const auto& d : defs) v_pref[{ep, d.id}] = d.v_pref;
  }
  SequentialDemoBuffer buffer(demos, spec, [&](int ep, int agent) {
    auto it = v_pref.find({ep, agent});
    return it == v_pref.end() ? 1.0 : it->second;
  });
  if (cfg.mirror_demos) buffer.add_mirrored();
  if (buffer.size() == 0) throw InputError({req.demos_path, 0, 0}, "the demonstrations hold no transitions");

  const auto t0 = Clock::now();
  const double wall_before = s.wall_seconds;
  auto wall = [&] { return wall_before + std::chrono::duration<double>(Clock::now() - t0).count(); };
  const bool tty = ::isatty(STDERR_FILENO) != 0;
  Mat demo_obs;

  if (!req.resume) {
    s.policy.norm().update<float>(buffer.observations());
    // Behaviour cloning: the whole of `bc`, a warm start for the GAIL variants.
    if (cfg.bc_epochs > 0) {
      s.policy.normalize(buffer.observations(), demo_obs);
      Mat demo_mirror;
      if (cfg.mirror_coef > 0) normalised_mirror(s.policy, buffer.observations(), demo_mirror);
      nn::Adam<float> bc_adam(s.policy.net().size(), nn::AdamConfig{cfg.bc_lr});
      nn::Rng rng(task_seed(cfg.seed, 0xBC));
      double loss = 0;
      for (int e = 0; e < cfg.bc_epochs; ++e) loss = bc_epoch(s, buffer, demo_obs, demo_mirror, bc_adam, rng);
      if (req.progress) std::fprintf(stderr, "bc: %d epochs over %d samples, final NLL %.4f\n", cfg.bc_epochs, buffer.size(), loss);
      // GAIL explores from the cloned mean with the configured action noise.
      if (cfg.algo != Algo::Bc) s.policy.net().log_std().setConstant(static_cast<float>(cfg.init_log_std));
    }
  }
  const std::vector<RolloutTask> tasks = make_tasks(demos, cfg.joint());
  RolloutOptions ro;
  ro.mode = RolloutOptions::Mode::Sample;
  ro.record_training = true;
  ro.collision_terminal = cfg.collision_terminal;
  ro.comfort_coef = cfg.comfort_coef;
  if (cfg.comfort_distance >= 0) ro.comfort_override = cfg.comfort_distance;
  ro.collision_penalty = cfg.collision_penalty;

  TrainSummary summary;
  const bool gail = cfg.algo != Algo::Bc;
  while (gail && s.env_steps < cfg.total_steps && !interrupt_flag().load()) {
    const auto it_start = Clock::now();
    if (cfg.lr_anneal) {  // from the counters alone, so a resumed run anneals identically
      const double left = 1.0 - static_cast<double>(s.env_steps) / static_cast<double>(cfg.total_steps);
      s.adam.config().lr = s.value_adam.config().lr = cfg.lr * std::max(0.0, left);
    }
    // 1. Rollouts from every demonstration's start (passes until steps_per_iter).
    Batch b;
    std::vector<float> raw, act, logp, values, penalty, finals;
    for (int pass = 0; static_cast<long>(logp.size()) < cfg.steps_per_iter; ++pass) {
      const std::uint64_t seed = task_seed(cfg.seed, static_cast<std::uint64_t>(s.iteration) * 1000 + pass);
      std::vector<RolloutTask> pass_tasks = tasks;
      add_scene_episodes(scene, cfg.scene_episodes, seed, pass_tasks);
      const auto results = run_tasks(scene, demos, pass_tasks, s.policy, ro, seed, req.threads);
      const size_t before = logp.size();
      append_results(results, dim, raw, act, logp, values, penalty, finals, b);
      if (logp.size() == before) break;  // nothing to learn from (every task ends at once)
    }
    const auto N = static_cast<Eigen::Index>(logp.size());
    if (N == 0) throw std::runtime_error("rollouts produced no samples");
    b.raw = Eigen::Map<Mat>(raw.data(), dim, N);
    b.act = Eigen::Map<Mat>(act.data(), 2, N);
    b.logp = Eigen::Map<Row>(logp.data(), N);
    b.values = Eigen::Map<Row>(values.data(), N);
    b.penalty = Eigen::Map<Row>(penalty.data(), N);
    const auto P = static_cast<Eigen::Index>(b.paths.size());
    const Mat finals_raw = Eigen::Map<Mat>(finals.data(), dim, P);
    s.policy.normalize(b.raw, b.obs);
    s.policy.normalize(finals_raw, b.finals);
    if (cfg.mirror_coef > 0) normalised_mirror(s.policy, b.raw, b.mirrored);
    b.env_act.resize(2, N);
    for (Eigen::Index k = 0; k < N; ++k) {
      const Vec2 a = clip_length({b.act(0, k), b.act(1, k)}, 1.0);
      b.env_act(0, k) = static_cast<float>(a.x);
      b.env_act(1, k) = static_cast<float>(a.y);
    }
    s.policy.normalize(buffer.observations(), demo_obs);

    // 2. Discriminator (Eq. 4.1): expert = 1, policy = 0, with absorbing samples.
    nn::Rng rng(task_seed(cfg.seed ^ 0xD15C, static_cast<std::uint64_t>(s.iteration)));
    const int sd = spec.state_dim();
    const Eigen::Index expert_pool = buffer.size() + (cfg.absorbing ? buffer.goal_endings() : 0);
    const Eigen::Index policy_pool = N + (cfg.absorbing ? b.goal_paths : 0);
    Mat ein(s.disc.input_rows(), cfg.disc_batch), pin(s.disc.input_rows(), cfg.disc_batch);
    nn::DiscStats ds;
    // `disc_updates` passes over this iteration's policy samples, in minibatches of
    // disc_batch policy + disc_batch expert samples.
    const long disc_steps = static_cast<long>(cfg.disc_updates) * ((N + cfg.disc_batch - 1) / cfg.disc_batch);
    for (long u = 0; u < disc_steps; ++u) {
      for (int j = 0; j < cfg.disc_batch; ++j) {
        const auto e = static_cast<Eigen::Index>(rng.engine()() % static_cast<std::uint64_t>(expert_pool));
        if (e < buffer.size()) put_disc_column(spec, cfg.absorbing, demo_obs.col(e).data(), buffer.actions().col(e).data(), ein, j);
        else put_absorbing_column(ein, j, sd);
        const auto p = static_cast<Eigen::Index>(rng.engine()() % static_cast<std::uint64_t>(policy_pool));
        if (p < N) put_disc_column(spec, cfg.absorbing, b.obs.col(p).data(), b.env_act.col(p).data(), pin, j);
        else put_absorbing_column(pin, j, sd);
      }
      s.disc.zero_grad();
      ds = s.disc.loss(ein, pin, cfg.gp_lambda, rng);
      if (cfg.max_grad_norm > 0) nn::clip_grad_norm<float>(s.disc.grads(), 10.0 * cfg.max_grad_norm);
      s.disc_adam.step(s.disc.params(), s.disc.grads());
    }

    // 3. Rewards from D, minus the social penalties; DAC's absorbing value at the goal.
    Mat all(s.disc.input_rows(), N);
    for (Eigen::Index k = 0; k < N; ++k) put_disc_column(spec, cfg.absorbing, b.obs.col(k).data(), b.env_act.col(k).data(), all, k);
    const Mat logits = s.disc.logits(all);
    b.rewards.resize(N);
    for (Eigen::Index k = 0; k < N; ++k) b.rewards(k) = reward_of(cfg.reward, logits(0, k)) - b.penalty(k);
    float absorbing_value = 0.0f;
    if (cfg.absorbing) {
      Mat abs_in(s.disc.input_rows(), 1);
      put_absorbing_column(abs_in, 0, sd);
      absorbing_value = reward_of(cfg.reward, s.disc.logits(abs_in)(0, 0)) / static_cast<float>(1.0 - cfg.gamma);
    }
    // 4. GAE (Schulman et al. 2016) with honest episode ends: timeouts bootstrap V(s_T),
    //    goals enter the absorbing state, terminal collisions end with value 0.
    auto& net = s.policy.net();
    net.forward(b.finals);
    b.final_values = net.value();
    b.adv.resize(N);
    b.ret.resize(N);
    const float g = static_cast<float>(cfg.gamma), lam = static_cast<float>(cfg.gae_lambda);
    for (Eigen::Index pi = 0; pi < P; ++pi) {
      const PathSpan& sp = b.paths[static_cast<size_t>(pi)];
      float next = sp.end == EndKind::Timeout ? b.final_values(0, pi)
                   : sp.end == EndKind::Goal  ? absorbing_value
                                              : 0.0f;
      float gae = 0.0f;
      for (Eigen::Index t = sp.length - 1; t >= 0; --t) {
        const Eigen::Index k = sp.begin + t;
        const float delta = b.rewards(k) + g * next - b.values(k);
        gae = delta + g * lam * gae;
        b.adv(k) = gae;
        b.ret(k) = gae + b.values(k);
        next = b.values(k);
      }
    }

    // 5. Policy update: PPO-clip (Eq. 4.2) or TRPO.
    double policy_loss = 0, value_loss = 0, kl = 0;
    if (cfg.uses_trpo()) {
      const TrpoStats ts = trpo_step(s, b, b.adv);
      policy_loss = ts.surrogate_after;
      kl = ts.kl;
      value_loss = fit_value(s, b, rng);
    } else {
      nn::PpoConfig pc;
      pc.clip = cfg.clip;
      pc.value_coef = cfg.value_coef;
      pc.entropy_coef = cfg.entropy_coef;
      const size_t mb = static_cast<size_t>(std::max(1, cfg.minibatch));
      Mat o, a, m;
      Row lp, adv, ret, vold;
      Eigen::VectorXf bc_grad;
      std::vector<Eigen::Index> bc_idx(mb);
      int batches = 0;
      for (int e = 0; e < cfg.epochs; ++e) {
        const auto idx = permutation(N, rng);
        for (size_t from = 0; from < idx.size(); from += mb) {
          const size_t count = std::min(mb, idx.size() - from);
          gather(b.obs, idx, from, count, o);
          gather(b.act, idx, from, count, a);
          gather(b.logp, idx, from, count, lp);
          gather(b.adv, idx, from, count, adv);
          gather(b.ret, idx, from, count, ret);
          gather(b.values, idx, from, count, vold);
          normalise_advantages(adv);
          net.zero_grad();
          const nn::PpoStats st = net.ppo_loss(o, a, lp, adv, ret, vold, pc);
          if (cfg.mirror_coef > 0) {
            gather(b.mirrored, idx, from, count, m);
            net.mirror_loss(o, m, static_cast<float>(cfg.mirror_coef));
          }
          if (cfg.bc_coef > 0) {
            // BC on as many demo samples: grads += coef * dNLL/dθ, log-std part excluded.
            bc_grad = net.grads();
            net.zero_grad();
            for (size_t j = 0; j < count; ++j)
              bc_idx[j] = static_cast<Eigen::Index>(rng.engine()() % static_cast<std::uint64_t>(demo_obs.cols()));
            gather(demo_obs, bc_idx, 0, count, o);
            gather(buffer.actions(), bc_idx, 0, count, a);
            net.bc_loss(o, a);
            net.grad_log_std().setZero();
            net.grads() = bc_grad + static_cast<float>(cfg.bc_coef) * net.grads();
          }
          if (cfg.max_grad_norm > 0) nn::clip_grad_norm<float>(net.grads(), cfg.max_grad_norm);
          s.adam.step(net.params(), net.grads());
          policy_loss += st.policy_loss;
          value_loss += st.value_loss;
          kl += st.approx_kl;
          ++batches;
        }
      }
      if (batches) policy_loss /= batches, value_loss /= batches, kl /= batches;
    }

    // 6. The shared normaliser learns from agent and expert data alike.
    s.policy.norm().update<float>(b.raw);
    {
      Mat expert_sample(dim, std::min<Eigen::Index>(N, buffer.size()));
      for (Eigen::Index j = 0; j < expert_sample.cols(); ++j)
        expert_sample.col(j) = buffer.observations().col(static_cast<Eigen::Index>(rng.engine()() % static_cast<std::uint64_t>(buffer.size())));
      s.policy.norm().update<float>(expert_sample);
    }

    s.env_steps += N;
    ++s.iteration;
    const double it_secs = std::chrono::duration<double>(Clock::now() - it_start).count();
    const double total_wall = wall();
    LogRow row{s.iteration, s.env_steps, total_wall, N / std::max(it_secs, 1e-9), ds.loss, ds.expert_accuracy,
               ds.policy_accuracy, static_cast<double>(b.rewards.mean()),
               static_cast<double>(b.reached) / static_cast<double>(P), static_cast<double>(b.collided) / static_cast<double>(P),
               policy_loss, value_loss, kl, static_cast<double>(net.log_std().mean())};
    log.push_back(row);
    summary.last_success_rate = row.success;
    if (req.progress) {
      const double rate = (s.env_steps) / std::max(total_wall, 1e-9);
      const double eta = (cfg.total_steps - s.env_steps) / std::max(rate, 1e-9);
      std::fprintf(stderr, "%siter %d | steps %ld/%ld | %.0f steps/s | D acc expert %.2f policy %.2f | reward %.3f | success %.2f | collisions %.2f | ETA %s%s",
                   tty ? "\r\033[K" : "", s.iteration, s.env_steps, cfg.total_steps, row.steps_per_s, row.disc_expert_acc,
                   row.disc_policy_acc, row.mean_reward, row.success, row.collision, duration(eta).c_str(), tty ? "" : "\n");
      std::fflush(stderr);
    }
    if (s.iteration % cfg.checkpoint_every == 0) {
      s.wall_seconds = total_wall;
      save_state(req.out_dir, s);
      write_file_atomic(req.out_dir + "/train_log.csv", log_csv(log));
    }
  }
  if (req.progress && tty && gail) std::fprintf(stderr, "\n");
  summary.interrupted = interrupt_flag().load();
  s.wall_seconds = wall();
  save_state(req.out_dir, s);
  write_file_atomic(req.out_dir + "/train_log.csv", log_csv(log));
  summary.iterations = s.iteration;
  summary.env_steps = s.env_steps;
  summary.wall_seconds = s.wall_seconds;
  return summary;
}

}  // namespace cg::learn
