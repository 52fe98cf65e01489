#include "learning/gail/dagger.h"

#include "learning/gail/policy_update.h"
#include "learning/observation.h"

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

Eigen::Index aggregate(const ObsSpec& spec, const LabelledStates& added, bool mirrored, LabelledSet& set) {
  const Eigen::Index n = added.labels.cols(), copies = mirrored ? 2 : 1, from = set.size();
  const Eigen::Index dim = added.raw.rows();
  if (set.size() == 0) set.raw.resize(dim, 0);
  set.raw.conservativeResize(dim, from + copies * n);
  set.act.conservativeResize(2, from + copies * n);
  set.raw.middleCols(from, n) = added.raw;
  set.act.middleCols(from, n) = added.labels;
  if (mirrored) {
    for (Eigen::Index k = 0; k < n; ++k) {
      auto col = set.raw.col(from + n + k);
      col = added.raw.col(k);
      mirror_observation(spec, std::span<float>(col.data(), static_cast<size_t>(dim)));
      set.act(0, from + n + k) = added.labels(0, k);
      set.act(1, from + n + k) = -added.labels(1, k);
    }
  }
  return copies * n;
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
  aggregate(policy.spec(), added, cfg.mirror_demos, set);
  st.aggregate = set.size();
  // 4. Refit on the whole aggregate.
  Mat all, mirror;
  policy.normalize(set.raw, all);
  if (cfg.mirror_coef > 0) normalised_mirror(policy, set.raw, mirror);
  for (int e = 0; e < cfg.dagger_epochs; ++e) st.nll = bc_epoch(policy, adam, cfg, all, set.act, mirror, rng);
  const Eigen::Index d = set.demos, t = set.size() - set.demos;
  st.fit_mse_demos = mean_squared_error(policy, all.leftCols(d), set.act.leftCols(d));
  st.fit_mse_labels = mean_squared_error(policy, all.rightCols(t), set.act.rightCols(t));
  return st;
}

}  // namespace cg::learn
