#pragma once
// The mutable state of one episode (MuJoCo's mjData beside the Scene's mjModel). A step has
// two halves: controllers observe the World and choose actions, then World::step integrates
// them. scene.physics chooses how (docs/simulation.md):
//  - box2d: Box2D bodies for agents and walls, `scene.substeps` substeps per step, contacts
//    resolved, so bodies never pass through each other or walls;
//  - kinematic: CrowdNav's model, x += v * dt in double; bodies pass through each other and
//    through walls (the audit detects it), no contact forces.
// Box2D's shapes are the true ones (agent radius, obstacle surface, no skin): a contact
// Box2D resolves is a true overlap (its linear slop, 0.005 m, keeps touching bodies that
// deep), and the World records each one (World::contacts, docs/simulation.md).
#include <memory>
#include <span>
#include <vector>

#include "sim/scene.h"
#include "sim/vec2.h"

namespace cg {

/// What moves: one agent's state during an episode.
/// One pair in contact during one control step: their true shapes overlapped (surface
/// distance < 0) at the end of at least one Box2D substep of it.
struct Contact {
  int step = 0;      ///< the control step (1 = the first World::step) it happened in.
  double t = 0.0;    ///< s: end of the first substep of that step with the overlap.
  int a = 0;         ///< agent id; the smaller id of an agent-agent pair.
  int b = 0;         ///< agent id (> a), or obstacle_code(k) < 0 for obstacle k.
  double depth = 0;  ///< m (> 0): deepest overlap over the step's substeps.

  bool with_obstacle() const { return b < 0; }
  bool operator==(const Contact&) const = default;
};

struct AgentState {
  Vec2 position;           ///< m
  Vec2 velocity;           ///< m/s, as integrated by Box2D during the last step.
  /// In the world now: a body, sensed by the others' controllers. False before its
  /// AgentDef::enter_step and once it has left (its goal under on_goal = remove, or its exit_step).
  bool active = true;
  /// Has a row at this step (trajectory files, the audit): active, or it left at the end of
  /// this very step (its last row). False before it enters and from the step after it left.
  bool present = true;
  bool reached = false;    ///< reached its goal (within its radius) at least once.
  double reach_time = -1;  ///< s: first time it reached the goal, -1 if never.
};

/// Why the robot's episode ended under EpisodeEnd::CrowdNavRobot (CrowdNav's `info`).
enum class CrowdNavEnd { None, Timeout, Collision, ReachGoal };

class World {
 public:
  /// box2d physics: builds the Box2D world, a dynamic circle body per agent (kinematic for
  /// "replay" agents), static bodies for the scene's obstacles. kinematic physics: no bodies.
  /// `scene` must outlive the World. Throws InputError when scene.episode_end is
  /// crowdnav_robot and `agents` does not hold exactly one agent with role "robot".
  World(const Scene& scene, std::vector<AgentDef> agents);
  ~World();
  World(World&&) noexcept;
  World& operator=(World&&) noexcept;

  const Scene& scene() const;
  const std::vector<AgentDef>& agents() const;
  const std::vector<AgentState>& states() const;
  int num_agents() const;
  double time() const;     ///< s since the start of the episode.
  int step_index() const;  ///< control steps taken.

  /// One control step. actions[i] is agent i's normalised velocity: scaled by its
  /// v_pref and clipped to the unit disc (kinematic: a disc of radius 1.05, so RVO2's float
  /// velocities, up to 0.53% past max speed, pass unchanged), held for scene.time_step seconds.
  /// Inactive agents and agents that stopped at their goal ignore their action.
  /// Under EpisodeEnd::CrowdNavRobot the robot's end test runs first, on the state before
  /// the move (see crowdnav_end()); the agents move on that last step too, as in CrowdNav.
  void step(std::span<const Vec2> actions);
  /// Moves a kinematic ("replay") agent so that it is at `position` (m) at the end of the
  /// next step(); its action in step() is ignored.
  void set_replay_target(int agent, Vec2 position);
  /// Every contact so far, one per (pair, step), ordered by step, then a, then b (agents
  /// before obstacles). Found after every substep from Box2D's contact list (pairs with a
  /// dynamic body) and, for bodies Box2D does not collide with each other (kinematic agents:
  /// replayed, or stopped at their goal; and those against walls), by an AABB query;
  /// depths are exact, in double, from the positions Box2D reports.
  const std::vector<Contact>& contacts() const;
  /// True when every agent is done (reached with on_goal stop/remove, or inactive) or
  /// time() >= scene.time_limit.
  /// True when time() >= scene.time_limit, or (all_agents) every agent is done (reached
  /// with on_goal stop/remove, or inactive), or (crowdnav_robot) the robot's episode ended.
  bool done() const;
  /// EpisodeEnd::CrowdNavRobot: how the robot's episode ended, None while it runs. CrowdNav's
  /// CrowdSim.step order, tested before the agents move at each step: Timeout when
  /// time() >= time_limit - 1 s; else Collision when some other agent's disc, moving for one
  /// step at its current velocity relative to the robot's commanded one, comes closer than the
  /// sum of radii to the robot's; else ReachGoal when the robot's end position x + v dt lies
  /// within its radius of its goal. The episode ends at that step (time() after it).
  CrowdNavEnd crowdnav_end() const;
  /// Index of the agent with role "robot", -1 when there is none.
  int robot() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cg
