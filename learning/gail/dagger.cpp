#include "learning/gail/dagger.h"

#include "learning/evaluate.h"
#include "learning/gail/policy_update.h"
#include "learning/observation.h"
#include "sim/episode.h"
#include "sim/util/errors.h"
#include "sim/util/ranks.h"

#include <algorithm>
#include <cmath>
#include <utility>

namespace cg::learn {
namespace {

using Mat = Eigen::MatrixXf;

/// Mean over columns of |mean action - label|^2 (0 for no columns); `obs` normalised.
double mean_squared_error(NavPolicy& policy, const Eigen::Ref<const Mat>& obs, const Eigen::Ref<const Mat>& labels) {
  if (labels.cols() == 0) return 0.0;
  const Mat mean = policy.net().mean(obs);
  return static_cast<double>((mean - labels).colwise().squaredNorm().mean());
}

}  // namespace

void LabelledSet::append(Mat block, Mat mirrors, const Mat& labels) {
  const Eigen::Index from = size(), n = block.cols();
  // An empty block (a round without decisions) adds nothing: its mirrors would be empty too and
  // not kept, and `mirror` would no longer match `obs` block for block.
  if (n == 0) return;
  starts.push_back(from);
  obs.push_back(std::move(block));
  if (mirrors.size() > 0) mirror.push_back(std::move(mirrors));
  act.conservativeResize(2, from + n);
  act.middleCols(from, n) = labels;
}

void LabelledSet::gather(const std::vector<Eigen::Index>& idx, size_t from, size_t count, Mat& o, Mat& a,
                         Mat& m) const {
  const auto n = static_cast<Eigen::Index>(count);
  o.resize(obs.front().rows(), n);
  a.resize(2, n);
  if (!mirror.empty()) m.resize(o.rows(), n);
  for (Eigen::Index k = 0; k < n; ++k) {
    const Eigen::Index j = idx[from + static_cast<size_t>(k)];
    const auto b = static_cast<size_t>(std::upper_bound(starts.begin(), starts.end(), j) - starts.begin() - 1);
    o.col(k) = obs[b].col(j - starts[b]);
    a.col(k) = act.col(j);
    if (!mirror.empty()) m.col(k) = mirror[b].col(j - starts[b]);
  }
}

LabelledSet demo_set(const NavPolicy& policy, const TrainConfig& cfg, const Mat& raw, const Mat& actions) {
  LabelledSet set;
  Mat obs, mirror;
  policy.normalize(raw, obs);
  if (cfg.mirror_coef > 0) normalised_mirror(policy, raw, mirror);
  set.append(std::move(obs), std::move(mirror), actions);
  set.demos = set.size();
  return set;
}

Eigen::Index aggregate(const NavPolicy& policy, const TrainConfig& cfg, const LabelledStates& added, bool mirrored,
                       LabelledSet& set) {
  const Eigen::Index n = added.labels.cols(), copies = mirrored ? 2 : 1;
  const Eigen::Index dim = added.raw.rows();
  Mat raw(dim, copies * n), labels(2, copies * n);
  raw.leftCols(n) = added.raw;
  labels.leftCols(n) = added.labels;
  if (mirrored) {
    for (Eigen::Index k = 0; k < n; ++k) {
      auto col = raw.col(n + k);
      col = added.raw.col(k);
      mirror_observation(policy.spec(), std::span<float>(col.data(), static_cast<size_t>(dim)));
      labels(0, n + k) = added.labels(0, k);
      labels(1, n + k) = -added.labels(1, k);
    }
  }
  Mat obs, mirror;
  policy.normalize(raw, obs);
  if (cfg.mirror_coef > 0) normalised_mirror(policy, raw, mirror);
  set.append(std::move(obs), std::move(mirror), labels);
  return copies * n;
}

bool better(const ValidationScore& a, const ValidationScore& b) {
  if (a.touched != b.touched) return a.touched < b.touched;
  return a.ade < b.ade;
}

void apply_noise_scale(NavPolicy& policy, const TrainConfig& cfg) {
  if (cfg.dagger_noise_scale != 1.0)
    policy.net().log_std().array() += static_cast<float>(std::log(cfg.dagger_noise_scale));
}

void check_held_out(const TrainConfig& cfg, const TrajectorySet& demos, const std::string& demos_path) {
  if (cfg.dagger_validation <= 0) return;
  const int first = cfg.dagger_validation_seed, last = first + cfg.dagger_validation - 1;
  for (const int id : demos.episodes())
    if (id >= first && id <= last)
      throw InputError({demos_path, 0, 0}, "episode " + std::to_string(id) +
                                               " of the demonstrations is one of the DAgger validation episodes (scene "
                                               "seeds " +
                                               std::to_string(first) + ".." + std::to_string(last) +
                                               "); set [bc] dagger_validation_seed to seeds the demonstrations do not "
                                               "use, or [bc] dagger_validation = 0");
}

TrajectorySet validation_episodes(const Scene& scene, const TrainConfig& cfg) {
  const int first = cfg.dagger_validation_seed;
  const ranks::Alone here;  // every rank its own copy, as the episodes depend on the seeds alone
  return merge_trajectories(
      run_episodes(scene, static_cast<std::uint64_t>(first), cfg.dagger_validation, EpisodeOptions{}, cfg.threads));
}

ValidationScore validate_round(const Scene& scene, const TrajectorySet& validation, const NavPolicy& policy,
                               const TrainConfig& cfg) {
  NavPolicy model = policy;
  apply_noise_scale(model, cfg);
  PolicyEvalOptions options;
  options.joint = true;
  options.rollouts = cfg.dagger_samples;
  options.seed = 0;
  options.threads = cfg.threads;
  const ranks::Alone here;  // the same score on every rank, nothing exchanged
  const PolicyEval eval = evaluate_policy(scene, validation, "the DAgger validation episodes", model, options);
  ValidationScore score;
  score.walks = eval.report.summary.trajectories;
  score.ade = eval.report.summary.ade.mean;
  for (const TaskResult& r : eval.results)
    for (const LearnedPath& p : r.paths) score.touched += p.collided ? 1 : 0;
  return score;
}

DaggerRoundStats dagger_round(const Scene& scene, const TrajectorySet& demos, std::span<const RolloutTask> tasks,
                              const TrainConfig& cfg, NavPolicy& policy, nn::Adam<float>& adam, LabelledSet& set,
                              int round, nn::Rng& rng) {
  DaggerRoundStats st;
  st.round = round;
  // 1-2. The current policy's own states, each labelled by the teacher.
  const LabelledStates added = collect_labelled_states(scene, demos, tasks, cfg, policy, round, cfg.threads);
  st.decisions = added.labels.cols();
  st.walks = added.walks, st.collided = added.collided, st.reached = added.reached;
  Mat obs;
  policy.normalize(added.raw, obs);
  st.label_mse = mean_squared_error(policy, obs, added.labels);
  // 3. The aggregate D <- D u {(s, pi*(s))}.
  aggregate(policy, cfg, added, cfg.mirror_demos, set);
  st.aggregate = set.size();
  // 4. Refit on the whole aggregate.
  const auto gather = [&](const std::vector<Eigen::Index>& idx, size_t from, size_t count, Mat& o, Mat& a, Mat& m) {
    set.gather(idx, from, count, o, a, m);
  };
  for (int e = 0; e < cfg.dagger_epochs; ++e) st.nll = bc_epoch(policy, adam, cfg, set.size(), gather, rng);
  st.fit_mse_demos = mean_squared_error(policy, set.obs.front(), set.act.leftCols(set.demos));
  // Over the rounds' blocks: the sum of each block's squared errors over their count.
  double sum = 0;
  for (size_t b = 1; b < set.obs.size(); ++b)
    sum += mean_squared_error(policy, set.obs[b], set.act.middleCols(set.starts[b], set.obs[b].cols())) *
           static_cast<double>(set.obs[b].cols());
  const Eigen::Index t = set.size() - set.demos;
  st.fit_mse_labels = t > 0 ? sum / static_cast<double>(t) : 0.0;
  return st;
}

}  // namespace cg::learn
