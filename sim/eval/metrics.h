#pragma once
// Evaluation metrics on trajectories (docs/evaluation.md): pure functions of a rollout and
// the expert (demonstration) trajectory it imitates, plus aggregation over test cases.
//
//   ADE  = (1/T) sum_{k<T} |p_k - e_k|       over the expert's T steps; a rollout that
//                                           ends earlier holds its last position.
//   FDE  = |p_{T-1} - e_{T-1}|              at the expert's last step (same holding rule).
//   MSE  = (1/T) sum_{k<T} |p_k - e_k|^2    the "MSE" reading of ADE some papers use (m^2).
// Steps are matched by index in `points` (point k of the rollout against point k of the
// expert), so both trajectories must share one time step; eval checks that.
#include <limits>
#include <span>
#include <vector>

#include "sim/trajectory.h"

namespace cg {

/// Mean L2 distance (m) between rollout and expert over the expert's steps.
/// Throws std::invalid_argument when either trajectory has no points.
double average_displacement_error(const AgentTrajectory& rollout, const AgentTrajectory& expert);
/// L2 distance (m) at the expert's last step.
double final_displacement_error(const AgentTrajectory& rollout, const AgentTrajectory& expert);
/// Mean squared L2 distance (m^2) over the expert's steps.
double mean_squared_displacement(const AgentTrajectory& rollout, const AgentTrajectory& expert);

/// Sum of segment lengths (m) of a trajectory's positions; 0 for fewer than 2 points.
double path_length(const AgentTrajectory& traj);
/// path_length(rollout) / path_length(expert); NaN when the expert's path has length 0.
double path_length_ratio(const AgentTrajectory& rollout, const AgentTrajectory& expert);
/// s: time of the first point closer than `traj.radius` to `traj.goal` (the World's
/// reaching rule), or -1 if none.
double time_to_goal(const AgentTrajectory& traj);
/// The paper's success (CrowdGAIL, Table 1): the trajectory's last point is closer than
/// `radius` (m) to `goal` (m); collisions are not subtracted. False for no points.
bool final_position_at_goal(const AgentTrajectory& traj, Vec2 goal, double radius);

/// Closeness of one agent to the others along its trajectory. Conventions are those of
/// sim/audit.h: surface distance d = |p_a - p_b| - r_a - r_b; collision d < 0; comfort
/// violation 0 <= d < comfort distance.
struct SeparationStats {
  int steps = 0;            ///< the agent's points that were compared.
  int violation_steps = 0;  ///< steps with >= 1 pair at 0 <= d < comfort (as the audit).
  int collision_steps = 0;  ///< steps with d < 0 against some other agent.
  /// m: minimum surface distance over steps and others; +infinity when no other agent
  /// shared a step.
  double min_separation = std::numeric_limits<double>::infinity();
};
/// Compares `agent`'s point k with the point of each `other` that has the same `step`
/// number (others without such a point are absent at that step). comfort_distance in m.
SeparationStats separation(const AgentTrajectory& agent, std::span<const AgentTrajectory* const> others,
                           double comfort_distance);

/// How an evaluated episode ended for one agent (CrowdNav's order: a collision ends the
/// episode first; then success if the goal was reached within the limit; else timeout).
enum class Outcome { Success, Collision, Timeout };
const char* to_string(Outcome o);
/// reached: got within its radius of its goal at time reach_time (s) <= time_limit (s).
Outcome classify_outcome(bool collided, double reach_time, double time_limit);

/// All metrics of one evaluated (rollout, expert) pair.
struct TrajectoryMetrics {
  int episode = 0;
  int agent = 0;
  double ade = 0.0;                   ///< m
  double fde = 0.0;                   ///< m
  double mse = 0.0;                   ///< m^2
  double path_length_ratio = 0.0;     ///< rollout / expert path length, NaN if undefined.
  double time_to_goal = -1.0;         ///< s, -1 if the goal was never reached.
  double expert_time_to_goal = -1.0;  ///< s, the expert's, for comparison.
  Outcome outcome = Outcome::Timeout;
  bool goal_reached = false;  ///< final_position_at_goal: the paper's success, collisions not subtracted.
  SeparationStats separation;
};

/// Mean and standard deviation of finite values (NaNs are skipped and counted apart).
struct MeanStd {
  double mean = std::numeric_limits<double>::quiet_NaN();
  /// POPULATION standard deviation, sqrt((1/n) sum (x - mean)^2): the spread of the
  /// test cases themselves, not an estimate for a larger population.
  double std = std::numeric_limits<double>::quiet_NaN();
  int n = 0;        ///< finite values used.
  int skipped = 0;  ///< non-finite values left out.
};
/// Two-pass (numerically stable) mean and population std in a fixed order.
MeanStd mean_std(std::span<const double> values);

/// Aggregate over evaluated trajectories.
struct MetricsSummary {
  int episodes = 0;  ///< distinct episode ids.
  int trajectories = 0;
  double success_rate = 0.0, collision_rate = 0.0, timeout_rate = 0.0;  ///< fractions of trajectories.
  /// Fraction of trajectories whose final position is at the goal (the paper's success
  /// definition, collisions not subtracted); success_rate is ours (goal reached, no collision).
  double goal_reach_rate = 0.0;
  MeanStd ade, fde, mse;                                                ///< m, m, m^2
  MeanStd path_length_ratio;                                            ///< unitless
  MeanStd time_to_goal;                                                 ///< s, over successful trajectories only.
  /// steps with a comfort violation / steps, summed over all trajectories (step-weighted).
  double comfort_violation_step_rate = 0.0;
  /// m: minimum surface distance over all trajectories (+infinity if none had company).
  double min_separation = std::numeric_limits<double>::infinity();
  MeanStd min_separation_per_trajectory;  ///< m, mean of per-trajectory minima (finite ones).
};
MetricsSummary summarize(std::span<const TrajectoryMetrics> items);

}  // namespace cg
