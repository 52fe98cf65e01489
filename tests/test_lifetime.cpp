// Agents who come and go (docs/simulation.md): a replayed pedestrian exists only from its
// first to its last recorded step -- no body, no sensor reading, no audit entry, no
// trajectory row outside it -- and an evaluated agent appears at its own first step.
#include <doctest/doctest.h>

#include <cmath>
#include <vector>

#include "learning/demo_buffer.h"
#include "learning/rollout.h"
#include "sim/episode.h"
#include "sim/eval/baselines.h"
#include "sim/experts/experts.h"
#include "sim/world.h"
#include "recorded_track.h"

namespace {

using cg::AgentTrajectory;
using cg::TrajectorySet;
using cg::Vec2;

cg::Scene open_scene() {
  cg::Scene s;
  s.name = "lifetime";
  s.time_step = 0.25;
  s.time_limit = 10.0;
  return s;
}

using cg::test::track;

/// Agent 0 walks from (0,0) to (4,0) at 1 m/s over steps 0..16. Agent 1, the late
/// neighbour, stands at (1,0) -- on agent 0's path, which passes there at step 4 -- but only
/// from step 8 to 12: a ghost standing at its first position from step 0 would be hit.
/// Agent 2 walks alongside to the end (step 16), so the recording lasts 16 steps.
TrajectorySet late_neighbour_episode() {
  TrajectorySet set;
  set.trajectories.push_back(track(0, 0, 16, {0, 0}, {1, 0}));
  set.trajectories.push_back(track(1, 8, 12, {1, 0}, {0, 0}));
  set.trajectories.push_back(track(2, 0, 16, {0, 3}, {1, 0}));
  return set;
}

}  // namespace

TEST_CASE("recorded lifetimes: from the first row to the last, or to the end when the rows reach it") {
  const TrajectorySet set = late_neighbour_episode();
  const auto ep = set.episode(0);
  CHECK(cg::recorded_lifetime(ep, 0).enter_step == 0);
  CHECK(cg::recorded_lifetime(ep, 0).exit_step == -1);  // its rows reach the recording's end
  CHECK(cg::recorded_lifetime(ep, 1).enter_step == 8);
  CHECK(cg::recorded_lifetime(ep, 1).exit_step == 12);
  const auto defs = cg::replay_agents(ep);
  CHECK(defs[1].enter_step == 8);
  CHECK(defs[1].exit_step == 12);
}

TEST_CASE("the World: a late agent has no body and is sensed by no one before it enters, and leaves after its exit") {
  cg::Scene scene = open_scene();
  std::vector<cg::AgentDef> defs(2);
  defs[0].id = 0;
  defs[0].start = {0, 0};
  defs[0].goal = {4, 0};
  defs[0].controller = "orca";
  defs[1].id = 1;
  defs[1].start = {1, 0};  // on agent 0's straight path
  defs[1].goal = {1, 0};
  defs[1].controller = "idle";
  defs[1].enter_step = 8;
  defs[1].exit_step = 12;
  cg::World world(scene, defs);
  auto orca = cg::make_expert_controller("orca", scene);
  auto idle = cg::make_expert_controller("idle", scene);
  std::vector<cg::Controller*> controllers{orca.get(), idle.get()};
  std::vector<bool> active_at, present_at;
  const cg::EpisodeResult r = cg::run_world(world, controllers, 0, {}, [&](const cg::World& w, std::span<const Vec2>) {
    active_at.push_back(w.states()[1].active);
    present_at.push_back(w.states()[1].present);
    if (w.step_index() < 8) {
      // ORCA walks straight through where the pedestrian will stand: it sees nobody there.
      CHECK(std::abs(w.states()[0].position.y) < 1e-6);
    }
  });
  // hook after step k+1 -> index k
  for (int step = 1; step <= 16 && step <= static_cast<int>(active_at.size()); ++step) {
    CAPTURE(step);
    CHECK(present_at[step - 1] == (step >= 8 && step <= 12));
    CHECK(active_at[step - 1] == (step >= 8 && step < 12));
  }
  // Agent 0 passed (1,0) at step 4 at full speed: no contact, no audit event with agent 1.
  for (const cg::Contact& c : r.contacts) CHECK(c.step >= 8);
  for (const cg::AuditEvent& e : r.audit.collisions) CHECK(e.step >= 8);
  // Its rows are exactly steps 8..12.
  REQUIRE(r.trajectories[1].points.size() == 5);
  CHECK(r.trajectories[1].points.front().step == 8);
  CHECK(r.trajectories[1].points.back().step == 12);
}

TEST_CASE("evaluation among replayed people: a late neighbour is not a body, not in the audit, not in rows") {
  const cg::Scene scene = open_scene();
  const TrajectorySet demos = late_neighbour_episode();
  const cg::EvalReport rep =
      cg::evaluate_controller(scene, demos, "late.csv", "straight_line", cg::baseline_factory("straight_line"));
  // Agent 0 walks straight through (1,0) at step 4, before the neighbour is there: no collision.
  REQUIRE(rep.items.size() == 3);
  CHECK(rep.items[0].separation.collision_steps == 0);
  CHECK(rep.items[0].outcome == cg::Outcome::Success);
  // Agent 1 evaluated: its rollout starts at its own first step, 8.
  CHECK(rep.rollouts.trajectories[1].points.front().step == 8);
  CHECK(rep.items[1].ade < 1e-9);  // it stands on its goal from its first step
}

TEST_CASE("observations and demonstrations leave out a neighbour before its first row and after its last") {
  const TrajectorySet demos = late_neighbour_episode();
  const auto ep = demos.episode(0);
  const cg::learn::DemoAgentLookup info = [](int, int) { return cg::learn::DemoAgentInfo{}; };
  CHECK(cg::learn::others_at(ep, 0, 4, info).size() == 1);   // agent 2 only
  CHECK(cg::learn::others_at(ep, 0, 8, info).size() == 2);   // agent 1 entered
  CHECK(cg::learn::others_at(ep, 0, 12, info).size() == 2);  // its last row
  CHECK(cg::learn::others_at(ep, 0, 13, info).size() == 1);  // it left
  // The rollouts' observation: the World's active agents only.
  const cg::Scene scene = open_scene();
  cg::World world(scene, cg::replay_agents(ep));
  cg::learn::ObsSpec spec;
  spec.stage = 3;
  spec.window = 1;
  spec.neighbours = 2;
  spec.goal_relative = true;
  std::vector<float> obs(static_cast<size_t>(spec.dim()));
  const std::vector<cg::learn::HistoryPoint> history{{0.0, {0, 0}}};
  cg::learn::observe_agent(world, 0, history, spec, obs.data());
  // Stage 3 state: K neighbours' relative positions, nearest first, zero-padded: the second
  // slot is empty (agent 1 has not entered), the first holds agent 2 at (0, 3).
  const int nb = 0;  // neighbours are the state part's first rows in stage 3 without recurrence
  CHECK(obs[nb + 0] == doctest::Approx(0.0));
  CHECK(obs[nb + 1] == doctest::Approx(3.0));
  CHECK(obs[nb + 2] == 0.0f);
  CHECK(obs[nb + 3] == 0.0f);
}
