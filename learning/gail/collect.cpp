#include "learning/gail/collect.h"

#include <cstdint>
#include <stdexcept>
#include <vector>

namespace cg::learn {
namespace {

using Mat = Eigen::MatrixXf;
using Row = Eigen::RowVectorXf;

/// The rollouts of training: stochastic samples with log-probabilities, values and the
/// configured social penalties.
RolloutOptions training_rollouts(const TrainConfig& cfg) {
  RolloutOptions ro;
  ro.mode = RolloutOptions::Mode::Sample;
  ro.record_training = true;
  ro.collision_terminal = cfg.collision_terminal;
  ro.comfort_coef = cfg.comfort_coef;
  if (cfg.comfort_distance >= 0) ro.comfort_override = cfg.comfort_distance;
  ro.collision_penalty = cfg.collision_penalty;
  ro.ttc_coef = cfg.ttc_coef;
  ro.ttc_horizon = cfg.ttc_horizon;
  ro.collision_continues = cfg.collision_continues;
  ro.same_direction_coef = cfg.same_direction_coef;
  ro.expert_labels = cfg.dagger_coef > 0;
  ro.expert_margin = cfg.dagger_margin;
  return ro;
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

/// One pass of rollouts: the demo tasks plus `scene_episodes` scene episodes drawn from
/// `seed` (add_scene_episodes), run with `ro` on `threads` threads; results by task.
std::vector<TaskResult> run_pass(const Scene& scene, const TrajectorySet& demos, std::span<const RolloutTask> demo_tasks,
                                 int scene_episodes, const NavPolicy& policy, const RolloutOptions& ro,
                                 std::uint64_t seed, int threads) {
  std::vector<RolloutTask> tasks(demo_tasks.begin(), demo_tasks.end());
  add_scene_episodes(scene, scene_episodes, seed, tasks);
  return run_tasks(scene, demos, tasks, policy, ro, seed, threads);
}

void append_results(const std::vector<TaskResult>& results, int dim, std::vector<float>& raw, std::vector<float>& act,
                    std::vector<float>& applied, std::vector<float>& logp, std::vector<float>& values,
                    std::vector<float>& penalty, std::vector<float>& expert, std::vector<float>& finals, Batch& b) {
  for (const TaskResult& r : results) {
    for (const LearnedPath& p : r.paths) {
      if (p.steps == 0) continue;
      const size_t first_span = b.paths.size();
      append_path_spans(static_cast<Eigen::Index>(logp.size()), p.steps, p.cuts, p.end, b.paths);
      raw.insert(raw.end(), p.obs.begin(), p.obs.end());
      act.insert(act.end(), p.actions.begin(), p.actions.end());
      applied.insert(applied.end(), p.applied.begin(), p.applied.end());
      logp.insert(logp.end(), p.logp.begin(), p.logp.end());
      values.insert(values.end(), p.values.begin(), p.values.end());
      penalty.insert(penalty.end(), p.penalty.begin(), p.penalty.end());
      expert.insert(expert.end(), p.expert_actions.begin(), p.expert_actions.end());
      // One final observation per span: the walk's own for its last span, zeros for the
      // spans before it (they end at a cut, where GAE reads no value).
      for (size_t k = first_span; k < b.paths.size(); ++k) {
        if (k + 1 == b.paths.size() && p.final_obs.size() == static_cast<size_t>(dim))
          finals.insert(finals.end(), p.final_obs.begin(), p.final_obs.end());
        else finals.insert(finals.end(), static_cast<size_t>(dim), 0.0f);
      }
      ++b.walks;
      b.reached += p.reached ? 1 : 0;
      b.collided += p.collided ? 1 : 0;
      b.goal_paths += p.end == EndKind::Goal ? 1 : 0;
    }
  }
}

}  // namespace

void normalised_mirror(const NavPolicy& policy, const Mat& raw, Mat& out) {
  Mat m = raw;
  for (Eigen::Index k = 0; k < m.cols(); ++k)
    mirror_observation(policy.spec(), std::span<float>(m.col(k).data(), static_cast<size_t>(m.rows())));
  policy.normalize(m, out);
}

LabelledStates collect_labelled_states(const Scene& scene, const TrajectorySet& demos,
                                       std::span<const RolloutTask> demo_tasks, const TrainConfig& cfg,
                                       const NavPolicy& policy, int round, int threads) {
  RolloutOptions ro;
  ro.mode = cfg.dagger_samples > 0 ? RolloutOptions::Mode::AverageSamples : RolloutOptions::Mode::Mean;
  ro.samples = cfg.dagger_samples;
  ro.record_training = true;
  ro.expert_labels = true;
  ro.expert_margin = cfg.dagger_margin;
  const std::uint64_t seed = task_seed(cfg.seed ^ 0xDA66E5ull, static_cast<std::uint64_t>(round));
  const auto results = run_pass(scene, demos, demo_tasks, cfg.scene_episodes, policy, ro, seed, threads);
  const int dim = cfg.obs_spec().dim();
  std::vector<float> raw, labels;
  LabelledStates out;
  for (const TaskResult& r : results)
    for (const LearnedPath& p : r.paths) {
      raw.insert(raw.end(), p.obs.begin(), p.obs.end());
      labels.insert(labels.end(), p.expert_actions.begin(), p.expert_actions.end());
      ++out.walks;
      out.collided += p.collided ? 1 : 0;
      out.reached += p.reached ? 1 : 0;
    }
  const auto N = static_cast<Eigen::Index>(labels.size() / 2);
  out.raw = Eigen::Map<Mat>(raw.data(), dim, N);
  out.labels = Eigen::Map<Mat>(labels.data(), 2, N);
  return out;
}

Batch collect_rollouts(const Scene& scene, const TrajectorySet& demos, std::span<const RolloutTask> demo_tasks,
                       const TrainConfig& cfg, const NavPolicy& policy, int iteration, int threads) {
  const int dim = cfg.obs_spec().dim();
  const RolloutOptions ro = training_rollouts(cfg);
  Batch b;
  std::vector<float> raw, act, applied, logp, values, penalty, expert, finals;
  for (int pass = 0; static_cast<long>(logp.size()) < cfg.steps_per_iter; ++pass) {
    const std::uint64_t seed = task_seed(cfg.seed, static_cast<std::uint64_t>(iteration) * 1000 + pass);
    const auto results = run_pass(scene, demos, demo_tasks, cfg.scene_episodes, policy, ro, seed, threads);
    const size_t before = logp.size();
    append_results(results, dim, raw, act, applied, logp, values, penalty, expert, finals, b);
    if (logp.size() == before) break;  // nothing to learn from (every task ends at once)
  }
  const auto N = static_cast<Eigen::Index>(logp.size());
  if (N == 0) throw std::runtime_error("rollouts produced no samples");
  b.raw = Eigen::Map<Mat>(raw.data(), dim, N);
  b.act = Eigen::Map<Mat>(act.data(), 2, N);
  b.logp = Eigen::Map<Row>(logp.data(), N);
  b.values = Eigen::Map<Row>(values.data(), N);
  b.penalty = Eigen::Map<Row>(penalty.data(), N);
  if (ro.expert_labels) b.expert_act = Eigen::Map<Mat>(expert.data(), 2, N);
  const auto P = static_cast<Eigen::Index>(b.paths.size());
  const Mat finals_raw = Eigen::Map<Mat>(finals.data(), dim, P);
  policy.normalize(b.raw, b.obs);
  policy.normalize(finals_raw, b.finals);
  if (cfg.mirror_coef > 0) normalised_mirror(policy, b.raw, b.mirrored);
  b.env_act = Eigen::Map<Mat>(applied.data(), 2, N);
  return b;
}

}  // namespace cg::learn
