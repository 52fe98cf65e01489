// Baseline controllers and the goal-conditioned evaluation loop (sim/eval/baselines.h).
#include "sim/eval/baselines.h"

#include <cassert>
#include <cmath>
#include <iomanip>
#include <sstream>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "sim/distributed.h"
#include "sim/episode.h"
#include "sim/experts/experts.h"
#include "sim/util/errors.h"
#include "sim/world.h"

namespace cg {
namespace {

nlohmann::ordered_json number_or_null(double v) {
  return std::isfinite(v) ? nlohmann::ordered_json(v) : nlohmann::ordered_json(nullptr);
}

std::string fmt_time_step(double dt) {
  std::ostringstream s;
  s << dt;
  return s.str();
}

/// The scored rollouts of one demonstrated episode: one run per evaluated agent among the
/// replayed others, or (joint) one run with all of them evaluated.
struct EpisodeEval {
  std::vector<TrajectoryMetrics> items;
  std::vector<AgentTrajectory> rollouts;
};
template <class Archive>
void fields(Archive& a, EpisodeEval& e) {  // what travels between MPI ranks (sim/util/wire.h)
  a(e.items, e.rollouts);
}

EpisodeEval evaluate_episode(const Scene& scene, const TrajectorySet& demos, int episode_id,
                             const ControllerFactory& factory, const EvalOptions& options) {
  EpisodeEval result;
  const std::vector<const AgentTrajectory*> episode = demos.episode(episode_id);
  const int n = static_cast<int>(episode.size());
  // One run per evaluated agent among the replayed others, or (joint) one run with all.
  for (int first = 0; first < n; first += options.joint ? n : 1) {
    const int last = options.joint ? n : first + 1;  // evaluated: [first, last)
    auto evaluated = [&](int j) { return j >= first && j < last; };
    // Evaluated agents start at their demonstrated starts; everyone else is replayed.
    std::vector<AgentDef> defs = demo_agent_defs(scene, episode, demos.end_step(episode_id));
    std::vector<AgentTrajectory> paths;
    for (int j = 0; j < n; ++j) {
      paths.push_back(evaluated(j) ? AgentTrajectory{} : *episode[j]);
      if (!evaluated(j)) continue;
      defs[j].controller = "policy";
      defs[j].exit_step = -1;  // it appears at its first step and leaves at its goal or the end
      defs[j].v_pref = options.agent_defaults.v_pref;
      defs[j].on_goal = options.agent_defaults.on_goal;
      defs[j].comfort_distance = options.agent_defaults.comfort_distance;
      const Vec2 along = defs[j].goal - defs[j].start;
      if (options.start_offset != 0.0 && norm(along) > 0.0)
        defs[j].start += Vec2{-along.y, along.x} * (options.start_offset / norm(along));
    }
    ReplayController replay(std::move(paths));
    std::vector<std::unique_ptr<Controller>> methods;  // one per evaluated agent
    std::vector<Controller*> controllers(defs.size(), &replay);
    for (int j = first; j < last; ++j) {
      methods.push_back(factory(scene, episode, j));
      controllers[j] = methods.back().get();
    }

    World world(scene, defs);
    const EpisodeResult run = run_world(world, controllers, episode_id);
    for (int j = first; j < last; ++j) {
      const AgentTrajectory& rollout = run.trajectories.at(j);
      const AgentTrajectory& expert = *episode[j];
      std::vector<const AgentTrajectory*> others;
      for (int k = 0; k < static_cast<int>(run.trajectories.size()); ++k)
        if (k != j) others.push_back(&run.trajectories[k]);
      result.items.push_back(score_rollout(episode_id, j, rollout, expert, run.agents.at(j).outcome,
                                           run.agents.at(j).time_to_goal, others, defs[j].comfort_distance));
      AgentTrajectory out = rollout;
      out.episode = episode_id;
      out.agent = j;
      out.goal = expert.goal;
      out.group = expert.group;
      result.rollouts.push_back(std::move(out));
    }
  }
  return result;
}

}  // namespace

void StraightLineController::act(const World& world, std::span<const int> ids, std::span<Vec2> actions) {
  assert(ids.size() == actions.size());
  const double dt = world.scene().time_step;  // s
  for (std::size_t k = 0; k < ids.size(); ++k) {
    const AgentDef& a = world.agents()[ids[k]];
    const Vec2 to_goal = a.goal - world.states()[ids[k]].position;  // m
    const double reach = a.v_pref * dt;                             // m covered in one step at v_pref
    actions[k] = reach > 0.0 ? clip_length(to_goal, reach) / reach : Vec2{};
  }
}

ConstantVelocityController::ConstantVelocityController(std::vector<Vec2> velocity) : velocity_(std::move(velocity)) {}

void ConstantVelocityController::act(const World& world, std::span<const int> ids, std::span<Vec2> actions) {
  assert(ids.size() == actions.size());
  for (std::size_t k = 0; k < ids.size(); ++k) {
    const int i = ids[k];
    const double v_pref = world.agents()[i].v_pref;
    const Vec2 v = i < static_cast<int>(velocity_.size()) ? velocity_[i] : Vec2{};
    actions[k] = v_pref > 0.0 ? clip_length(v / v_pref, 1.0) : Vec2{};
  }
}

Vec2 first_observed_velocity(const AgentTrajectory& demo) {
  if (demo.points.size() < 2) return {};
  const double dt = demo.points[1].t - demo.points[0].t;
  if (!(dt > 0.0)) return {};
  return (demo.points[1].position - demo.points[0].position) / dt;
}

const std::vector<std::string>& baseline_names() {
  static const std::vector<std::string> names{"straight_line", "constant_velocity", "orca", "social_force"};
  return names;
}

ControllerFactory baseline_factory(const std::string& name) {
  if (name == "straight_line")
    return [](const Scene&, std::span<const AgentTrajectory* const>, int) -> std::unique_ptr<Controller> {
      return std::make_unique<StraightLineController>();
    };
  if (name == "constant_velocity")
    return [](const Scene&, std::span<const AgentTrajectory* const> episode, int agent) -> std::unique_ptr<Controller> {
      std::vector<Vec2> v(episode.size());
      v[agent] = first_observed_velocity(*episode[agent]);
      return std::make_unique<ConstantVelocityController>(std::move(v));
    };
  if (name == "orca" || name == "social_force")
    return [name](const Scene& scene, std::span<const AgentTrajectory* const>, int) {
      return make_expert_controller(name, scene);
    };
  std::string allowed;
  for (const auto& n : baseline_names()) allowed += (allowed.empty() ? "" : ", ") + n;
  throw std::invalid_argument("no baseline named '" + name + "'; allowed: " + allowed);
}

AgentDef eval_agent_defaults(const Scene& scene) {
  AgentDef d;
  if (!scene.generators.empty()) d = scene.generators.front().agent;
  else if (!scene.agents.empty()) d = scene.agents.front();
  d.comfort_distance = scene.comfort_distance;
  return d;
}

void check_demo_time_step(const Scene& scene, const TrajectorySet& demos, const std::string& demos_path) {
  const double dt = demos.time_step();
  if (dt > 0.0 && std::abs(dt - scene.time_step) > 1e-9 * scene.time_step)
    throw InputError({demos_path}, "demonstrations advance " + fmt_time_step(dt) + " s per step but scene '" +
                                       scene.name + "' has time_step " + fmt_time_step(scene.time_step) +
                                       " s; evaluation compares step by step, so the two must be equal");
}

std::vector<AgentDef> demo_agent_defs(const Scene& scene, std::span<const AgentTrajectory* const> episode,
                                      int end_step, bool* from_scene) {
  AgentDef defaults;
  if (!scene.generators.empty()) defaults = scene.generators.front().agent;
  else if (!scene.agents.empty()) defaults = scene.agents.front();
  std::vector<AgentDef> defs = replay_agents(episode, end_step, defaults);
  // The scene's own agents for this seed, when they line up with the recording.
  std::vector<AgentDef> scene_agents;
  try {
    if (!episode.empty() && episode.front()->episode >= 0)
      scene_agents = resolve_agents(scene, static_cast<std::uint64_t>(episode.front()->episode));
  } catch (const InputError&) {
    scene_agents.clear();
  }
  if (from_scene != nullptr) *from_scene = scene_agents.size() == defs.size();
  if (scene_agents.size() == defs.size()) {
    for (size_t i = 0; i < defs.size(); ++i) {
      defs[i].v_pref = scene_agents[i].v_pref;
      defs[i].visible = scene_agents[i].visible;
      defs[i].role = scene_agents[i].role;  // e.g. the robot whose end ends a crowdnav_robot episode
      defs[i].comfort_distance = scene_agents[i].comfort_distance;
    }
  }
  return defs;
}

EvalReport evaluate_controller(const Scene& scene, const TrajectorySet& demos, const std::string& demos_path,
                               const std::string& algo, const ControllerFactory& factory, const EvalOptions& options) {
  check_demo_time_step(scene, demos, demos_path);
  EvalReport report;
  report.algo = algo;
  report.rollouts.has_group = demos.has_group;
  // Episodes are independent: under MPI each rank scores a block of them (sim/distributed.h)
  // and rank 0 alone gets them back.
  const std::vector<int> ids = demos.episodes();
  const std::vector<EpisodeEval> episodes = gather_in_order<EpisodeEval>(
      ids.size(),
      [&](std::size_t begin, std::size_t end) {
        std::vector<EpisodeEval> part;
        for (std::size_t k = begin; k < end; ++k) part.push_back(evaluate_episode(scene, demos, ids[k], factory, options));
        return part;
      },
      ranks::Deliver::Root);
  if (!ranks::is_root()) return report;
  for (const EpisodeEval& e : episodes) {
    report.items.insert(report.items.end(), e.items.begin(), e.items.end());
    report.rollouts.trajectories.insert(report.rollouts.trajectories.end(), e.rollouts.begin(), e.rollouts.end());
  }
  report.summary = summarize(report.items);
  return report;
}

TrajectoryMetrics score_rollout(int episode, int agent, const AgentTrajectory& rollout, const AgentTrajectory& expert,
                                Outcome outcome, double time_to_goal_s, std::span<const AgentTrajectory* const> others,
                                double comfort_distance) {
  TrajectoryMetrics m;
  m.episode = episode;
  m.agent = agent;
  m.ade = average_displacement_error(rollout, expert);
  m.fde = final_displacement_error(rollout, expert);
  m.mse = mean_squared_displacement(rollout, expert);
  m.path_length_ratio = path_length_ratio(rollout, expert);
  m.time_to_goal = time_to_goal_s;
  m.expert_time_to_goal = time_to_goal(expert);
  m.outcome = outcome;
  m.goal_reached = final_position_at_goal(rollout, expert.goal, expert.radius);
  m.separation = separation(rollout, others, comfort_distance);
  return m;
}

nlohmann::ordered_json eval_json(const EvalReport& r) {
  const MetricsSummary& s = r.summary;
  nlohmann::ordered_json j;
  j["algo"] = r.algo;
  j["episodes"] = s.episodes;
  j["trajectories"] = s.trajectories;
  j["success_rate"] = s.success_rate;
  j["collision_rate"] = s.collision_rate;
  j["timeout_rate"] = s.timeout_rate;
  j["goal_reach_rate"] = s.goal_reach_rate;  // the paper's success: final position at the goal, collisions kept
  j["ade"] = number_or_null(s.ade.mean);
  j["ade_std"] = number_or_null(s.ade.std);
  j["fde"] = number_or_null(s.fde.mean);
  j["fde_std"] = number_or_null(s.fde.std);
  j["comfort_violation_step_rate"] = s.comfort_violation_step_rate;
  j["min_separation"] = number_or_null(s.min_separation);
  j["mse"] = number_or_null(s.mse.mean);
  j["mse_std"] = number_or_null(s.mse.std);
  j["path_length_ratio"] = number_or_null(s.path_length_ratio.mean);
  j["path_length_ratio_std"] = number_or_null(s.path_length_ratio.std);
  j["time_to_goal"] = number_or_null(s.time_to_goal.mean);
  j["time_to_goal_std"] = number_or_null(s.time_to_goal.std);
  j["min_separation_mean"] = number_or_null(s.min_separation_per_trajectory.mean);
  j["std"] = "population";
  return j;
}

std::string eval_table(const EvalReport& r) {
  const MetricsSummary& s = r.summary;
  std::ostringstream o;
  o << std::fixed << std::setprecision(3);
  auto ms = [&](const char* name, const MeanStd& v, const char* unit) {
    o << "  " << std::left << std::setw(28) << name << std::right << std::setw(9) << v.mean << " +- " << v.std << " "
      << unit << "\n";
  };
  o << r.algo << ": " << s.trajectories << " trajectories in " << s.episodes << " episodes\n";
  o << "  " << std::left << std::setw(28) << "success rate" << std::right << std::setw(9) << s.success_rate << "\n";
  o << "  " << std::left << std::setw(28) << "collision rate" << std::right << std::setw(9) << s.collision_rate << "\n";
  o << "  " << std::left << std::setw(28) << "timeout rate" << std::right << std::setw(9) << s.timeout_rate << "\n";
  o << "  " << std::left << std::setw(28) << "goal reached (paper's succ.)" << std::right << std::setw(9)
    << s.goal_reach_rate << "\n";
  ms("ADE", s.ade, "m");
  ms("FDE", s.fde, "m");
  ms("MSE (mean squared dist.)", s.mse, "m^2");
  ms("path length ratio", s.path_length_ratio, "");
  ms("time to goal (successes)", s.time_to_goal, "s");
  o << "  " << std::left << std::setw(28) << "comfort violation step rate" << std::right << std::setw(9)
    << s.comfort_violation_step_rate << "\n";
  o << "  " << std::left << std::setw(28) << "min separation" << std::right << std::setw(9) << s.min_separation
    << " m\n";
  o << "  (std = population standard deviation over trajectories)\n";
  return o.str();
}

}  // namespace cg
