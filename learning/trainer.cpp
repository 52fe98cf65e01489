// Algorithm 1 (learning/trainer.h) in three parts, I/O at the edges: load_setup reads every
// input before anything runs; the iteration is its named steps (learning/gail/: collect,
// discriminator, rewards, GAE, policy update, value fit), then the normaliser, the log line
// and the checkpoint, the only files written.
#include "learning/trainer.h"

#include <unistd.h>

#include <algorithm>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <optional>
#include <random>
#include <span>
#include <sstream>
#include <type_traits>
#include <utility>

#include "learning/demo_buffer.h"
#include "learning/gail/batch.h"
#include "learning/gail/collect.h"
#include "learning/gail/dagger.h"
#include "learning/gail/discriminator.h"
#include "learning/gail/gae.h"
#include "learning/gail/policy_update.h"
#include "learning/nn/checkpoint.h"
#include "learning/nn/models.h"
#include "learning/nn/optim.h"
#include "learning/policy.h"
#include "learning/rollout.h"
#include "sim/eval/goal_protocol.h"
#include "sim/scene.h"
#include "sim/trajectory.h"
#include "sim/util/atomic_file.h"
#include "sim/util/ranks.h"
#include "sim/util/csv.h"
#include "sim/util/errors.h"

namespace cg::learn {

std::atomic<bool>& interrupt_flag() {
  static std::atomic<bool> flag{false};
  return flag;
}

namespace {

using Clock = std::chrono::steady_clock;
using Mat = Eigen::MatrixXf;

// ------------------------------------------------------------------ logging
struct LogRow {
  int iteration;
  long env_steps;
  double wall, steps_per_s, disc_loss, disc_expert_acc, disc_policy_acc, mean_reward, success, collision, policy_loss,
      value_loss, kl, log_std;
};

std::string log_csv(const std::vector<LogRow>& rows) {
  std::ostringstream o;
  o << "iteration,env_steps,wall_s,steps_per_s,disc_loss,disc_expert_acc,disc_policy_acc,mean_reward,"
       "success_rate,collision_rate,policy_loss,value_loss,kl,log_std\n";
  o.precision(6);
  for (const LogRow& r : rows)
    o << r.iteration << ',' << r.env_steps << ',' << r.wall << ',' << r.steps_per_s << ',' << r.disc_loss << ','
      << r.disc_expert_acc << ',' << r.disc_policy_acc << ',' << r.mean_reward << ',' << r.success << ',' << r.collision
      << ',' << r.policy_loss << ',' << r.value_loss << ',' << r.kl << ',' << r.log_std << '\n';
  return o.str();
}

/// The rows of a train_log.csv that log_csv wrote (none when there is no such file). A row
/// whose 14 leading fields are not all finite numbers is left out.
std::vector<LogRow> read_log(const std::string& path) {
  std::vector<LogRow> rows;
  if (!std::filesystem::exists(path)) return rows;
  const std::string text = read_file(path);
  CsvReader csv(text, path);
  if (!csv.next()) return rows;  // the header
  auto number = [](std::string_view s, auto& out) {
    const auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), out);
    if constexpr (std::is_floating_point_v<std::remove_reference_t<decltype(out)>>)
      if (!std::isfinite(out)) return false;
    return ec == std::errc() && ptr == s.data() + s.size();
  };
  while (csv.next()) {
    const std::vector<CsvField>& f = csv.fields();
    LogRow r{};
    double* reals[] = {&r.wall,        &r.steps_per_s, &r.disc_loss, &r.disc_expert_acc, &r.disc_policy_acc,
                       &r.mean_reward, &r.success,     &r.collision, &r.policy_loss,     &r.value_loss,
                       &r.kl,          &r.log_std};
    bool ok = f.size() >= 14 && number(f[0].text, r.iteration) && number(f[1].text, r.env_steps);
    for (int k = 0; ok && k < 12; ++k) ok = number(f[2 + k].text, *reals[k]);
    if (ok) rows.push_back(r);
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

// ------------------------------------------------------------------ the inputs
/// Everything a run reads, loaded before it starts.
struct TrainingSetup {
  Scene scene;
  TrajectorySet demos;
  TrainConfig config;                         ///< resolved: request (or a resumed run's config.toml), --steps, threads.
  std::optional<nn::Checkpoint> saved_state;  ///< --resume: MODEL_DIR/state.ckpt.
  std::vector<LogRow> log;                    ///< --resume: the rows of MODEL_DIR/train_log.csv so far.
};

std::string state_path(const std::string& out_dir) { return out_dir + "/state.ckpt"; }

TrainingSetup load_setup(const TrainRequest& req) {
  TrainingSetup in;
  in.scene = req.scene ? *req.scene : load_scene(req.scene_path);
  in.demos = req.demos ? *req.demos : read_trajectory_csv(req.demos_path);
  if (in.demos.trajectories.empty()) throw InputError({req.demos_path, 0, 0}, "no trajectories to learn from");
  TrainConfig& cfg = in.config;
  cfg = req.config;
  if (req.resume) {
    const std::string saved = req.out_dir + "/config.toml";
    if (!std::filesystem::exists(saved))
      throw InputError({saved, 0, 0}, "--resume: no saved configuration here; train without --resume first");
    // The saved file leaves out only keys at TrainConfig's own values (config.cpp's
    // unless_usual), so it reads back onto those, whatever default_config says today.
    const Algo algo = cfg.algo;
    cfg = TrainConfig{};
    cfg.algo = algo;
    apply_config_file(saved, cfg);
  }
  if (req.steps_override >= 0) cfg.total_steps = req.steps_override;
  cfg.threads = req.threads;
  validate(cfg, {req.resume ? req.out_dir + "/config.toml" : std::string("the training configuration")});
  if (req.resume) {
    in.saved_state = nn::load_checkpoint(state_path(req.out_dir));
    in.log = read_log(req.out_dir + "/train_log.csv");
  }
  return in;
}

/// The Sequential DemoBuffer of the demonstrations (v_pref and visibility per agent:
/// demo_agent_lookup) and, with cfg.mirror_demos, their mirror images.
SequentialDemoBuffer demo_buffer(const TrainingSetup& in, const std::string& demos_path) {
  SequentialDemoBuffer buffer(in.demos, in.config.obs_spec(), demo_agent_lookup(in.scene, in.demos));
  if (in.config.mirror_demos) buffer.add_mirrored();
  if (buffer.size() == 0) throw InputError({demos_path, 0, 0}, "the demonstrations hold no transitions");
  return buffer;
}

/// Where the rollouts of training start. Scene agents (circle crossing): one task per
/// demonstrated (episode, agent), or per episode for the joint variant, every iteration all
/// of them. Recorded people: one single-agent task per pedestrian, in its own episode
/// (pedestrian_episodes: its track from its first row, the real people around it replayed
/// while annotated, v_pref = recorded_v_pref), a long recording's thousands of pedestrians
/// taken in blocks of about steps_per_iter steps, in a fixed shuffled order.
struct RolloutPlan {
  const TrajectorySet* demos = nullptr;  ///< the episodes the tasks index
  PedestrianEpisodes people;             ///< recorded people only
  std::vector<RolloutTask> tasks;
  int block = 0;  ///< tasks per iteration; 0 = all

  std::vector<RolloutTask> for_iteration(int iteration) const {
    if (block == 0) return tasks;
    std::vector<RolloutTask> out;
    const std::size_t n = tasks.size();
    for (int j = 0; j < block; ++j)
      out.push_back(tasks[(static_cast<std::size_t>(iteration) * static_cast<std::size_t>(block) + j) % n]);
    return out;
  }
};

RolloutPlan rollout_plan(const TrainingSetup& in, bool people) {
  RolloutPlan plan;
  const TrainConfig& cfg = in.config;
  if (!people) {
    plan.demos = &in.demos;
    plan.tasks = make_tasks(in.demos, cfg.joint());
    return plan;
  }
  const int max_steps = static_cast<int>(std::ceil(in.scene.time_limit / in.scene.time_step - 1e-9));
  plan.people = pedestrian_episodes(in.demos, max_steps);
  plan.demos = &plan.people.set;
  double steps = 0;  // learner steps per pass, at most
  for (std::size_t k = 0; k < plan.people.origin.size(); ++k) {
    const AgentTrajectory& tr = in.demos.trajectories[plan.people.origin[k]];
    RolloutTask t;
    t.episode = static_cast<int>(k);
    t.learned = {0};
    t.v_pref = {recorded_v_pref(tr)};
    plan.tasks.push_back(std::move(t));
    steps += std::min<double>(max_steps, std::max<double>(1.0, static_cast<double>(tr.points.size()) - 1.0));
  }
  // A fixed shuffle (rng() % n: the same on every standard library), then blocks.
  std::mt19937_64 rng(task_seed(cfg.seed, 0x5EED));
  for (std::size_t i = plan.tasks.size(); i > 1; --i) std::swap(plan.tasks[i - 1], plan.tasks[rng() % i]);
  const double per_task = steps / std::max<std::size_t>(1, plan.tasks.size());
  plan.block = std::clamp(static_cast<int>(std::ceil(cfg.steps_per_iter / std::max(per_task, 1.0))), 1,
                          static_cast<int>(plan.tasks.size()));
  return plan;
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
      : cfg(c),
        policy(c),
        disc(disc_def(c), c.seed + 7919),
        adam(policy.net().size(), nn::AdamConfig{c.lr}),
        value_adam(policy.net().size() - policy.net().policy_size(), nn::AdamConfig{c.lr}),
        disc_adam(disc.size(), nn::AdamConfig{c.disc_lr}) {}
};

/// The checkpoint: MODEL_DIR/state.ckpt (everything --resume needs) and model.ckpt.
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
  nn::save_checkpoint(state_path(dir), ckpt);
  s.policy.save(dir + "/model.ckpt");
}

/// The log first, then the checkpoint: killed between the two, a run's log holds rows the
/// checkpoint has not reached (a resumed run drops them and runs those iterations again),
/// never a checkpoint whose rows are missing from the log.
void save_checkpoint_and_log(const std::string& dir, const State& s, const std::vector<LogRow>& log) {
  write_file_atomic(dir + "/train_log.csv", log_csv(log));
  save_state(dir, s);
}

long header_long(const nn::Checkpoint& c, const std::string& key, const std::string& path) {
  const std::string* v = c.find(key);
  try {
    if (v) return std::stol(*v);
  } catch (const std::exception&) {}
  throw InputError({path, 0, 0}, "resume state has no valid '" + key + "'");
}

/// Restores `s` from a loaded state.ckpt (`path` names it in messages); the networks'
/// layouts must match the configuration's.
void restore_state(const nn::Checkpoint& ckpt, const std::string& path, State& s) {
  nn::require_header(
      ckpt,
      [&] {
        std::vector<std::pair<std::string, std::string>> e;
        for (const auto& [k, v] : s.disc.describe()) e.emplace_back("disc." + k, v);
        for (const auto& [k, v] : s.policy.net().describe()) e.emplace_back("net." + k, v);
        return e;
      }(),
      path);
  NavPolicy::require_version(ckpt, path);
  nn::read_array<float>(ckpt, "policy.params", s.policy.net().size(), s.policy.net().params(), path);
  s.policy.norm().load(ckpt, "policy.norm", path);
  s.policy.return_norm().load(ckpt, "value.return_norm", path);
  nn::read_array<float>(ckpt, "disc.params", s.disc.size(), s.disc.params(), path);
  s.adam.load(ckpt, "adam", path);
  s.value_adam.load(ckpt, "value_adam", path);
  s.disc_adam.load(ckpt, "disc_adam", path);
  s.iteration = static_cast<int>(header_long(ckpt, "state.iteration", path));
  s.env_steps = header_long(ckpt, "state.env_steps", path);
  if (const std::string* w = ckpt.find("state.wall_seconds")) s.wall_seconds = std::atof(w->c_str());
}

// ------------------------------------------------------------------ steps outside the GAIL loop
std::string dagger_log_csv(const std::vector<DaggerRoundStats>& rows) {
  std::ostringstream o;
  o << "round,decisions,aggregate,walks,collided,reached,label_mse,nll,fit_mse_demos,fit_mse_labels,val_walks,"
       "val_touched,val_ade\n";
  o.precision(6);
  for (const DaggerRoundStats& r : rows)
    o << r.round << ',' << r.decisions << ',' << r.aggregate << ',' << r.walks << ',' << r.collided << ',' << r.reached
      << ',' << r.label_mse << ',' << r.nll << ',' << r.fit_mse_demos << ',' << r.fit_mse_labels << ','
      << r.validation.walks << ',' << r.validation.touched << ',' << r.validation.ade << '\n';
  return o.str();
}

/// cfg.dagger_rounds rounds of the DAgger warm start (learning/gail/dagger.h) on the
/// demonstrations' episodes, continuing BC's optimiser and random stream. Each round's
/// policy goes to MODEL_DIR/dagger/round_K/model.ckpt and its line to
/// MODEL_DIR/dagger_log.csv (rank 0, `writes`). With cfg.dagger_validation > 0 each round is
/// scored on the held-out episodes and s.policy ends as the best round's (DAgger's return
/// step); otherwise as the last. Returns the rounds completed (fewer than cfg.dagger_rounds
/// when interrupted).
int dagger_warm_start(State& s, const TrainingSetup& in, const SequentialDemoBuffer& buffer, nn::Adam<float>& adam,
                      nn::Rng& rng, const std::string& out_dir, bool writes, bool progress) {
  const TrainConfig& cfg = s.cfg;
  LabelledSet set = demo_set(s.policy, cfg, buffer.observations(), buffer.actions());
  const std::vector<RolloutTask> tasks = make_tasks(in.demos, /*joint=*/true);
  const TrajectorySet validation = cfg.dagger_validation > 0 ? validation_episodes(in.scene, cfg) : TrajectorySet{};
  std::vector<DaggerRoundStats> rows;
  int best = 0;  // the round s.policy ends as (0: the last)
  Eigen::VectorXf best_params;
  for (int round = 1; round <= cfg.dagger_rounds && !interrupt_flag().load(); ++round) {
    rows.push_back(dagger_round(in.scene, in.demos, tasks, cfg, s.policy, adam, set, round, rng));
    DaggerRoundStats& r = rows.back();
    if (cfg.dagger_validation > 0) {
      r.validation = validate_round(in.scene, validation, s.policy, cfg);
      // The later of equal rounds: replace unless the best so far is strictly better.
      if (best == 0 || !better(rows[static_cast<size_t>(best - 1)].validation, r.validation)) {
        best = round;
        best_params = std::as_const(s.policy).net().params();
      }
    }
    if (progress)
      std::fprintf(stderr,
                   "dagger round %d: %ld decisions (%d of %d walks touched), label MSE %.4f; aggregate %ld, NLL "
                   "%.4f, MSE demos %.4f labels %.4f%s\n",
                   round, static_cast<long>(r.decisions), r.collided, r.walks, r.label_mse,
                   static_cast<long>(r.aggregate), r.nll, r.fit_mse_demos, r.fit_mse_labels,
                   cfg.dagger_validation > 0
                       ? ("; validation " + std::to_string(r.validation.touched) + " of " +
                          std::to_string(r.validation.walks) + " touched, ADE " + std::to_string(r.validation.ade))
                             .c_str()
                       : "");
    if (!writes) continue;
    const std::string dir = out_dir + "/dagger/round_" + std::to_string(round);
    std::filesystem::create_directories(dir);
    s.policy.save(dir + "/model.ckpt");
    write_file_atomic(out_dir + "/dagger_log.csv", dagger_log_csv(rows));
  }
  if (best > 0 && static_cast<size_t>(best) < rows.size()) {
    s.policy.net().params() = best_params;
    if (progress) std::fprintf(stderr, "dagger: the model is round %d (best on validation)\n", best);
  }
  return static_cast<int>(rows.size());
}

/// The normaliser's first statistics, then (cfg.bc_epochs > 0) behaviour cloning: the whole
/// of `bc`, a warm start for the GAIL variants, which then explore from the cloned mean with
/// the configured action noise; then (cfg.dagger_rounds > 0) the DAgger rounds. false: an
/// interrupt cut the DAgger rounds short (the policy is not the warm start's).
bool warm_start(State& s, const TrainingSetup& in, const SequentialDemoBuffer& buffer, const std::string& out_dir,
                bool writes, bool progress) {
  const TrainConfig& cfg = s.cfg;
  s.policy.norm().update<float>(buffer.observations());
  if (cfg.bc_epochs <= 0 && cfg.dagger_rounds <= 0) return true;
  Mat demo_obs, demo_mirror;
  s.policy.normalize(buffer.observations(), demo_obs);
  if (cfg.mirror_coef > 0) normalised_mirror(s.policy, buffer.observations(), demo_mirror);
  nn::Adam<float> bc_adam(s.policy.net().size(), nn::AdamConfig{cfg.bc_lr});
  nn::Rng rng(task_seed(cfg.seed, 0xBC));
  double loss = 0;
  for (int e = 0; e < cfg.bc_epochs; ++e)
    loss = bc_epoch(s.policy, bc_adam, cfg, demo_obs, buffer.actions(), demo_mirror, rng);
  if (progress && cfg.bc_epochs > 0)
    std::fprintf(stderr, "bc: %d epochs over %d samples, final NLL %.4f\n", cfg.bc_epochs, buffer.size(), loss);
  if (cfg.dagger_rounds > 0 &&
      dagger_warm_start(s, in, buffer, bc_adam, rng, out_dir, writes, progress) < cfg.dagger_rounds)
    return false;
  // GAIL explores from the cloned mean with the configured noise; without GAIL steps the
  // model keeps the log-std its warm start fitted, as bc's does, scaled after DAgger rounds
  // by dagger_noise_scale (config.h: a deterministic teacher's student).
  if (cfg.algo != Algo::Bc && cfg.total_steps > 0)
    s.policy.net().log_std().setConstant(static_cast<float>(cfg.init_log_std));
  else if (cfg.dagger_rounds > 0) apply_noise_scale(s.policy, cfg);
  return true;
}

/// lr * (1 - env_steps / total_steps), from the counters alone, so a resumed run anneals
/// identically.
void anneal_learning_rate(State& s) {
  const double left = 1.0 - static_cast<double>(s.env_steps) / static_cast<double>(s.cfg.total_steps);
  s.adam.config().lr = s.value_adam.config().lr = s.cfg.lr * std::max(0.0, left);
}

/// The shared normaliser learns from agent and expert data alike: the batch's observations,
/// then as many (at most the buffer's size) demo observations drawn from `rng`.
void update_normaliser(NavPolicy& policy, const Mat& batch_raw, const SequentialDemoBuffer& buffer, nn::Rng& rng) {
  policy.norm().update<float>(batch_raw);
  Mat expert_sample(batch_raw.rows(), std::min<Eigen::Index>(batch_raw.cols(), buffer.size()));
  for (Eigen::Index j = 0; j < expert_sample.cols(); ++j)
    expert_sample.col(j) = buffer.observations().col(
        static_cast<Eigen::Index>(rng.engine()() % static_cast<std::uint64_t>(buffer.size())));
  policy.norm().update<float>(expert_sample);
}

/// A row vector as the flat array the GAE step reads and writes.
std::span<float> span_of(Eigen::RowVectorXf& v) { return {v.data(), static_cast<size_t>(v.size())}; }

/// Step 4: V of every path's final observation, then GAE (timeouts bootstrap V(s_T), goals
/// enter the absorbing state, collisions end at 0). b.values, b.ret in return units.
void estimate_advantages(NavPolicy& policy, const TrainConfig& cfg, float absorbing_value, Batch& b) {
  auto& net = policy.net();
  net.forward(b.finals);
  Mat v = net.value();
  policy.to_return_units(v);
  b.final_values = v.row(0);
  b.adv.resize(b.size());
  b.ret.resize(b.size());
  compute_returns_and_advantage(b.paths, span_of(b.rewards), span_of(b.values), span_of(b.final_values),
                                absorbing_value, static_cast<float>(cfg.gamma), static_cast<float>(cfg.gae_lambda),
                                span_of(b.adv), span_of(b.ret));
}

/// b.values and b.ret (return units) -> the value head's units, what the losses read.
void to_value_units(const NavPolicy& policy, Batch& b) {
  policy.to_value_units(b.values);
  policy.to_value_units(b.ret);
}

/// Before the first policy update: the critic, cold after BC, is fitted to the first
/// batch's returns (cfg.value_warmup_epochs passes), and the advantages are re-estimated
/// with it, so PPO's first steps follow the discriminator's reward, not a random baseline.
void warm_up_value(State& s, float absorbing_value, Batch& b, nn::Rng& rng) {
  Batch targets = b;
  to_value_units(s.policy, targets);
  fit_value(s.policy, s.value_adam, s.cfg, targets, s.cfg.value_warmup_epochs, rng);
  auto& net = s.policy.net();
  net.forward(b.obs);
  Mat v = net.value();
  s.policy.to_return_units(v);
  b.values = v.row(0);
  estimate_advantages(s.policy, s.cfg, absorbing_value, b);
}

bool all_finite(const Eigen::Ref<const Eigen::MatrixXf>& m) { return m.allFinite(); }

/// Throws TrainingDiverged naming the first non-finite quantity of iteration `iteration`
/// (1-based), checked in the order the iteration computes them.
void check_finite(const State& s, const Batch& b, const nn::DiscStats& ds, const UpdateStats& up, int iteration,
                  const std::string& out_dir) {
  const std::pair<const char*, bool> checks[] = {
      {"discriminator loss", std::isfinite(ds.loss)},
      {"discriminator parameters", all_finite(s.disc.params())},
      {"rewards", all_finite(b.rewards)},
      {"advantages", all_finite(b.adv)},
      {"value targets", all_finite(b.ret)},
      {"policy loss", std::isfinite(up.policy_loss)},
      {"value loss", std::isfinite(up.value_loss)},
      {"policy parameters", all_finite(s.policy.net().params())},
  };
  for (const auto& [quantity, ok] : checks) {
    if (ok) continue;
    const int saved = (iteration - 1) / s.cfg.checkpoint_every * s.cfg.checkpoint_every;
    throw TrainingDiverged(iteration, quantity,
                           "training diverged at iteration " + std::to_string(iteration) + ": the " + quantity +
                               " are not finite (NaN or infinity); " +
                               (saved > 0 ? out_dir + "/ keeps the checkpoint of iteration " + std::to_string(saved)
                                          : std::string("no checkpoint was written")) +
                               ". Lower [ppo] lr or [disc] lr, or raise [disc] gp_lambda");
  }
}

}  // namespace

TrainSummary train(const TrainRequest& req) {
  const TrainingSetup in = load_setup(req);
  const TrainConfig& cfg = in.config;
  State s(cfg);
  if (in.saved_state) restore_state(*in.saved_state, state_path(req.out_dir), s);
  const bool people = recorded_people(in.scene, in.demos);
  if (people && cfg.dagger_rounds > 0)
    throw InputError({req.demos_path, 0, 0},
                     "[bc] dagger_rounds > 0 needs scene agents to label (a joint rollout of the scene's episodes); "
                     "these demonstrations are recorded people, each learned alone among replayed others");
  if (cfg.dagger_rounds > 0) check_held_out(cfg, in.demos, req.demos_path);
  const SequentialDemoBuffer buffer = demo_buffer(in, req.demos_path);
  // A run killed after writing its log but before its checkpoint logged iterations the
  // checkpoint does not hold: they are run again, so their rows go.
  std::vector<LogRow> log;
  for (const LogRow& r : in.log)
    if (r.iteration <= s.iteration) log.push_back(r);

  // Under MPI every rank runs this loop on the same data (run_tasks shares the rollouts
  // out and gathers them back); rank 0 alone writes.
  const bool writes = ranks::is_root();
  std::error_code ec;
  if (writes) std::filesystem::create_directories(req.out_dir, ec);
  if (ec) throw std::runtime_error(req.out_dir + ": cannot create directory: " + ec.message());
  if (writes) {
    remove_stale_temporaries(req.out_dir, /*recursive=*/false);  // left by a run killed mid-write
    write_file_atomic(req.out_dir + "/config.toml", to_toml(cfg));
  }

  const auto t0 = Clock::now();
  const double wall_before = s.wall_seconds;
  auto wall = [&] { return wall_before + std::chrono::duration<double>(Clock::now() - t0).count(); };
  const bool tty = ::isatty(STDERR_FILENO) != 0;
  if (!req.resume && !warm_start(s, in, buffer, req.out_dir, writes, req.progress)) {
    // Interrupted in the DAgger rounds: a resume starts after the warm start, so no
    // state.ckpt may claim one (an older one in the folder is removed); the next run trains
    // from the beginning.
    if (writes) std::filesystem::remove(state_path(req.out_dir));
    if (req.progress)
      std::fprintf(stderr, "interrupted in the DAgger warm start: no checkpoint; run again without --resume\n");
    TrainSummary cut;
    cut.interrupted = true;
    cut.wall_seconds = wall();
    return cut;
  }

  const RolloutPlan plan = rollout_plan(in, people);
  TrainSummary summary;
  const bool gail = cfg.algo != Algo::Bc;
  while (gail && s.env_steps < cfg.total_steps && !interrupt_flag().load()) {
    const auto it_start = Clock::now();
    if (cfg.lr_anneal) anneal_learning_rate(s);

    // 1. Rollouts from every demonstration's start (passes until steps_per_iter).
    Batch b = collect_rollouts(in.scene, *plan.demos, plan.for_iteration(s.iteration), cfg, s.policy, s.iteration,
                               req.threads);
    const Eigen::Index N = b.size();
    const auto P = static_cast<Eigen::Index>(b.walks);
    Mat demo_obs;
    s.policy.normalize(buffer.observations(), demo_obs);
    nn::Rng rng(task_seed(cfg.seed ^ 0xD15C, static_cast<std::uint64_t>(s.iteration)));

    // 2. Discriminator (Eq. 4.1): expert = 1, policy = 0, with absorbing samples.
    const nn::DiscStats ds = update_discriminator(s.disc, s.disc_adam, cfg, buffer, demo_obs, b, rng);

    // 3. Rewards from D, minus the social penalties; DAC's absorbing value at the goal.
    compute_rewards(s.disc, cfg, b);
    const float absorbing_value = absorbing_state_value(s.disc, cfg);

    // 4. GAE: timeouts bootstrap V(s_T), goals enter the absorbing state, collisions end at 0.
    //    The returns' running statistics scale the value targets; the first iteration
    //    fits the cold critic before anything uses its advantages.
    estimate_advantages(s.policy, cfg, absorbing_value, b);
    if (s.policy.normalizes_returns()) s.policy.return_norm().update<float>(b.ret);
    if (s.iteration == 0 && cfg.value_warmup_epochs > 0) warm_up_value(s, absorbing_value, b, rng);
    to_value_units(s.policy, b);

    // 5-6. Policy update and value fit: PPO-clip (Eq. 4.2) fits both in one objective (the
    //      value's gradient stops before the actor's LSTM); TRPO steps the policy in its
    //      trust region, then regresses the value head.
    UpdateStats up;
    if (cfg.uses_trpo()) {
      up = trpo_update(s.policy, cfg, b);
      up.value_loss = fit_value(s.policy, s.value_adam, cfg, b, cfg.value_epochs, rng);
    } else {
      up = ppo_update(s.policy, s.adam, cfg, b, buffer, demo_obs, rng);
    }
    if (req.after_update) req.after_update(s.iteration + 1, s.policy);
    check_finite(s, b, ds, up, s.iteration + 1, req.out_dir);

    // 7. The shared normaliser learns from agent and expert data alike.
    update_normaliser(s.policy, b.raw, buffer, rng);

    // 8. Log line, progress, checkpoint.
    s.env_steps += N;
    ++s.iteration;
    const double it_secs = std::chrono::duration<double>(Clock::now() - it_start).count();
    const double total_wall = wall();
    LogRow row{s.iteration,
               s.env_steps,
               total_wall,
               N / std::max(it_secs, 1e-9),
               ds.loss,
               ds.expert_accuracy,
               ds.policy_accuracy,
               static_cast<double>(b.rewards.mean()),
               static_cast<double>(b.reached) / static_cast<double>(P),
               static_cast<double>(b.collided) / static_cast<double>(P),
               up.policy_loss,
               up.value_loss,
               up.kl,
               static_cast<double>(s.policy.net().log_std().mean())};
    log.push_back(row);
    summary.last_success_rate = row.success;
    if (req.progress) {
      const double rate = (s.env_steps) / std::max(total_wall, 1e-9);
      const double eta = (cfg.total_steps - s.env_steps) / std::max(rate, 1e-9);
      std::fprintf(stderr,
                   "%siter %d | steps %ld/%ld | %.0f steps/s | D acc expert %.2f policy %.2f | reward %.3f | success "
                   "%.2f | collisions %.2f | ETA %s%s",
                   tty ? "\r\033[K" : "", s.iteration, s.env_steps, cfg.total_steps, row.steps_per_s,
                   row.disc_expert_acc, row.disc_policy_acc, row.mean_reward, row.success, row.collision,
                   duration(eta).c_str(), tty ? "" : "\n");
      std::fflush(stderr);
    }
    if (s.iteration % cfg.checkpoint_every == 0 && writes) {
      s.wall_seconds = total_wall;
      save_checkpoint_and_log(req.out_dir, s, log);
    }
  }
  if (req.progress && tty && gail) std::fprintf(stderr, "\n");
  summary.interrupted = interrupt_flag().load();
  s.wall_seconds = wall();
  if (writes) {
    save_checkpoint_and_log(req.out_dir, s, log);
  }
  summary.iterations = s.iteration;
  summary.env_steps = s.env_steps;
  summary.wall_seconds = s.wall_seconds;
  return summary;
}

}  // namespace cg::learn
