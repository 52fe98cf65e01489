#pragma once
// Baseline controllers (straight line, constant velocity) and the goal-conditioned
// evaluation that runs any controller against demonstrations (docs/evaluation.md):
// each demonstrated (episode, agent) is simulated in the Box2D World from its start toward
// its goal while the episode's other agents are log-replayed as kinematic bodies, and the
// rollout is compared with the demonstration (sim/eval/metrics.h).
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "sim/controller.h"
#include "sim/eval/metrics.h"
#include "sim/scene.h"
#include "sim/trajectory.h"

namespace cg {

/// Walks straight at the goal at v_pref, slowing on the last step so as to stop on it:
/// action = clip(goal - position, v_pref * dt) / (v_pref * dt), dt = scene.time_step.
class StraightLineController final : public Controller {
 public:
  void act(const World& world, std::span<const int> ids, std::span<Vec2> actions) override;
};

/// Keeps a fixed velocity per agent (m/s), whatever happens: action = v / v_pref, clipped
/// to the unit disc by the World.
class ConstantVelocityController final : public Controller {
 public:
  /// velocity[i] (m/s) for agent id i; agents beyond the vector stand still.
  explicit ConstantVelocityController(std::vector<Vec2> velocity);
  void act(const World& world, std::span<const int> ids, std::span<Vec2> actions) override;

 private:
  std::vector<Vec2> velocity_;
};

/// m/s: the velocity over the demonstration's first step, (p_1 - p_0) / (t_1 - t_0), the
/// "last observed" velocity when only the start is observed. Not the velocity column of
/// step 0: simulated demonstrations start at rest, so it is usually 0. (0, 0) for a
/// trajectory with fewer than 2 points.
Vec2 first_observed_velocity(const AgentTrajectory& demo);

/// Builds the controller for one evaluated agent. `episode` holds the demonstrated
/// episode's trajectories by agent id, `agent` is the one to drive.
using ControllerFactory = std::function<std::unique_ptr<Controller>(
    const Scene& scene, std::span<const AgentTrajectory* const> episode, int agent)>;

/// "straight_line", "constant_velocity", "orca", "social_force"; others are
/// std::invalid_argument. Learned policies (`crowdgail eval --model`) are scored by
/// learn::evaluate_policy (learning/evaluate.h) into the same EvalReport.
ControllerFactory baseline_factory(const std::string& name);
/// Names accepted by baseline_factory, in the order tables list them.
const std::vector<std::string>& baseline_names();

struct EvalOptions {
  /// Defaults for the evaluated agent's fields the CSV lacks (v_pref, comfort distance,
  /// on_goal); radius, start and goal come from the demonstration.
  AgentDef agent_defaults;
  /// Every agent of an episode driven by the method at once (one controller per agent from
  /// the factory), nobody replayed: the condition of a joint CrowdGAIL rollout. Each agent
  /// is scored against its own demonstration.
  bool joint = false;
  /// m: each evaluated agent starts this far to the left of its demonstrated start
  /// (perpendicular to its start-goal line), with the same goal; 0 = at the start. A method
  /// that reacts to its neighbours is then tested off the path its demonstration cleared.
  double start_offset = 0.0;
};

struct EvalReport {
  std::string algo;
  std::vector<TrajectoryMetrics> items;  ///< one per demonstrated (episode, agent), file order.
  MetricsSummary summary;
  TrajectorySet rollouts;  ///< the evaluated agents' simulated trajectories, demo ids.
};

/// The agent definitions of one demo episode: start, goal, radius and group from the
/// recording, lifetimes from its rows and its end `end_step` (replay_agents); v_pref,
/// visibility, comfort distance and role from the scene's agents for that seed when the scene
/// resolves to the same number of agents, else from its defaults. `from_scene`, when given, is
/// set to whether the scene's agents were used (false for a recording of people the scene
/// does not define, such as an imported ETH/UCY file).
std::vector<AgentDef> demo_agent_defs(const Scene& scene, std::span<const AgentTrajectory* const> episode,
                                      int end_step, bool* from_scene = nullptr);

/// Agent defaults for evaluation from a scene: its first generator's agent, else its first
/// explicit agent, else AgentDef{}; comfort distance the scene's.
AgentDef eval_agent_defaults(const Scene& scene);

/// Throws InputError naming `demos_path` when the demonstrations advance by another time
/// step than scene.time_step (TrajectorySet::time_step; none known is accepted): evaluation
/// compares a rollout with its demonstration step by step.
void check_demo_time_step(const Scene& scene, const TrajectorySet& demos, const std::string& demos_path);

/// THE ENTRY POINT FOR ANY METHOD (baselines now, learned policies through --model later):
/// for each demonstrated (episode, agent), runs the World with that agent driven by
/// factory(...) and the others replayed (ReplayController), until the agent reaches its
/// goal or scene.time_limit; then scores the rollout against the demonstration. With
/// options.joint, one run per episode with every agent driven by the method. Throws
/// check_demo_time_step's InputError first. Deterministic. Under MPI the ranks share the
/// episodes out and rank 0 alone gets the report; the other ranks get an empty one (collective).
EvalReport evaluate_controller(const Scene& scene, const TrajectorySet& demos, const std::string& demos_path,
                               const std::string& algo, const ControllerFactory& factory,
                               const EvalOptions& options = {});

/// Scores one evaluated agent: its rollout against the demonstration it imitates, how its
/// episode ended, and its separation from `others` (their trajectories in the same run).
TrajectoryMetrics score_rollout(int episode, int agent, const AgentTrajectory& rollout, const AgentTrajectory& expert,
                                Outcome outcome, double time_to_goal, std::span<const AgentTrajectory* const> others,
                                double comfort_distance);

/// {"algo","episodes","trajectories","success_rate","collision_rate","timeout_rate",
///  "goal_reach_rate" (the paper's success: final position at the goal, collisions not
///  subtracted; success_rate is ours: reached without a collision),"ade",
///  "ade_std","fde","fde_std","comfort_violation_step_rate","min_separation", then extras:
///  "mse","mse_std","path_length_ratio","path_length_ratio_std","time_to_goal",
///  "time_to_goal_std","min_separation_mean","std":"population"}; non-finite numbers are null.
nlohmann::ordered_json eval_json(const EvalReport& report);
/// A table for people: one line per metric.
std::string eval_table(const EvalReport& report);

}  // namespace cg
