#pragma once
// Trajectory files: one CSV row per agent per step, step 0 being the initial state.
//   episode,agent,step,t,x,y,vx,vy,goal_x,goal_y,radius[,group]
// Readers accept any column order, reject missing columns and non-numeric values with
// "FILE:LINE:COLUMN:" messages. Writers are atomic (temporary file, then rename).
#include <cstddef>
#include <map>
#include <span>
#include <string>
#include <vector>

#include "sim/vec2.h"

namespace cg {

/// The state of one agent at one control step.
struct TrajectoryPoint {
  int step = 0;    ///< control step index, 0 = initial state.
  double t = 0.0;  ///< s
  Vec2 position;   ///< m
  Vec2 velocity;   ///< m/s
};

/// One agent's path through one episode; points are sorted by step.
struct AgentTrajectory {
  int episode = 0;
  int agent = 0;
  Vec2 goal;            ///< m (the first row's goal).
  double radius = 0.3;  ///< m
  int group = -1;       ///< -1 when the file has no group column or the agent has none.
  std::vector<TrajectoryPoint> points;
};

/// All trajectories of a file, sorted by (episode, agent).
struct TrajectorySet {
  std::vector<AgentTrajectory> trajectories;
  bool has_group = false;  ///< write the optional group column.
  /// Episode id -> the step its recording ends at, for an episode cut from a longer recording
  /// (a window: its end, or the uncut recording's last step if that comes first). An episode
  /// without an entry is a whole recording and ends at its latest row (0 when none). Only
  /// in memory: a trajectory file holds rows, not this.
  std::map<int, int> end_steps;

  /// Distinct episode ids, ascending.
  std::vector<int> episodes() const;
  /// The trajectories of one episode, by agent id (pointers into `trajectories`).
  std::vector<const AgentTrajectory*> episode(int episode_id) const;
  /// Time between consecutive steps (s), from the first trajectory with two points; 0 if none.
  double time_step() const;
  /// The step episode `episode_id`'s recording ends at: its end_steps entry, else its latest row.
  int end_step(int episode_id) const;
};

/// The steps an agent of a recorded episode is in the world (docs/simulation.md, "Agents who
/// come and go"): it enters at its first row and leaves after its last, unless that row is at
/// the recording's end `end_step` (TrajectorySet::end_step: the recording stopped, not the
/// agent: it stays, holding its last position, as agents stopped at their goals do).
/// AgentDef::enter_step / exit_step.
struct Lifetime {
  int enter_step = 0;
  int exit_step = -1;  ///< -1: stays to the end.
};
/// Throws std::invalid_argument when `track` has no points.
Lifetime recorded_lifetime(const AgentTrajectory& track, int end_step);

/// Reads a trajectory CSV; throws InputError naming file, line and column.
TrajectorySet read_trajectory_csv(const std::string& path);
/// Parses CSV text (`path` only names it in messages).
TrajectorySet parse_trajectory_csv(const std::string& text, const std::string& path);
/// Writes atomically; numbers with enough digits to round-trip doubles. Rows are formatted on
/// `threads` threads, in pieces of whole episodes; the bytes do not depend on `threads`.
void write_trajectory_csv(const std::string& path, const TrajectorySet& set, int threads = 1);
std::string format_trajectory_csv(const TrajectorySet& set, int threads = 1);

}  // namespace cg
