#pragma once
// The episode loop of run_world (sim/episode.cpp) driven one step at a time from outside:
// the core of the Python module's Env, VecEnv and ParallelEnv (docs/python.md). The scene's
// own controllers drive every agent not in `controlled`; the caller's actions drive the
// others. With controlled = {} a StepEnv episode is bit-identical to run_episode's for the
// same scene and seed (same World, same controllers, same order of calls).
//
// Observations, per controlled agent (float32):
//   Learner   the learner's layout of `spec` (learning/observation.h, observe_agent): dim
//   CrowdNav  CrowdNav's joint state, one row per other visible agent in id order (14 numbers):
//             the agent's full state  px, py, vx, vy, radius, gx, gy, v_pref, theta
//             the other's observable  px, py, vx, vy, radius
//             (m, m/s, rad; theta = the direction from start to goal, which CrowdNav's
//             holonomic robot keeps: pi/2 for its (0,-4) -> (0,4))
// Actions (normalised velocity, velocity / v_pref; World::step clips to the unit disc):
//   Learner   in the observation's frame (the goal frame when spec.goal_frame), clipped to
//             the unit disc and rotated back, exactly as learn::run_task does;
//   CrowdNav  in the world frame (CrowdNav's ActionXY / v_pref).
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "learning/observation.h"
#include "sim/audit.h"
#include "sim/controller.h"
#include "sim/scene.h"
#include "sim/world.h"

namespace cg::python {

enum class ObsLayout { Learner, CrowdNav };

struct EnvConfig {
  std::vector<int> controlled;  ///< agent ids the caller drives, in action order.
  ObsLayout layout = ObsLayout::Learner;
  learn::ObsSpec spec;                     ///< the Learner layout.
  bool audit = true;                       ///< FCL audit every step (collision and comfort events).
  std::optional<double> comfort_override;  ///< m: the audit's comfort distance for every agent.
  /// Runs the scene's orca/social_force/policy agents with this expert ("orca",
  /// "social_force"; EpisodeOptions::expert_override); empty: their own.
  std::string expert_override;
  // Learner layout: the environment's part of learn::run_task's penalty (the discriminator's
  // reward comes on top): reward = -(comfort_coef * depth per violation + collision_penalty).
  double learner_comfort_coef = 0.0;
  double learner_collision_penalty = 0.0;
  // CrowdNav layout: CrowdNav's reward (crowd_sim.py, env.config defaults).
  double success_reward = 1.0;
  double collision_penalty = -0.25;
  double discomfort_dist = 0.2;  ///< m
  double discomfort_penalty_factor = 0.5;
};

/// What one step did.
struct StepOutcome {
  std::vector<double> rewards;         ///< per controlled agent.
  std::vector<char> agent_done;        ///< per controlled agent: its own episode is over.
  bool terminated = false;             ///< the episode ended before its time limit.
  bool truncated = false;              ///< the time limit ended it.
  std::vector<AuditEvent> collisions;  ///< this step's audit collisions.
  std::vector<AuditEvent> comfort;     ///< this step's audit comfort violations.
  std::vector<Contact> contacts;       ///< this step's World contacts.
};

class StepEnv {
 public:
  /// Checks the configuration (throws std::invalid_argument); reset() builds the first episode.
  StepEnv(std::shared_ptr<const Scene> scene, EnvConfig config);
  ~StepEnv();
  StepEnv(StepEnv&&) noexcept;
  StepEnv& operator=(StepEnv&&) noexcept;

  /// Starts the episode with scene seed `seed` (resolve_agents). Throws InputError or
  /// std::invalid_argument when the episode cannot be driven as configured.
  void reset(std::uint64_t seed);
  /// One control step. actions: one per controlled agent (see the layouts above); throws
  /// std::invalid_argument on a non-finite action, std::logic_error before reset() or after
  /// the episode ended.
  void step(std::span<const Vec2> actions, StepOutcome& out);

  /// Shape of one controlled agent's observation: {dim} or {others, 14}. Fixed by the first
  /// reset (later episodes must have the same shape).
  const std::vector<int>& obs_shape() const { return obs_shape_; }
  int obs_size() const;  ///< floats per controlled agent.
  /// Writes controlled.size() x obs_size() floats.
  void observe(std::span<float> out) const;

  const Scene& scene() const { return *scene_; }
  const EnvConfig& config() const { return config_; }
  bool started() const;
  bool episode_over() const { return over_; }
  const World& world() const;  ///< throws std::logic_error before reset().
  std::uint64_t seed() const { return seed_; }
  /// The current episode's audit so far.
  const AuditReport& audit() const { return report_; }

 private:
  struct Impl;
  std::shared_ptr<const Scene> scene_;
  EnvConfig config_;
  std::unique_ptr<Impl> impl_;
  std::vector<int> obs_shape_;
  std::uint64_t seed_ = 0;
  bool over_ = false;
  AuditReport report_;
};

/// CrowdNav's CrowdSim.step discomfort distance dmin (m) of agent `a` about to move at
/// `command` (m/s): over the other active agents, the closest approach of their motion
/// relative to it during one step, from their current velocity, minus both radii.
double crowdnav_dmin(const World& world, int a, Vec2 command);

}  // namespace cg::python
