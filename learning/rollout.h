#pragma once
// Running learned policies in the Box2D World, for training (stochastic samples with
// log-probabilities and values) and for evaluation (the mean action, or the average of K
// samples as the paper does with 3). A task is one demonstration episode: its learned
// agents start at their recorded starts and head for their recorded goals; in the
// single-agent variants the episode's other agents are log-replayed as kinematic bodies,
// in the joint (CrowdGAIL) form every agent is learned and they all act at once.
#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include "learning/policy.h"
#include "sim/audit.h"
#include "sim/eval/baselines.h"  // demo_agent_defs
#include "sim/scene.h"
#include "sim/trajectory.h"
#include "sim/util/ranks.h"
#include "sim/world.h"

namespace cg::learn {

struct RolloutTask {
  int episode = 0;           ///< demo episode id (= the scene seed).
  std::vector<int> learned;  ///< agent ids the policy drives; the others are replayed.
  // Optional, for starting mid-track (trajectory prediction, learning/prediction.h); the
  // defaults give the ordinary rollout from the recording's start.
  /// Per learned agent (in `learned` order), when not empty: its positions before the
  /// start, oldest first, at times (s) on the policy's clock, so the observation window
  /// is filled instead of zero-padded.
  std::vector<std::vector<HistoryPoint>> history;
  /// m/s, per learned agent (in `learned` order), when not empty: replaces the v_pref
  /// demo_agent_defs (sim/eval/baselines.h) gives. Either way the learned agent's World body
  /// gets v_pref x the policy's speed_headroom (ObsSpec), the speed of an action of length 1.
  std::vector<double> v_pref;
  /// s: the policy's clock when the learned agent enters; every new history point (and so
  /// the observation's t) reads start_time + the time since its entry (the DemoBuffer's clock
  /// also starts at each trajectory's first row).
  double start_time = 0.0;
  /// When set, the episode is not a recording: its agents are the scene's for this seed
  /// (resolve_agents), `episode` is only a label, and every agent must be learned.
  std::optional<std::uint64_t> scene_seed;
};

/// Single-agent: one task per (episode, agent) of `demos`; joint: one per episode with
/// every agent learned. In (episode, agent) order.
std::vector<RolloutTask> make_tasks(const TrajectorySet& demos, bool joint);

enum class EndKind { Goal, Collision, Timeout };

/// One learned agent's part of a rollout. T = decisions taken.
struct LearnedPath {
  int episode = 0, agent = 0, steps = 0;
  std::vector<float> obs;        ///< dim x T, raw (unnormalised) observations, column-major.
  std::vector<float> actions;    ///< 2 x T, actions as sampled (before unit-disc clipping).
  /// 2 x T (training mode): the actions as the World applied them, in the network's units
  /// (world_action's `applied`: clipped to the unit disc, minus a residual policy's reference).
  std::vector<float> applied;
  std::vector<float> logp;       ///< T: log pi(a|s) at sampling time (training mode).
  std::vector<float> values;     ///< T: V(s) at sampling time (training mode).
  std::vector<float> penalty;    ///< T: comfort + collision penalty of the step (>= 0).
  /// 2 x T, with RolloutOptions::expert_labels: the action ORCA (OrcaController, the scene's
  /// [orca]) would take at each decision's state, in the policy's frame and unit, as the
  /// DemoBuffer holds the expert's (DAgger's relabelling, Ross et al. 2011).
  std::vector<float> expert_actions;
  std::vector<float> final_obs;  ///< dim: the observation after the last step.
  /// Decisions (0-based, increasing) after which the return is cut: a contact with
  /// RolloutOptions::collision_continues, the walk going on (append_path_spans, gail/gae.h).
  std::vector<int> cuts;
  EndKind end = EndKind::Timeout;
  bool reached = false;      ///< within its radius of the goal before the time limit.
  bool collided = false;     ///< in at least one audit collision.
  double time_to_goal = -1;  ///< s, -1 if never.
  AgentTrajectory path;      ///< positions from step 0 until its episode ended.
};

struct TaskResult {
  std::vector<LearnedPath> paths;  ///< one per learned agent, in task order.
  AuditReport audit;               ///< the whole episode's audit.
};

struct RolloutOptions {
  enum class Mode {
    Sample,          ///< one stochastic sample per step (training).
    Mean,            ///< the mean action (deterministic evaluation).
    AverageSamples,  ///< the mean of `samples` stochastic samples (the paper's averaging).
  };
  Mode mode = Mode::Sample;
  int samples = 3;
  bool record_training = true;             ///< keep obs/actions/logp/values (training only).
  bool collision_terminal = false;         ///< a learned agent's episode ends at its first collision.
  /// With collision_terminal: the walk goes on after a contact and every decision whose step
  /// has one is recorded in LearnedPath::cuts, where GAE ends the return at 0 instead.
  bool collision_continues = false;
  double comfort_coef = 0.0;               ///< penalty += coef * comfort_violation_depth per violation (sim/audit.h).
  double collision_penalty = 0.0;          ///< penalty += this at a step with a collision.
  /// penalty += ttc_coef * (1 - t / ttc_horizon) per present agent whose time to contact t
  /// (time_to_contact, at both agents' current velocities) is below ttc_horizon (s).
  double ttc_coef = 0.0;
  double ttc_horizon = 1.0;                ///< s, > 0.
  /// k of same_direction_weight: the comfort and ttc terms of a pair count that many times
  /// more as their velocities align. 0 = off.
  double same_direction_coef = 0.0;
  std::optional<double> comfort_override;  ///< m: audit comfort distance for every agent.
  /// With record_training: label every decision with ORCA's action there
  /// (LearnedPath::expert_actions). Off: no labels.
  bool expert_labels = false;
  /// m: added to the scene's [orca] radius_margin for the labeller only, so the teacher keeps
  /// more clearance than the recorded expert (0 = the scene's ORCA).
  double expert_margin = 0.0;
  /// Mode::Mean only: further policies with the policy's ObsSpec; the action is the average of
  /// all their mean actions (each through its own normaliser), one walker acting on an
  /// ensemble of trained seeds. Used from the calling thread only.
  std::span<NavPolicy> ensemble;
};

/// Runs one task with `policy` (used from the calling thread only) and `rng`.
TaskResult run_task(const Scene& scene, const TrajectorySet& demos, const RolloutTask& task, NavPolicy& policy,
                    const RolloutOptions& options, nn::Rng& rng);

/// Runs every task on up to `threads` threads, each thread with its own copy of the
/// policy; task k draws from nn::Rng(task_seed(seed, k)). Results are in task order and
/// bit-identical whatever the thread count. Under MPI the ranks share the tasks out and
/// every rank, or (Deliver::Root) rank 0 alone, gets all results (collective).
std::vector<TaskResult> run_tasks(const Scene& scene, const TrajectorySet& demos, std::span<const RolloutTask> tasks,
                                  const NavPolicy& policy, const RolloutOptions& options, std::uint64_t seed,
                                  int threads, ranks::Deliver to = ranks::Deliver::Everyone);

/// The observation (spec.dim() floats into `out`) of `agent` in `world` given its own
/// position history (observe: the others are the world's active agents, the invisible
/// ones left out).
void observe_agent(const World& world, int agent, std::span<const HistoryPoint> history, const ObsSpec& spec,
                   float* out);

/// 1 + k max(0, cos θ), θ the angle between the velocities `a` and `b` (m/s); 1 when either
/// is zero. The weight of a pair's comfort and ttc terms: the contacts left in CrowdGAIL's
/// joint runs are mostly between agents walking the same way (docs/learning.md).
double same_direction_weight(Vec2 a, Vec2 b, double k);

/// SplitMix64 of (seed, k): independent streams per task and iteration.
std::uint64_t task_seed(std::uint64_t seed, std::uint64_t k);

/// The learned agents' recorded paths of `results` as one trajectory set.
TrajectorySet paths_to_trajectories(std::span<const TaskResult> results, bool with_group);

}  // namespace cg::learn
