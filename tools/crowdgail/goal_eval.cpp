// `crowdgail eval --protocol goal`: every evaluated pedestrian of each scene's test split, the
// method's rollout, the per-scene summaries and their average (goal_eval.h).
#include "tools/crowdgail/goal_eval.h"

#include <algorithm>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <optional>
#include <sstream>

#include <nlohmann/json.hpp>

#include "learning/policy.h"
#include "learning/prediction.h"
#include "sim/eval/goal_protocol.h"
#include "sim/trajectory.h"
#include "sim/util/atomic_file.h"
#include "sim/util/errors.h"

namespace cg::cli {
namespace fs = std::filesystem;

std::vector<std::string> goal_scene_dirs(const std::string& dataset) {
  std::error_code ec;
  if (!fs::is_directory(dataset, ec))
    throw InputError({dataset}, "no such folder; --dataset takes a scene folder with test/, train/ and val/ "
                                "(e.g. assets/eth_ucy/zara1) or the folder holding such scene folders");
  if (fs::is_directory(fs::path(dataset) / "test", ec)) return {dataset};
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(dataset))
    if (e.is_directory() && fs::is_directory(e.path() / "test", ec)) out.push_back(e.path().string());
  std::sort(out.begin(), out.end());
  if (out.empty()) throw InputError({dataset}, "no test/ folder here or in its subfolders; the layout is <scene>/test/*.txt");
  return out;
}

namespace {

constexpr double kDt = 0.4;  // s, ETH/UCY's annotation step

/// The scene summaries' means, averaged over scenes (the "5-scene average").
nlohmann::ordered_json average_json(const std::vector<GoalSceneSummary>& s) {
  auto avg = [&](auto field) {
    double sum = 0.0;
    int n = 0;
    for (const auto& x : s) {
      const double v = field(x);
      if (std::isfinite(v)) sum += v, ++n;
    }
    return n > 0 ? nlohmann::ordered_json(sum / n) : nlohmann::ordered_json(nullptr);
  };
  return {{"scenes", s.size()},
          {"ade", avg([](const GoalSceneSummary& x) { return x.ade.mean; })},
          {"fde", avg([](const GoalSceneSummary& x) { return x.fde.mean; })},
          {"arrival_rate", avg([](const GoalSceneSummary& x) { return x.arrival_rate; })},
          {"arrival_time_error", avg([](const GoalSceneSummary& x) { return x.arrival_time_error.mean; })},
          {"speed_mean", avg([](const GoalSceneSummary& x) { return x.speed_mean.mean; })},
          {"real_speed_mean", avg([](const GoalSceneSummary& x) { return x.real_speed_mean.mean; })},
          {"speed_std", avg([](const GoalSceneSummary& x) { return x.speed_std.mean; })},
          {"real_speed_std", avg([](const GoalSceneSummary& x) { return x.real_speed_std.mean; })},
          {"path_length_ratio", avg([](const GoalSceneSummary& x) { return x.path_length_ratio.mean; })},
          {"closest_approach", avg([](const GoalSceneSummary& x) { return x.closest_approach.mean; })},
          {"real_closest_approach", avg([](const GoalSceneSummary& x) { return x.real_closest_approach.mean; })},
          {"closest_approach_w1", avg([](const GoalSceneSummary& x) { return x.closest_approach_w1; })},
          {"contact_rate", avg([](const GoalSceneSummary& x) { return x.contact_rate; })},
          {"real_contact_rate", avg([](const GoalSceneSummary& x) { return x.real_contact_rate; })},
          {"average", "mean over scenes of each scene's value"}};
}

std::string pm(const MeanStd& m) {
  std::ostringstream o;
  o << std::fixed << std::setprecision(3) << m.mean << " +- " << m.std;
  return o.str();
}

}  // namespace

void run_goal_eval(const GoalEvalOptions& a) {
  const bool model = !a.model.empty();
  std::optional<RuleParams> params;
  if (!a.params.empty()) {
    if (model || (a.baseline != "orca" && a.baseline != "social_force"))
      throw InputError({"--params"}, "only with --baseline orca or social_force (calibrated rule parameters)");
    params = read_rule_params(a.params);
    if (params->baseline != a.baseline)
      throw InputError({a.params}, "holds parameters for baseline '" + params->baseline + "', not '" + a.baseline + "'");
  }
  const std::vector<std::string> dirs = goal_scene_dirs(a.dataset);
  if (!a.out.empty() && dirs.size() != 1)
    throw InputError({"--out"}, "the rollout file takes one scene's ids; give --dataset DIR/<scene>");
  std::optional<learn::NavPolicy> policy;
  if (model) policy.emplace(learn::NavPolicy::load(a.model + "/model.ckpt"));
  GoalProtocolOptions protocol;
  if (params) protocol.speed_scale = params->speed_scale;
  const Scene scene = params ? goal_scene(params->orca, params->social_force) : goal_scene();
  const std::string method =
      model ? std::string(learn::to_string(policy->algo())) : a.baseline + (params ? " (calibrated)" : "");

  std::vector<GoalSceneSummary> summaries;
  TrajectorySet rollout_rows;
  for (const std::string& dir : dirs) {
    const std::vector<GoalCase> cases = load_goal_cases((fs::path(dir) / a.split).string(), protocol, a.radius);
    std::vector<AgentTrajectory> rollouts;
    const std::vector<GoalMetrics> items = model ? learn::evaluate_goal_policy(scene, cases, *policy, a.threads, &rollouts)
                                                 : evaluate_goal_rule(scene, cases, a.baseline, a.threads, &rollouts);
    summaries.push_back(summarize_goal(items, fs::path(dir).filename().string()));
    if (!a.out.empty())
      for (std::size_t i = 0; i < cases.size(); ++i)
        rollout_rows.trajectories.push_back(goal_rollout_rows(cases[i], rollouts[i], kDt));
  }

  nlohmann::ordered_json scenes = nlohmann::ordered_json::array();
  for (const auto& s : summaries) scenes.push_back(goal_summary_json(s));
  nlohmann::ordered_json j{
      {"protocol", "goal"},
      {"dataset", a.dataset},
      {"split", a.split},
      {"method", method},
      {"goal", "privileged: each pedestrian's true last annotated position"},
      {"obs_len", protocol.obs_len},
      {"min_points", protocol.obs_len + protocol.min_future},
      {"time_limit", "the rollout ends at the goal or at 1.5 x the real track's duration from its first point"},
      {"v_pref", "mean speed over the observed points, clamped to [0.2, 3.5] m/s, times speed_scale"},
      {"speed_scale", protocol.speed_scale},
      {"dt", kDt},
      {"radius", a.radius},
      {"neighbours", "every other pedestrian, replayed from its first to its last annotated step"},
      {"std", "population"},
      {"scenes", scenes},
      {"average", average_json(summaries)}};
  if (model) j["model"] = a.model;
  if (params) j["params"] = a.params;
  // Outputs only once everything was computed.
  if (!a.out.empty()) {
    std::sort(rollout_rows.trajectories.begin(), rollout_rows.trajectories.end(), [](const auto& x, const auto& y) {
      return x.episode != y.episode ? x.episode < y.episode : x.agent < y.agent;
    });
    write_trajectory_csv(a.out, rollout_rows);
  }
  if (!a.json.empty()) write_file_atomic(a.json, j.dump(2) + "\n");

  std::cout << method << " (goal protocol: obs " << protocol.obs_len
            << " steps, GOAL = THE TRUE LAST POSITION, privileged; radius " << a.radius << " m)\n";
  std::cout << "  scene      peds   ADE (m)          FDE (m)          arrived  contact  real contact  closest (m)  "
               "real closest  W1 (m)\n";
  for (const auto& s : summaries)
    std::cout << "  " << std::left << std::setw(10) << s.scene << std::right << std::setw(5) << s.pedestrians << "   "
              << std::setw(15) << pm(s.ade) << "  " << std::setw(15) << pm(s.fde) << std::fixed << std::setprecision(3)
              << std::setw(9) << s.arrival_rate << std::setw(9) << s.contact_rate << std::setw(14)
              << s.real_contact_rate << std::setw(13) << s.closest_approach.mean << std::setw(14)
              << s.real_closest_approach.mean << std::setw(8) << s.closest_approach_w1 << "\n";
}

}  // namespace cg::cli
