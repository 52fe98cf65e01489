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
#include "sim/eval/goal_protocol.h"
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

/// A stage-3 observation of the K nearest neighbours' relative positions, without recurrence.
cg::learn::ObsSpec neighbour_spec(int k) {
  cg::learn::ObsSpec spec;
  spec.stage = 3;
  spec.window = 1;
  spec.neighbours = k;
  spec.goal_relative = true;
  return spec;
}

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
  REQUIRE(set.end_step(0) == 16);  // a whole recording ends at its latest row
  CHECK(cg::recorded_lifetime(*ep[0], set.end_step(0)).enter_step == 0);
  CHECK(cg::recorded_lifetime(*ep[0], set.end_step(0)).exit_step == -1);  // its rows reach the recording's end
  CHECK(cg::recorded_lifetime(*ep[1], set.end_step(0)).enter_step == 8);
  CHECK(cg::recorded_lifetime(*ep[1], set.end_step(0)).exit_step == 12);
  const auto defs = cg::replay_agents(ep, set.end_step(0));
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
  CHECK(cg::learn::others_at(ep, demos.end_step(0), 0, 4, info).size() == 1);   // agent 2 only
  CHECK(cg::learn::others_at(ep, demos.end_step(0), 0, 8, info).size() == 2);   // agent 1 entered
  CHECK(cg::learn::others_at(ep, demos.end_step(0), 0, 12, info).size() == 2);  // its last row
  CHECK(cg::learn::others_at(ep, demos.end_step(0), 0, 13, info).size() == 1);  // it left
  // The rollouts' observation: the World's active agents only.
  const cg::Scene scene = open_scene();
  cg::World world(scene, cg::replay_agents(ep, demos.end_step(0)));
  const cg::learn::ObsSpec spec = neighbour_spec(2);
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

// ---------------------------------------------------------------- cut windows

namespace {

constexpr double kAnnotation = 0.4;  // s between ETH/UCY annotations

/// One imported file (episode 0, steps of 0.4 s). Agent 0, the evaluated pedestrian, walks
/// (0,0) -> (7.6,0) at 1 m/s over steps 0..19: its goal case simulates from step 7 with a window
/// [7, 29] (max_steps 22 = ceil(1.5 x 19) - 7). Agent 1 stands on agent 0's goal from step 10 to
/// step 24 (local 3..17): after agent 0's real end (step 19) and before the window's (29), the
/// last person of the window to leave. Agent 2, far off, has rows at steps 31..40 only: the
/// file lasts to step 40, past the window, and agent 2 is not in it.
TrajectorySet window_recording() {
  TrajectorySet set;
  set.trajectories.push_back(track(0, 0, 19, {0, 0}, {1, 0}, kAnnotation));
  set.trajectories.push_back(track(1, 10, 24, {7.6, 0}, {0, 0}, kAnnotation));
  set.trajectories.push_back(track(2, 31, 40, {50, 50}, {0, 0}, kAnnotation));
  return set;
}

const cg::GoalCase& only_case(const std::vector<cg::GoalCase>& cases) {
  REQUIRE(cases.size() == 1);
  return cases.front();
}

}  // namespace

TEST_CASE("a cut window: a neighbour whose rows end inside it leaves, though nobody's rows reach the window's end") {
  const std::vector<cg::GoalCase> cases = cg::goal_cases(window_recording(), {});
  const cg::GoalCase& c = only_case(cases);
  REQUIRE(c.start_step == 7);
  REQUIRE(c.max_steps == 22);
  REQUIRE(c.local.trajectories.size() == 2);  // the pedestrian and agent 1 (agent 2 is outside the window)
  CHECK(c.local.end_step(0) == 22);           // the window's end, not the latest row (local 17)
  const auto episode = c.local.episode(0);
  const std::vector<cg::AgentDef> defs = cg::replay_agents(episode, c.local.end_step(0));
  CHECK(defs[1].enter_step == 3);
  CHECK(defs[1].exit_step == 17);  // before the fix: -1, standing on the goal to local step 22

  // The rule's rollout: the straight line is held off its goal by agent 1's body until agent 1
  // leaves (local 17), then arrives; a person frozen on the goal would hold it off to the end.
  const cg::AgentTrajectory sim = cg::run_goal_rule(cg::goal_scene(), c, "straight_line");
  const cg::GoalMetrics m = cg::score_goal_case(c, sim);
  CHECK(m.arrived);
  CHECK(sim.points.back().step > 17);
  CHECK(sim.points.back().step < c.max_steps);

  // The same World as the rule's, audited, the pedestrian walking straight: agent 1 is a body,
  // an audit entry and a neighbour in the observation up to its last row, none of them after.
  cg::Scene scene = cg::goal_scene();
  scene.time_limit = c.max_steps * scene.time_step;
  std::vector<cg::AgentDef> world_defs = defs;
  world_defs[0].controller = "policy";
  world_defs[0].v_pref = c.v_pref;
  world_defs[0].on_goal = cg::OnGoal::Stop;  // it stays, so that it is there to meet a frozen person
  world_defs[0].exit_step = -1;
  std::vector<AgentTrajectory> paths;
  for (const AgentTrajectory* t : episode) paths.push_back(*t);
  paths[0] = AgentTrajectory{};
  cg::ReplayController replay(std::move(paths));
  cg::StraightLineController straight;
  std::vector<cg::Controller*> controllers{&straight, &replay};
  cg::World world(scene, world_defs);
  const cg::learn::ObsSpec spec = neighbour_spec(1);
  std::vector<float> obs(static_cast<size_t>(spec.dim()));
  int seen_after = 0, seen_before = 0;
  const cg::EpisodeResult r = cg::run_world(world, controllers, 0, {}, [&](const cg::World& w, std::span<const Vec2>) {
    const int step = w.step_index();
    CAPTURE(step);
    CHECK(w.states()[1].active == (step >= 3 && step < 17));
    CHECK(w.states()[1].present == (step >= 3 && step <= 17));
    const std::vector<cg::learn::HistoryPoint> history{{0.0, w.states()[0].position}};
    cg::learn::observe_agent(w, 0, history, spec, obs.data());
    const bool sees = obs[0] != 0.0f || obs[1] != 0.0f;  // the neighbour slot (zero-padded when empty)
    (step > 17 ? seen_after : seen_before) += sees;
  });
  CHECK(r.trajectories[1].points.back().step == 17);  // no rows after its last
  CHECK(seen_before > 0);
  CHECK(seen_after == 0);
  int audited_before = 0;
  for (const auto* events : {&r.audit.collisions, &r.audit.comfort_violations})
    for (const cg::AuditEvent& e : *events) {
      CHECK(e.step <= 17);
      audited_before += e.b == 1;
    }
  CHECK(audited_before > 0);  // the pedestrian walked up to it while it was there
}

TEST_CASE("a cut window: a neighbour whose rows reach the window's end, or the recording's, stays") {
  SUBCASE("rows to the window's end") {
    TrajectorySet set = window_recording();
    set.trajectories[1] = track(1, 17, 35, {7.6, 0}, {0, 0}, kAnnotation);  // cut at step 29 = local 22
    const std::vector<cg::GoalCase> cases = cg::goal_cases(set, {});
    const cg::GoalCase& c = only_case(cases);
    CHECK(c.local.end_step(0) == 22);
    CHECK(cg::replay_agents(c.local.episode(0), c.local.end_step(0))[1].exit_step == -1);
  }
  SUBCASE("rows to the recording's end, before the window's") {
    TrajectorySet set = window_recording();
    set.trajectories.pop_back();                                             // the file now ends at step 25
    set.trajectories[1] = track(1, 10, 25, {7.6, 0}, {0, 0}, kAnnotation);  // to the file's last step (16 rows)
    set.trajectories.push_back(track(2, 3, 21, {20, 20}, {0, 0}, kAnnotation));  // leaves at step 21
    const std::vector<cg::GoalCase> cases = cg::goal_cases(set, {});
    const cg::GoalCase& c = only_case(cases);
    CHECK(c.local.end_step(0) == 18);  // the file's end, 25 - 7, not the window's 22
    const auto defs = cg::replay_agents(c.local.episode(0), c.local.end_step(0));
    CHECK(defs[1].exit_step == -1);  // the recording stopped, not the person: it stays
    CHECK(defs[2].exit_step == 14);  // left inside the window
  }
}

TEST_CASE("training among people: each pedestrian's episode ends where its window or its file does") {
  const TrajectorySet set = window_recording();
  const cg::PedestrianEpisodes pe = cg::pedestrian_episodes(set, 30);
  REQUIRE(pe.origin.size() == 3);
  CHECK(pe.set.end_step(0) == 30);  // agent 0: steps 0..30 of a file lasting to 40
  CHECK(pe.set.end_step(1) == 30);  // agent 1 from step 10: to 40
  CHECK(pe.set.end_step(2) == 9);   // agent 2 from step 31: the file ends at 40
  // Agent 0's episode: agent 1 leaves after its last row (file step 24), as in the goal protocol.
  const cg::Scene scene = cg::goal_scene();
  const auto defs = cg::demo_agent_defs(scene, pe.set.episode(0), pe.set.end_step(0));
  REQUIRE(defs.size() == 2);       // agent 2 enters after the window (step 31)
  CHECK(defs[1].exit_step == 24);  // before the fix: -1 (its last row was the episode's latest)
  // The demonstrations' neighbours (others_at) follow the same rule.
  const cg::learn::DemoAgentLookup info = [](int, int) { return cg::learn::DemoAgentInfo{}; };
  CHECK(cg::learn::others_at(pe.set.episode(0), pe.set.end_step(0), 0, 24, info).size() == 1);
  CHECK(cg::learn::others_at(pe.set.episode(0), pe.set.end_step(0), 0, 25, info).empty());
}
