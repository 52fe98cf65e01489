#pragma once
// Episodes: a World run from its initial state until World::done(), with one Controller
// per agent, recorded as trajectories and (optionally) audited every step by FCL. The loop
// is the same for expert demonstrations and for the learner's rollouts: the learner hands
// in its own Controller for "policy" agents and a step hook to read what happened.
//
// Episode ids are the scene seeds: episode `seed` is resolve_agents(scene, seed), so a
// demonstration file names the scene seed of each of its episodes.
#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "sim/audit.h"
#include "sim/controller.h"
#include "sim/eval/metrics.h"
#include "sim/scene.h"
#include "sim/trajectory.h"
#include "sim/world.h"

namespace cg {

/// How one agent's episode ended. Outcome follows CrowdNav's order (sim/eval/metrics.h): a
/// collision first, then success (goal reached within the time limit), else timeout. Under
/// episode_end = "crowdnav_robot" the robot's outcome and time are CrowdNav's end test
/// (World::crowdnav_end); `collided` stays what the audit saw.
struct AgentOutcome {
  int agent = 0;
  std::string role = "human";  ///< the agent's role ("human" or "robot").
  bool reached = false;        ///< got within its radius of its goal before the time limit.
  /// in at least one collision (agent or obstacle): a World contact (World::contacts) or
  /// an audit collision (the audit of the recorded steps, between them too).
  bool collided = false;
  bool contact = false;      ///< in at least one World contact.
  double time_to_goal = -1;  ///< s: first reach time, -1 if never.
  Outcome outcome = Outcome::Timeout;
};

struct EpisodeResult {
  int episode = 0;                            ///< episode id (= the scene seed).
  int steps = 0;                              ///< control steps taken.
  std::vector<AgentTrajectory> trajectories;  ///< by agent id (empty when not recorded).
  std::vector<AgentOutcome> agents;           ///< by agent id.
  std::vector<Contact> contacts;              ///< every contact the World resolved (World::contacts).
  AuditReport audit;                          ///< this episode's audit (empty when off).
};

/// Called after every World::step with the world and the actions (normalised) it took.
using StepHook = std::function<void(const World& world, std::span<const Vec2> actions)>;

struct EpisodeOptions {
  bool audit = true;                       ///< FCL collision/comfort audit at every step.
  std::optional<double> comfort_override;  ///< m: replaces every agent's comfort distance.
  bool record = true;                      ///< keep trajectories in the result.
  /// Runs agents whose controller is "orca", "social_force" or "policy" with this expert
  /// instead ("orca" or "social_force"); empty keeps each agent's own.
  std::string expert_override;
};

/// Runs `world` to completion. controllers[i] drives agent i (nullptr: it stands still);
/// agents sharing a controller are asked together, controllers in order of first agent.
/// `episode` is the id recorded in trajectories and audit events.
EpisodeResult run_world(World& world, std::span<Controller* const> controllers, int episode,
                        const EpisodeOptions& options = {}, const StepHook& hook = {});

/// Makes the controller for the "policy" agents of one episode (called once per episode,
/// from the thread that runs it).
using PolicyFactory = std::function<std::unique_ptr<Controller>(const World& world)>;

/// Runs the episode with seed `seed`: resolve_agents, a World, one expert controller per
/// controller name ("orca", "social_force", "idle"; "policy" agents use `policy`, or the
/// scene's expert when it is empty and expert_override is set). Throws InputError for a
/// "replay" agent (no recording) or a "policy" agent without a policy.
EpisodeResult run_episode(const Scene& scene, std::uint64_t seed, const EpisodeOptions& options = {},
                          const PolicyFactory& policy = {}, const StepHook& hook = {});

/// Episodes with seeds first_seed .. first_seed + count - 1 on up to `threads` threads.
/// Results are in seed order and bit-identical whatever the thread count (each episode
/// has its own World and controllers; nothing is shared but the constant Scene).
std::vector<EpisodeResult> run_episodes(const Scene& scene, std::uint64_t first_seed, int count,
                                        const EpisodeOptions& options = {}, int threads = 1,
                                        const PolicyFactory& policy = {});

/// Rates over agent-episodes.
struct EpisodeSummary {
  int episodes = 0;
  int agent_episodes = 0;  ///< sum over episodes of their agents.
  int max_agents = 0;      ///< most agents in one episode.
  double success_rate = 0, collision_rate = 0, timeout_rate = 0;
  double mean_time_to_goal = std::numeric_limits<double>::quiet_NaN();  ///< s, successes only.
  double comfort_violation_step_rate = 0;                           ///< steps with a violation / steps (sim/audit.h).
  double min_separation = std::numeric_limits<double>::infinity();  ///< m, agent-agent.
  int successes = 0, collisions = 0, timeouts = 0;                  ///< agent-episodes with each outcome.
  int collision_count = 0;                                          ///< audit collision events (pair-steps).
  int world_contact_count = 0;                                      ///< World contacts (pair-steps, World::contacts).
  int comfort_violation_count = 0;                                  ///< audit comfort events (pair-steps).
  bool audited = true;

  /// {"episodes","agents" (= agent_episodes),"success_rate","collision_rate","timeout_rate",
  ///  "mean_time_to_goal","comfort_violation_step_rate","min_separation", ...}; NaN and
  /// infinity are null.
  nlohmann::json to_json() const;
  std::string to_text() const;
};

EpisodeSummary summarize(std::span<const EpisodeResult> results, bool audited = true);
/// The outcomes of the agents with role `role` only: episodes, agent-episodes, the outcome
/// counts and rates and the mean time to goal of the successes (audit fields left unset).
nlohmann::json summarize_role(std::span<const EpisodeResult> results, const std::string& role);
/// Every recorded trajectory, by (episode, agent).
TrajectorySet merge_trajectories(std::span<const EpisodeResult> results);
/// The same, moving the trajectories out (`results` keep everything else, their trajectories
/// left empty): no copy of the points.
TrajectorySet merge_trajectories(std::vector<EpisodeResult>&& results);
/// One report over all episodes, in order.
AuditReport merge_audits(std::span<const EpisodeResult> results);

}  // namespace cg
