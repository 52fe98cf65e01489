#pragma once
// A recorded track for tests of replayed people (test_lifetime.cpp, test_people.cpp).
#include "sim/trajectory.h"

namespace cg::test {

/// Rows at steps first..last (dt s apart), from `from` moving at `v` (m/s), goal its last row.
inline AgentTrajectory track(int agent, int first, int last, Vec2 from, Vec2 v, double dt = 0.25) {
  AgentTrajectory a;
  a.episode = 0;
  a.agent = agent;
  a.radius = 0.3;
  for (int k = first; k <= last; ++k) a.points.push_back({k, k * dt, from + v * ((k - first) * dt), v});
  a.goal = a.points.back().position;
  return a;
}

}  // namespace cg::test
