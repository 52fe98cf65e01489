#pragma once
// Parameters of the hand-crafted experts, as they appear in a scene's [orca] and
// [social_force] tables. Defaults are CrowdNav's (ORCA) and PySocialForce's (social force).

namespace cg {

/// ORCA (van den Berg et al. 2011), CrowdNav's configuration by default.
struct OrcaParams {
  double neighbor_dist = 10.0;     ///< m: agents farther than this are ignored.
  int max_neighbors = 10;          ///< nearest agents considered.
  double time_horizon = 5.0;       ///< s: horizon for agent-agent avoidance.
  double time_horizon_obst = 5.0;  ///< s: horizon for agent-obstacle avoidance.
  double radius_margin = 0.01;     ///< m: added to every radius (CrowdNav: radius + 0.01).
  /// A neighbour that will not move (OrcaAgent::stopped: at its goal with on_goal = "stop",
  /// or idle) is avoided as a static obstacle is: velocity 0 and the agent takes the whole
  /// correction u, not half (Eq. 5 assumes the other takes its half, which a stopped agent
  /// does not). false: RVO2's rule, half of u against everyone (CrowdNav mode).
  bool stopped_as_obstacle = true;
  /// Solve in float as RVO2 does (its Vector2 is float): positions, velocities and radii are
  /// rounded to float and every agent operation and linear program runs in float. false: double.
  bool float_arithmetic = false;
  /// Length (m/s) the preferred velocity goal - position is clipped to: false = 1 m/s whatever
  /// v_pref (CrowdNav's), true = the agent's v_pref (the goal protocol's real pedestrians, who
  /// walk at their own observed speed). Not a scene key.
  bool pref_speed_is_v_pref = false;
};

/// Social force (Helbing & Molnar 1995) in PySocialForce / libpedsim form.
struct SocialForceParams {
  double relaxation_time = 0.5;   ///< s: tau, how fast the desired velocity is reached.
  double agent_strength = 2.1;    ///< m^2/s^2: V0 of the agent repulsive potential.
  double agent_range = 0.3;       ///< m: sigma of the agent repulsive potential.
  double wall_strength = 10.0;    ///< m^2/s^2: U0 of the obstacle repulsive potential.
  double wall_range = 0.2;        ///< m: R of the obstacle repulsive potential.
  double fov_degrees = 200.0;     ///< full field-of-view angle, degrees.
  double fov_weight = 0.5;        ///< weight of forces from outside the field of view.
  double max_speed_factor = 1.3;  ///< speed is clipped to this multiple of v_pref.
  // Added with sim/experts/social_force.h (PySocialForce default.toml values unless noted):
  double agent_factor = 1.5;   ///< ped_repulsive_force.factor: multiplies the agent force.
  double wall_factor = 3.0;    ///< space_repulsive_force.factor: multiplies the obstacle force.
  double neighbor_dist = 5.0;  ///< m: agents/obstacles farther are ignored (force < 1e-5 m/s^2 there; ours).
  double slowdown_distance =
      1.0;                       ///< m: desired speed ramps down to 0 within this distance of the goal (ours; 0 = off).
  double group_coherence = 2.0;  ///< m/s^2: group_coherence_force.factor (pull to the group centre).
  double group_repulsion = 1.0;  ///< 1/s^2: group_repulsive_force.factor.
  double group_repulsion_range = 0.5;  ///< m: group_repulsive_force.threshold.
};

}  // namespace cg
