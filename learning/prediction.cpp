// Goal-conditioned prediction with the true endpoint as the goal (see prediction.h).
#include "learning/prediction.h"

#include <algorithm>
#include <stdexcept>

#include "learning/rollout.h"
#include "sim/scene.h"
#include "sim/trajectory.h"
#include "sim/util/parallel.h"

namespace cg::learn {
namespace {

constexpr double kDt = kEthUcyFrameStep * kEthUcySecondsPerFrame;  // s between annotations

/// The window's present pedestrians as one recorded episode (agent i = present[i]), steps
/// counted from the last observed frame; each goal is its last position in the window, the
/// scored tracks' being their true endpoints.
TrajectorySet window_episode(const SganWindow& w, const PredictionOptions& o) {
  TrajectorySet set;
  for (size_t i = 0; i < w.present.size(); ++i) {
    const SganTrack& p = w.present[i];
    AgentTrajectory a;
    a.episode = 0;
    a.agent = static_cast<int>(i);
    a.radius = o.radius;
    a.goal = p.positions.back();
    for (size_t k = 0; k < p.positions.size(); ++k) {
      TrajectoryPoint q;
      q.step = static_cast<int>(k);
      q.t = q.step * kDt;
      q.position = p.positions[k];
      if (k > 0) q.velocity = (p.positions[k] - p.positions[k - 1]) / kDt;
      a.points.push_back(q);
    }
    set.trajectories.push_back(std::move(a));
  }
  return set;
}

/// Index in w.present of the scored track `t`.
int present_index(const SganWindow& w, const SganTrack& t) {
  for (size_t i = 0; i < w.present.size(); ++i)
    if (w.present[i].ped == t.ped) return static_cast<int>(i);
  throw std::invalid_argument("predict_window: a scored pedestrian is not among the window's present ones");
}

}  // namespace

std::vector<std::vector<std::vector<Vec2>>> predict_window(const SganWindow& w, NavPolicy& policy,
                                                           const PredictionOptions& o, std::uint64_t first_trajectory) {
  if (o.samples < 1) throw std::invalid_argument("predict_window: samples must be >= 1");
  if (w.present_from != o.obs_len - 1)
    throw std::invalid_argument("predict_window: the window's present pedestrians must start at frame obs_len - 1");
  const TrajectorySet episode = window_episode(w, o);
  int horizon = 0;  // steps the window can score
  for (const SganTrack& t : w.tracks) horizon = std::max(horizon, future_steps(t, o.obs_len, o.pred_len));
  Scene scene;  // open ground: ETH/UCY's obstacles are not annotated
  scene.name = "eth_ucy";
  scene.time_step = kDt;
  scene.time_limit = horizon * kDt;

  RolloutOptions ro;
  ro.record_training = false;
  ro.mode = o.samples == 1 ? RolloutOptions::Mode::Mean : RolloutOptions::Mode::Sample;

  std::vector<std::vector<std::vector<Vec2>>> out;
  for (size_t i = 0; i < w.tracks.size(); ++i) {
    const SganTrack& t = w.tracks[i];
    RolloutTask task;
    task.episode = 0;
    task.learned = {present_index(w, t)};
    // The observed points before x_{obs_len-1} at their own times; x_{obs_len-1} itself is
    // the world's start at start_time.
    std::vector<HistoryPoint> history;
    for (int k = 0; k + 1 < o.obs_len; ++k) history.push_back({k * kDt, t.positions.at(k)});
    task.history = {std::move(history)};
    task.v_pref = {o.speed.of(t, o.obs_len)};
    task.start_time = (o.obs_len - 1) * kDt;
    // The scored pedestrian heads for its true endpoint (its recording's goal already is it
    // when the track lasts the whole window; set it explicitly).
    TrajectorySet set = episode;
    set.trajectories[static_cast<size_t>(task.learned[0])].goal = true_endpoint(t, o.obs_len, o.pred_len);
    std::vector<std::vector<Vec2>> samples;
    for (int s = 0; s < o.samples; ++s) {
      nn::Rng rng(task_seed(o.seed, (first_trajectory + i) * static_cast<std::uint64_t>(o.samples) + s));
      const TaskResult r = run_task(scene, set, task, policy, ro, rng);
      const auto& pts = r.paths.at(0).path.points;  // pts[0] = x_{obs_len-1}, then one per step
      std::vector<Vec2> pred;
      pred.reserve(static_cast<size_t>(o.pred_len));
      for (int k = 1; k <= o.pred_len; ++k)
        pred.push_back(pts[std::min(static_cast<size_t>(k), pts.size() - 1)].position);
      samples.push_back(std::move(pred));
    }
    out.push_back(std::move(samples));
  }
  return out;
}

SganSceneResult evaluate_policy_prediction(const std::vector<SganWindow>& windows, const NavPolicy& policy,
                                           const PredictionOptions& o, const std::string& scene_name) {
  std::vector<std::uint64_t> first(windows.size());  // each window's first trajectory index
  std::uint64_t count = 0;
  for (size_t w = 0; w < windows.size(); ++w) {
    first[w] = count;
    count += windows[w].tracks.size();
  }
  std::vector<std::vector<std::vector<DisplacementErrors>>> errors(windows.size());  // [window][track][sample]
  parallel_for(
      windows.size(), o.threads, [&] { return NavPolicy(policy); },  // networks keep scratch buffers: a copy per thread
      [&](NavPolicy& local, size_t w) {
        const auto preds = predict_window(windows[w], local, o, first[w]);
        for (size_t i = 0; i < preds.size(); ++i) {
          std::vector<DisplacementErrors> e;
          for (const auto& p : preds[i]) e.push_back(prediction_errors(p, windows[w].tracks[i], o.obs_len, o.pred_len));
          errors[w].push_back(std::move(e));
        }
      });
  std::vector<std::vector<DisplacementErrors>> flat;
  for (auto& w : errors)
    for (auto& e : w) flat.push_back(std::move(e));
  return pool_sample_errors(flat, o.best, static_cast<int>(windows.size()), scene_name);
}

AgentTrajectory run_goal_policy(const Scene& base, const GoalCase& c, NavPolicy& policy, std::span<NavPolicy> ensemble) {
  Scene scene = base;
  scene.time_limit = c.max_steps * scene.time_step;
  RolloutTask task;
  task.episode = 0;
  task.learned = {0};
  std::vector<HistoryPoint> history;
  for (std::size_t k = 0; k + 1 < c.observed.size(); ++k) history.push_back({k * kDt, c.observed[k]});
  task.history = {std::move(history)};
  task.v_pref = {c.v_pref};
  task.start_time = (c.observed.size() - 1) * kDt;
  RolloutOptions ro;
  ro.record_training = false;
  ro.mode = RolloutOptions::Mode::Mean;
  ro.ensemble = ensemble;
  nn::Rng rng(0);  // unused by the mean action
  const TaskResult r = run_task(scene, c.local, task, policy, ro, rng);
  return r.paths.at(0).path;
}

std::vector<GoalMetrics> evaluate_goal_policy(const Scene& scene, std::span<const GoalCase> cases,
                                              const NavPolicy& policy, int threads,
                                              std::vector<AgentTrajectory>* rollouts,
                                              std::span<const NavPolicy> ensemble) {
  std::vector<GoalMetrics> items(cases.size());
  std::vector<AgentTrajectory> paths(cases.size());
  struct Local {
    NavPolicy policy;
    std::vector<NavPolicy> ensemble;
  };
  parallel_for(
      cases.size(), threads,  // networks keep scratch buffers: a copy per thread
      [&] { return Local{policy, std::vector<NavPolicy>(ensemble.begin(), ensemble.end())}; },
      [&](Local& local, std::size_t i) {
        paths[i] = run_goal_policy(scene, cases[i], local.policy, local.ensemble);
        items[i] = score_goal_case(cases[i], paths[i]);
      });
  if (rollouts != nullptr) *rollouts = std::move(paths);
  return items;
}

}  // namespace cg::learn
