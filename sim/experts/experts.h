#pragma once
// Controllers for the hand-crafted experts and for log replay. Each adapts a pure model
// (sim/experts/orca.h, sim/experts/social_force.h) or a recording to the Controller interface, so any mix
// of them can drive one World. One controller object serves one World at a time (it keeps
// scratch buffers); make one per thread.
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "sim/controller.h"
#include "sim/experts/orca.h"
#include "sim/scene.h"
#include "sim/trajectory.h"

namespace cg {

/// ORCA with CrowdNav's conventions: every active agent is a neighbour except invisible
/// ones; radius margin scene.orca.radius_margin (added by the solver); max speed v_pref;
/// preferred velocity goal - position clipped to 1 m/s; action = velocity / v_pref.
class OrcaController final : public Controller {
 public:
  /// Uses scene.orca and scene.obstacles; `scene` must outlive the controller.
  explicit OrcaController(const Scene& scene);
  void act(const World& world, std::span<const int> ids, std::span<Vec2> actions) override;

 private:
  OrcaSolver solver_;
  std::vector<OrcaAgent> view_;  ///< active agents as ORCA sees them.
  std::vector<int> view_of_;     ///< agent id -> index in view_, -1 when inactive.
  std::vector<int> query_;       ///< indices in view_ of the agents asked for.
  std::vector<Vec2> velocity_;   ///< m/s, ORCA's answer per query.
};

class SocialForceModel;

/// Social force (Helbing & Molnar 1995, PySocialForce form) with scene.social_force:
/// invisible agents exert no force on the others; action = new velocity / v_pref,
/// clipped to the unit disc (the model may ask for up to max_speed_factor * v_pref).
class SocialForceController final : public Controller {
 public:
  explicit SocialForceController(const Scene& scene);
  ~SocialForceController() override;
  void act(const World& world, std::span<const int> ids, std::span<Vec2> actions) override;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Drives kinematic "replay" agents along recorded paths: at step k it moves agent i to
/// the recording's point of step k + 1 (linear interpolation over missing steps; before
/// the first point it holds the first, after the last it holds the last).
class ReplayController final : public Controller {
 public:
  /// `paths` by agent id; paths[i] may be empty for agents it does not drive.
  explicit ReplayController(std::vector<AgentTrajectory> paths);
  /// Informational: the normalised velocity the replay will move at (World ignores it).
  void act(const World& world, std::span<const int> ids, std::span<Vec2> actions) override;
  /// Sets each agent's replay target for the coming step.
  void before_step(World& world, std::span<const int> ids) override;
  /// m: where agent `agent` is recorded at control step `step` (see the class comment).
  Vec2 position_at(int agent, int step) const;

 private:
  std::vector<AgentTrajectory> paths_;
};

/// Stands still: action (0, 0).
class IdleController final : public Controller {
 public:
  void act(const World& world, std::span<const int> ids, std::span<Vec2> actions) override;
};

/// "orca", "social_force" or "idle"; throws std::invalid_argument for other names.
std::unique_ptr<Controller> make_expert_controller(const std::string& name, const Scene& scene);

/// Agent definitions for log replay of one recorded episode: one "replay" agent per
/// trajectory, starting at its first point, present from its first to its last row unless
/// that row is at the recording's end `end_step` (recorded_lifetime, sim/trajectory.h; pass
/// TrajectorySet::end_step, which knows where a cut window's recording ends), goal and radius
/// from the recording, other fields from `defaults`. `episode` holds the trajectories of one
/// episode by agent id 0..n-1 (as TrajectorySet::episode returns them); throws InputError otherwise.
std::vector<AgentDef> replay_agents(std::span<const AgentTrajectory* const> episode, int end_step,
                                    const AgentDef& defaults = {});

}  // namespace cg
