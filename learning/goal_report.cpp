// The goal protocol's evaluation and calibration as library calls (goal_report.h).
#include "learning/goal_report.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iomanip>
#include <optional>
#include <sstream>

#include "learning/policy.h"
#include "learning/prediction.h"
#include "sim/util/errors.h"

namespace cg::learn {
namespace fs = std::filesystem;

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

}  // namespace

GoalEvalResult evaluate_goal_protocol(const GoalEvalRequest& a) {
  const bool model = !a.model.empty();
  std::optional<RuleParams> params;
  if (!a.params.empty()) {
    if (model || (a.baseline != "orca" && a.baseline != "social_force"))
      throw InputError({"--params"}, "only with --baseline orca or social_force (calibrated rule parameters)");
    params = read_rule_params(a.params);
    if (params->baseline != a.baseline)
      throw InputError({a.params}, "holds parameters for baseline '" + params->baseline + "', not '" + a.baseline + "'");
  }
  if (a.rollout && a.scene_dirs.size() != 1)
    throw InputError({"--out"}, "the rollout file takes one scene's ids; give --dataset DIR/<scene>");
  std::optional<NavPolicy> policy;
  if (model) policy.emplace(NavPolicy::load(a.model + "/model.ckpt"));
  if (!a.ensemble.empty() && !model) throw InputError({"--ensemble"}, "only with --model (its further members)");
  std::vector<NavPolicy> ensemble;
  for (const std::string& dir : a.ensemble) {
    ensemble.push_back(NavPolicy::load(dir + "/model.ckpt"));
    if (ensemble.back().spec().describe() != policy->spec().describe())
      throw InputError({dir + "/model.ckpt"}, "observes '" + ensemble.back().spec().describe() + "', not '" +
                                                  policy->spec().describe() + "' as --model does; an ensemble's "
                                                  "members must share one observation");
  }
  GoalEvalResult out;
  GoalProtocolOptions& protocol = out.protocol;
  if (params) protocol.speed_scale = params->speed_scale;
  const Scene scene = params ? goal_scene(params->orca, params->social_force) : goal_scene();
  out.method = model ? std::string(to_string(policy->algo())) : a.baseline + (params ? " (calibrated)" : "");
  if (!ensemble.empty()) out.method += " (ensemble of " + std::to_string(ensemble.size() + 1) + ")";

  for (const std::string& dir : a.scene_dirs) {
    const std::vector<GoalCase> cases = load_goal_cases((fs::path(dir) / a.split).string(), protocol, a.radius);
    std::vector<AgentTrajectory> rollouts;
    const std::vector<GoalMetrics> items =
        model ? evaluate_goal_policy(scene, cases, *policy, a.threads, &rollouts, ensemble)
              : evaluate_goal_rule(scene, cases, a.baseline, a.threads, &rollouts);
    out.summaries.push_back(summarize_goal(items, fs::path(dir).filename().string()));
    if (a.rollout)
      for (std::size_t i = 0; i < cases.size(); ++i)
        out.rollout.trajectories.push_back(goal_rollout_rows(cases[i], rollouts[i], kDt));
  }
  std::sort(out.rollout.trajectories.begin(), out.rollout.trajectories.end(), [](const auto& x, const auto& y) {
    return x.episode != y.episode ? x.episode < y.episode : x.agent < y.agent;
  });

  nlohmann::ordered_json scenes = nlohmann::ordered_json::array();
  for (const auto& s : out.summaries) scenes.push_back(goal_summary_json(s));
  out.report = {
      {"protocol", "goal"},
      {"dataset", a.dataset},
      {"split", a.split},
      {"method", out.method},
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
      {"average", average_json(out.summaries)}};
  if (model) out.report["model"] = a.model;
  if (!ensemble.empty()) out.report["ensemble"] = a.ensemble;
  if (params) out.report["params"] = a.params;
  return out;
}

CalibrateOutput calibrate_goal_rule(const CalibrateRequest& a) {
  const fs::path dir = a.scene_dir;
  for (const char* split : {"train", "val"})
    if (!fs::is_directory(dir / split))
      throw InputError({(dir / split).string()}, "no such folder; calibration fits on train/ and picks on val/");
  GoalProtocolOptions protocol;
  const auto train = load_goal_cases((dir / "train").string(), protocol, a.radius);
  const auto val = load_goal_cases((dir / "val").string(), protocol, a.radius);
  if (train.empty() || val.empty())
    throw InputError({dir.string()}, "train/ or val/ has no pedestrian with at least 20 annotated steps");
  CalibrationOptions co;
  co.max_train_cases = co.max_val_cases = a.max_cases;
  co.threads = a.threads;
  CalibrateOutput out;
  out.result = calibrate_rule(a.rule, train, val, co);
  const CalibrationResult& r = out.result;
  const auto& chosen = r.candidates[static_cast<std::size_t>(r.chosen)];
  std::ostringstream note;
  note << std::setprecision(6) << "crowdgail calibrate --baseline " << a.rule << " --dataset " << a.dataset
       << " (goal protocol, radius " << a.radius << " m)\n"
       << "fitted on " << r.train_cases << " train pedestrians (mean ADE " << r.candidates.front().train_ade
       << " m with the defaults, " << chosen.train_ade << " m chosen), picked on " << r.val_cases
       << " val pedestrians (" << r.candidates.front().val_ade << " m with the defaults, " << chosen.val_ade
       << " m chosen); candidate " << r.chosen << " of " << r.candidates.size() << ", " << r.evaluations
       << " evaluations; test never read";
  out.note = note.str();
  out.toml = format_rule_params(r.best, out.note);
  return out;
}

}  // namespace cg::learn
