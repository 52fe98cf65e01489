#pragma once
// Social force model (Helbing & Molnar 1995, Phys. Rev. E 51:4282) in the form PySocialForce
// (yuxiang-gao) and libpedsim use, as a pure function: agents in, desired velocities out.
//   dv_a/dt = F_goal + sum_b w(e_a, -f_ab) f_ab + sum_B f_aB + F_group          (HM95 Eq. 7)
//   F_goal  = (v_pref e_a - v_a) / tau                                             (Eq. 2)
//   f_ab    = -grad_r V0 exp(-b/sigma), 2b = sqrt((|r|+|r - s|)^2 - |s|^2),        (Eq. 3-4)
//             r = r_a - r_b, s = dt |v_b| e_b
//   f_aB    = -grad_r U0 exp(-|r_aB|/R), r_aB = r_a - nearest point of obstacle B  (Eq. 5)
//   w       = 1 inside the field of view (2 phi = fov_degrees), fov_weight outside (Eq. 8)
// New velocity = v + F dt, clipped to max_speed_factor * v_pref. Details: docs/experts.md.
#include <memory>
#include <span>

#include "sim/experts/expert_params.h"
#include "sim/scene.h"
#include "sim/vec2.h"

namespace cg {

/// One agent as the social force model sees it.
struct SocialForceAgent {
  Vec2 position;        ///< m
  Vec2 velocity;        ///< m/s
  Vec2 goal;            ///< m
  double radius = 0.3;  ///< m (unused by the forces, as in PySocialForce; kept for callers)
  double v_pref = 1.0;  ///< m/s: desired speed (PySocialForce's initial speed)
  bool visible = true;  ///< false: the others ignore it (it still reacts to them)
  int group = -1;       ///< agents sharing a group id >= 0 keep together; -1 for none
};

/// The forces (m/s^2, i.e. per unit mass) acting on one agent, term by term.
struct SocialForces {
  Vec2 goal;       ///< F_goal: relaxation toward the desired velocity
  Vec2 agents;     ///< sum of FOV-weighted agent repulsions, times agent_factor
  Vec2 obstacles;  ///< sum of obstacle repulsions, times wall_factor
  Vec2 group;      ///< group coherence + group repulsion
  Vec2 total() const { return goal + agents + obstacles + group; }
};

class SocialForceModel {
 public:
  /// Copies the obstacles (a Segment is its 2 end points, a Box/Polygon a closed polygon).
  /// Throws InputError at an obstacle's `where` for bad vertex lists, and for non-finite or
  /// out-of-range params (tau, ranges > 0; strengths, factors, distances >= 0).
  SocialForceModel(const SocialForceParams& params, std::span<const Obstacle> obstacles);
  ~SocialForceModel();
  SocialForceModel(SocialForceModel&&) noexcept;
  SocialForceModel& operator=(SocialForceModel&&) noexcept;

  const SocialForceParams& params() const;

  /// New desired velocities (m/s) for agents `ids`: out[k] = v + F dt for agent ids[k],
  /// clipped to max_speed_factor * v_pref. Only visible agents (other than itself) repel an
  /// agent; `time_step` (s) is dt, also the look-ahead of the elliptical potential (s above).
  /// Builds a neighbour grid per call; const and thread-safe.
  void compute(std::span<const SocialForceAgent> agents, std::span<const int> ids, double time_step,
               std::span<Vec2> out) const;

  /// The forces on agent `id` (m/s^2), as compute() uses them (brute-force neighbour loop).
  SocialForces forces(std::span<const SocialForceAgent> agents, int id, double time_step) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cg
