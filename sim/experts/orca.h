#pragma once
// ORCA: Optimal Reciprocal Collision Avoidance (van den Berg, Guy, Lin, Manocha, "Reciprocal
// n-body collision avoidance", ISRR 2011), structured as the RVO2 library does it, as a pure
// function: agents in, new velocities out. The caller (an ORCA controller) integrates them.
// In double by default; OrcaParams::float_arithmetic runs the agent half-planes and linear
// programs in float, as RVO2 (and so CrowdNav) does.
//
// Radii: OrcaAgent::radius is the agent's physical radius (m). The solver itself adds
// OrcaParams::radius_margin (CrowdNav: radius + 0.01) to every agent's radius, for the
// agent-agent and the agent-obstacle constraints alike. Callers must NOT add it again.
#include <memory>
#include <span>

#include "sim/experts/expert_params.h"
#include "sim/scene.h"
#include "sim/vec2.h"

namespace cg {

/// One agent as ORCA sees it.
struct OrcaAgent {
  Vec2 position;           ///< m
  Vec2 velocity;           ///< m/s: current velocity (the reciprocity assumption uses it).
  Vec2 pref_velocity;      ///< m/s: preferred velocity, see orca_pref_velocity().
  double radius = 0.3;     ///< m: physical radius (radius_margin is added inside).
  double max_speed = 1.0;  ///< m/s: the new velocity lies within this disc (CrowdNav: v_pref).
  bool visible = true;     ///< false: the other agents ignore it (it still avoids them).
  bool stopped = false;    ///< it will not move again (OrcaParams::stopped_as_obstacle).
};

/// CrowdNav's preferred velocity (m/s): goal - position, clipped to length `max_length`
/// (CrowdNav uses 1 m/s whatever v_pref is), so agents slow down in the last metre.
inline Vec2 orca_pref_velocity(Vec2 position, Vec2 goal, double max_length = 1.0) {
  return clip_length(goal - position, max_length);
}

class OrcaSolver {
 public:
  /// Builds the obstacle data once: every Segment becomes a two-sided 2-vertex obstacle,
  /// every Box/Polygon a closed convex polygon (clockwise input is reversed to CCW), and an
  /// edge grid for exact range queries. Throws InputError (at the obstacle's `where`) for
  /// fewer than 2 vertices, non-finite coordinates or zero-length edges, and for invalid
  /// params (non-positive horizons, negative distances or neighbour counts).
  OrcaSolver(const OrcaParams& params, std::span<const Obstacle> obstacles);
  ~OrcaSolver();
  OrcaSolver(OrcaSolver&&) noexcept;
  OrcaSolver& operator=(OrcaSolver&&) noexcept;

  const OrcaParams& params() const;

  /// New velocities (m/s) for the agents `ids` (indices into `agents`): out[k] is agent
  /// ids[k]'s. Every visible agent is a neighbour of the others (reciprocal avoidance);
  /// invisible agents avoid the visible ones but are ignored by everyone. `time_step` (s)
  /// is the control step, used when agents already overlap (the collision case).
  /// Builds an agent k-d tree per call (O(n log n)); const and thread-safe.
  /// Preconditions (asserted): out.size() == ids.size(), ids within agents, time_step > 0.
  void compute(std::span<const OrcaAgent> agents, std::span<const int> ids, double time_step,
               std::span<Vec2> out) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cg
