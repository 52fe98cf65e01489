// Evaluation metrics: displacement errors, path length, time to goal, separation, and
// their aggregation (definitions in metrics.h and docs/evaluation.md).
#include "sim/eval/metrics.h"

#include <cmath>
#include <set>
#include <stdexcept>

namespace cg {
namespace {

void require_points(const AgentTrajectory& rollout, const AgentTrajectory& expert) {
  if (rollout.points.empty() || expert.points.empty())
    throw std::invalid_argument("metrics: rollout and expert trajectories need at least one point");
}

/// Rollout position matched with expert point k: the rollout's point k, or its last one.
Vec2 held_position(const AgentTrajectory& rollout, std::size_t k) {
  return k < rollout.points.size() ? rollout.points[k].position : rollout.points.back().position;
}

}  // namespace

double average_displacement_error(const AgentTrajectory& rollout, const AgentTrajectory& expert) {
  require_points(rollout, expert);
  double sum = 0.0;
  for (std::size_t k = 0; k < expert.points.size(); ++k)
    sum += norm(held_position(rollout, k) - expert.points[k].position);
  return sum / static_cast<double>(expert.points.size());
}

double final_displacement_error(const AgentTrajectory& rollout, const AgentTrajectory& expert) {
  require_points(rollout, expert);
  const std::size_t last = expert.points.size() - 1;
  return norm(held_position(rollout, last) - expert.points[last].position);
}

double mean_squared_displacement(const AgentTrajectory& rollout, const AgentTrajectory& expert) {
  require_points(rollout, expert);
  double sum = 0.0;
  for (std::size_t k = 0; k < expert.points.size(); ++k)
    sum += norm_sq(held_position(rollout, k) - expert.points[k].position);
  return sum / static_cast<double>(expert.points.size());
}

double path_length(const AgentTrajectory& traj) {
  double len = 0.0;
  for (std::size_t k = 1; k < traj.points.size(); ++k)
    len += norm(traj.points[k].position - traj.points[k - 1].position);
  return len;
}

double path_length_ratio(const AgentTrajectory& rollout, const AgentTrajectory& expert) {
  const double e = path_length(expert);
  if (!(e > 0.0)) return std::numeric_limits<double>::quiet_NaN();
  return path_length(rollout) / e;
}

double time_to_goal(const AgentTrajectory& traj) {
  for (const auto& p : traj.points)
    if (norm(p.position - traj.goal) < traj.radius) return p.t;  // the World's (CrowdNav's) rule
  return -1.0;
}

bool final_position_at_goal(const AgentTrajectory& traj, Vec2 goal, double radius) {
  return !traj.points.empty() && norm(traj.points.back().position - goal) < radius;
}

SeparationStats separation(const AgentTrajectory& agent, std::span<const AgentTrajectory* const> others,
                           double comfort_distance) {
  SeparationStats s;
  // Each other's points are sorted by step: walk them with one cursor per other.
  std::vector<std::size_t> cursor(others.size(), 0);
  for (const auto& p : agent.points) {
    ++s.steps;
    bool violation = false, collision = false;
    for (std::size_t j = 0; j < others.size(); ++j) {
      const auto& pts = others[j]->points;
      std::size_t& c = cursor[j];
      while (c < pts.size() && pts[c].step < p.step) ++c;
      if (c >= pts.size() || pts[c].step != p.step) continue;
      const double d = norm(p.position - pts[c].position) - agent.radius - others[j]->radius;
      if (d < s.min_separation) s.min_separation = d;
      if (d < 0.0) collision = true;
      else if (d < comfort_distance) violation = true;
    }
    if (collision) ++s.collision_steps;
    if (violation) ++s.violation_steps;
  }
  return s;
}

const char* to_string(Outcome o) {
  switch (o) {
    case Outcome::Success: return "success";
    case Outcome::Collision: return "collision";
    case Outcome::Timeout: return "timeout";
  }
  return "?";
}

Outcome classify_outcome(bool collided, double reach_time, double time_limit) {
  if (collided) return Outcome::Collision;
  if (reach_time >= 0.0 && reach_time <= time_limit) return Outcome::Success;
  return Outcome::Timeout;
}

MeanStd mean_std(std::span<const double> values) {
  MeanStd r;
  double sum = 0.0;
  for (double v : values) {
    if (std::isfinite(v)) {
      sum += v;
      ++r.n;
    } else {
      ++r.skipped;
    }
  }
  if (r.n == 0) return r;
  r.mean = sum / r.n;
  double ss = 0.0;
  for (double v : values)
    if (std::isfinite(v)) ss += (v - r.mean) * (v - r.mean);
  r.std = std::sqrt(ss / r.n);
  return r;
}

MetricsSummary summarize(std::span<const TrajectoryMetrics> items) {
  MetricsSummary s;
  s.trajectories = static_cast<int>(items.size());
  if (items.empty()) return s;
  std::set<int> episodes;
  std::vector<double> ade, fde, mse, plr, ttg, minsep;
  int success = 0, collision = 0, timeout = 0, goal_reached = 0;
  long steps = 0, violation_steps = 0;
  for (const auto& m : items) {
    episodes.insert(m.episode);
    ade.push_back(m.ade);
    fde.push_back(m.fde);
    mse.push_back(m.mse);
    plr.push_back(m.path_length_ratio);
    goal_reached += m.goal_reached ? 1 : 0;
    switch (m.outcome) {
      case Outcome::Success:
        ++success;
        ttg.push_back(m.time_to_goal);
        break;
      case Outcome::Collision: ++collision; break;
      case Outcome::Timeout: ++timeout; break;
    }
    steps += m.separation.steps;
    violation_steps += m.separation.violation_steps;
    if (m.separation.min_separation < s.min_separation) s.min_separation = m.separation.min_separation;
    minsep.push_back(m.separation.min_separation);
  }
  const double n = static_cast<double>(items.size());
  s.episodes = static_cast<int>(episodes.size());
  s.success_rate = success / n;
  s.collision_rate = collision / n;
  s.timeout_rate = timeout / n;
  s.goal_reach_rate = goal_reached / n;
  s.ade = mean_std(ade);
  s.fde = mean_std(fde);
  s.mse = mean_std(mse);
  s.path_length_ratio = mean_std(plr);
  s.time_to_goal = mean_std(ttg);
  s.comfort_violation_step_rate = steps > 0 ? static_cast<double>(violation_steps) / steps : 0.0;
  s.min_separation_per_trajectory = mean_std(minsep);
  return s;
}

}  // namespace cg
