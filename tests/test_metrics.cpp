// Metrics on hand-computed cases, the baseline controllers, the goal-conditioned
// evaluation loop, and `crowdgail eval` / `crowdgail import` end to end (bad inputs exit 2).
#include <doctest/doctest.h>

#include "cli_util.h"

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <set>
#include <string>
#include <utility>

#include <nlohmann/json.hpp>

#include "sim/episode.h"
#include "sim/eval/baselines.h"
#include "sim/eval/metrics.h"
#include "sim/experts/experts.h"
#include "sim/scene.h"
#include "sim/trajectory.h"
#include "sim/util/atomic_file.h"
#include "sim/world.h"
#include "temp_dir.h"

namespace fs = std::filesystem;

using cg::test::run_cli;
using cg::test::slurp;

namespace {

cg::AgentTrajectory make_traj(std::initializer_list<cg::Vec2> pts, double dt = 0.25) {
  cg::AgentTrajectory t;
  int k = 0;
  for (const auto& p : pts) {
    cg::TrajectoryPoint q;
    q.step = k;
    q.t = k * dt;
    q.position = p;
    t.points.push_back(q);
    ++k;
  }
  if (!t.points.empty()) t.goal = t.points.back().position;
  return t;
}

/// Two expert episodes of a shipped scene from `seed`, through the CSV as `crowdgail eval`
/// reads demonstrations.
cg::TrajectorySet expert_demos(const cg::Scene& scene, std::uint64_t seed) {
  cg::EpisodeOptions eo;
  eo.audit = false;
  return cg::parse_trajectory_csv(
      cg::format_trajectory_csv(cg::merge_trajectories(cg::run_episodes(scene, seed, 2, eo, 1))), "demo.csv");
}

}  // namespace

TEST_CASE("ADE, FDE and MSE on a hand-computed case") {
  // expert: (0,0) (1,0) (2,0) (3,0); rollout: (0,0) (1,1) (2,2) -> holds (2,2) at step 3
  const auto expert = make_traj({{0, 0}, {1, 0}, {2, 0}, {3, 0}});
  const auto rollout = make_traj({{0, 0}, {1, 1}, {2, 2}});
  // distances 0, 1, 2, |(2,2)-(3,0)| = sqrt(5)
  CHECK(cg::average_displacement_error(rollout, expert) == doctest::Approx((0 + 1 + 2 + std::sqrt(5.0)) / 4));
  CHECK(cg::final_displacement_error(rollout, expert) == doctest::Approx(std::sqrt(5.0)));
  CHECK(cg::mean_squared_displacement(rollout, expert) == doctest::Approx((0 + 1 + 4 + 5) / 4.0));
  // A longer rollout is scored over the expert's steps only.
  const auto longer = make_traj({{0, 0}, {1, 0}, {2, 0}, {3, 0}, {9, 9}});
  CHECK(cg::average_displacement_error(longer, expert) == 0.0);
  CHECK(cg::final_displacement_error(longer, expert) == 0.0);
  CHECK_THROWS_AS(cg::average_displacement_error(cg::AgentTrajectory{}, expert), std::invalid_argument);
}

TEST_CASE("path length, its ratio, and time to goal") {
  const auto expert = make_traj({{0, 0}, {3, 0}, {3, 4}});           // 3 + 4 = 7 m
  const auto rollout = make_traj({{0, 0}, {0, 4}, {3, 4}, {3, 4}});  // 4 + 3 + 0 = 7 m
  CHECK(cg::path_length(expert) == doctest::Approx(7.0));
  CHECK(cg::path_length_ratio(rollout, expert) == doctest::Approx(1.0));
  const auto detour = make_traj({{0, 0}, {0, 7}, {0, 0}});
  CHECK(cg::path_length_ratio(detour, expert) == doctest::Approx(2.0));
  CHECK(std::isnan(cg::path_length_ratio(expert, make_traj({{1, 1}}))));
  auto t = make_traj({{0, 0}, {1, 0}, {1.5, 0}, {2, 0}}, 0.5);
  t.goal = {2, 0};
  t.radius = 0.6;
  CHECK(cg::time_to_goal(t) == doctest::Approx(1.0));  // (1.5,0) is 0.5 m away, inside 0.6
  t.radius = 0.5;
  CHECK(cg::time_to_goal(t) == doctest::Approx(1.5));  // 0.5 is not < 0.5: the World's strict rule
  t.goal = {10, 0};
  CHECK(cg::time_to_goal(t) == -1.0);
  // The paper's success: only the final position counts, with the same strict radius.
  CHECK(cg::final_position_at_goal(t, {2.4, 0}, 0.5));
  CHECK_FALSE(cg::final_position_at_goal(t, {2.5, 0}, 0.5));
  CHECK_FALSE(cg::final_position_at_goal(t, {1.5, 0}, 0.4));  // passed through, did not end there
  CHECK_FALSE(cg::final_position_at_goal(cg::AgentTrajectory{}, {0, 0}, 1.0));
}

TEST_CASE("separation: collisions, comfort violations, min surface distance") {
  auto a = make_traj({{0, 0}, {0, 0}, {0, 0}});
  a.radius = 0.3;
  auto b = make_traj({{1.0, 0}, {0.7, 0}, {0.5, 0}});  // surface distances 0.4, 0.1, -0.1
  b.radius = 0.3;
  auto c = make_traj({{5, 5}});  // only at step 0, far away
  c.points[0].step = 0;
  c.radius = 0.3;
  const cg::AgentTrajectory* others[] = {&b, &c};
  const auto s = cg::separation(a, others, 0.2);
  CHECK(s.steps == 3);
  CHECK(s.violation_steps == 1);
  CHECK(s.collision_steps == 1);
  CHECK(s.min_separation == doctest::Approx(-0.1));
  const auto alone = cg::separation(a, {}, 0.2);
  CHECK(alone.min_separation == std::numeric_limits<double>::infinity());
  // b absent at step 1: only steps 0 and 2 are compared
  b.points.erase(b.points.begin() + 1);
  const cg::AgentTrajectory* only_b[] = {&b};
  CHECK(cg::separation(a, only_b, 0.2).violation_steps == 0);
}

TEST_CASE("outcome order and aggregation with population std") {
  CHECK(cg::classify_outcome(true, 3.0, 25.0) == cg::Outcome::Collision);
  CHECK(cg::classify_outcome(false, 3.0, 25.0) == cg::Outcome::Success);
  CHECK(cg::classify_outcome(false, 26.0, 25.0) == cg::Outcome::Timeout);
  CHECK(cg::classify_outcome(false, -1.0, 25.0) == cg::Outcome::Timeout);

  const double v[] = {1.0, 2.0, 3.0, 4.0, std::numeric_limits<double>::quiet_NaN()};
  const auto ms = cg::mean_std(v);
  CHECK(ms.mean == doctest::Approx(2.5));
  CHECK(ms.std == doctest::Approx(std::sqrt(1.25)));  // population: sum sq dev 5 / n 4
  CHECK(ms.n == 4);
  CHECK(ms.skipped == 1);

  std::vector<cg::TrajectoryMetrics> items(4);
  for (int i = 0; i < 4; ++i) {
    items[i].episode = i / 2;
    items[i].ade = i + 1.0;
    items[i].fde = 2.0 * (i + 1);
    items[i].separation.steps = 10;
    items[i].separation.violation_steps = i;
    items[i].separation.min_separation = 0.5 - 0.1 * i;
  }
  items[0].outcome = cg::Outcome::Success;
  items[0].time_to_goal = 8.0;
  items[1].outcome = cg::Outcome::Success;
  items[1].time_to_goal = 10.0;
  items[2].outcome = cg::Outcome::Collision;
  items[0].goal_reached = items[1].goal_reached = true;
  items[2].goal_reached = true;  // reached its goal after a collision: the paper counts it, we do not
  const auto s = cg::summarize(items);
  CHECK(s.goal_reach_rate == 0.75);
  CHECK(s.episodes == 2);
  CHECK(s.trajectories == 4);
  CHECK(s.success_rate == 0.5);
  CHECK(s.collision_rate == 0.25);
  CHECK(s.timeout_rate == 0.25);
  CHECK(s.ade.mean == doctest::Approx(2.5));
  CHECK(s.fde.std == doctest::Approx(2 * std::sqrt(1.25)));
  CHECK(s.time_to_goal.mean == doctest::Approx(9.0));
  CHECK(s.comfort_violation_step_rate == doctest::Approx(6.0 / 40.0));
  CHECK(s.min_separation == doctest::Approx(0.2));
}

TEST_CASE("first observed velocity is the first step's displacement") {
  auto d = make_traj({{0, 0}, {0.25, 0.5}, {1, 1}});
  d.points[0].velocity = {0, 0};  // demonstrations start at rest
  CHECK(cg::first_observed_velocity(d).x == doctest::Approx(1.0));
  CHECK(cg::first_observed_velocity(d).y == doctest::Approx(2.0));
  CHECK(cg::first_observed_velocity(make_traj({{1, 1}})) == cg::Vec2{});
}

namespace {
/// Scenes need an agent; evaluation only takes its defaults (v_pref, on_goal) from it.
constexpr const char* kOneAgent = "[[agents]]\nstart = [0.0, 0.0]\ngoal = [1.0, 0.0]\n";
/// Two agents crossing a 5 m square in 4 s; agent 1 walks a straight line down.
cg::TrajectorySet two_agent_demo() {
  cg::TrajectorySet set;
  for (int agent = 0; agent < 2; ++agent) {
    cg::AgentTrajectory t;
    t.episode = 3;
    t.agent = agent;
    t.radius = 0.3;
    for (int k = 0; k <= 16; ++k) {
      cg::TrajectoryPoint p;
      p.step = k;
      p.t = 0.25 * k;
      p.position = agent == 0 ? cg::Vec2{-2.0 + 0.25 * k, 0.0} : cg::Vec2{4.0, 2.0 - 0.25 * k};
      t.points.push_back(p);
    }
    t.goal = t.points.back().position;
    set.trajectories.push_back(t);
  }
  return set;
}
}  // namespace

TEST_CASE("goal-conditioned evaluation: straight line reproduces a straight demonstration") {
  cg::Scene scene = cg::parse_scene("time_step = 0.25\ntime_limit = 10.0\n" + std::string(kOneAgent), "inline.toml");
  const cg::TrajectorySet demos = two_agent_demo();
  cg::EvalOptions o;
  o.agent_defaults = cg::eval_agent_defaults(scene);
  o.agent_defaults.v_pref = 1.0;  // the demo walks 0.25 m per 0.25 s step
  const auto r =
      cg::evaluate_controller(scene, demos, "demo.csv", "straight_line", cg::baseline_factory("straight_line"), o);
  REQUIRE(r.items.size() == 2);
  CHECK(r.summary.success_rate == 1.0);
  CHECK(r.summary.collision_rate == 0.0);
  CHECK(r.items[0].ade < 0.02);                             // Box2D integrates the same straight path
  CHECK(r.items[0].fde < 0.35);                             // stops once within its radius of the goal
  CHECK(r.items[0].time_to_goal == doctest::Approx(3.75));  // 4 m at 1 m/s, reached 0.3 m early
  CHECK(r.rollouts.trajectories.size() == 2);
  CHECK(r.rollouts.trajectories[1].episode == 3);
  // Same inputs give bit-identical results.
  const auto again =
      cg::evaluate_controller(scene, demos, "demo.csv", "straight_line", cg::baseline_factory("straight_line"), o);
  CHECK(again.items[0].ade == r.items[0].ade);
  CHECK(cg::eval_json(again) == cg::eval_json(r));
  const auto j = cg::eval_json(r);
  for (const char* key : {"algo", "episodes", "trajectories", "success_rate", "collision_rate", "timeout_rate", "ade",
                          "ade_std", "fde", "fde_std", "comfort_violation_step_rate", "min_separation"})
    CHECK_MESSAGE(j.contains(key), key);
  // A demonstration recorded at another time step is refused.
  scene.time_step = 0.4;
  CHECK_THROWS_AS(cg::evaluate_controller(scene, demos, "demo.csv", "x", cg::baseline_factory("straight_line"), o),
                  cg::InputError);
}

TEST_CASE("start offset: the evaluated agent starts beside its demonstrated start, to its left") {
  const cg::Scene scene = cg::load_scene(std::string(CROWDGAIL_SCENES_DIR) + "/circle_crossing.toml");
  const cg::TrajectorySet demos = expert_demos(scene, 7);
  cg::EvalOptions o;
  o.agent_defaults = cg::eval_agent_defaults(scene);
  o.start_offset = 0.2;
  const auto r = cg::evaluate_controller(scene, demos, "demo.csv", "orca", cg::baseline_factory("orca"), o);
  REQUIRE(r.rollouts.trajectories.size() == demos.trajectories.size());
  for (size_t k = 0; k < demos.trajectories.size(); ++k) {
    const auto& demo = demos.trajectories[k];
    const cg::Vec2 along = demo.goal - demo.points.front().position;
    const cg::Vec2 left = cg::Vec2{-along.y, along.x} / cg::norm(along);
    const cg::Vec2 moved = r.rollouts.trajectories[k].points.front().position - demo.points.front().position;
    CHECK(cg::norm(moved - 0.2 * left) < 1e-5);  // Box2D keeps positions in float
    CHECK(r.items[k].ade > 0.0);  // no longer the recording it replays against
  }
}

TEST_CASE("joint evaluation: ORCA driving everyone replays ORCA's demonstrations exactly") {
  const cg::Scene scene = cg::load_scene(std::string(CROWDGAIL_SCENES_DIR) + "/circle_crossing.toml");
  const cg::TrajectorySet demos = expert_demos(scene, 7);
  cg::EvalOptions o;
  o.agent_defaults = cg::eval_agent_defaults(scene);
  o.joint = true;
  const auto orca = cg::evaluate_controller(scene, demos, "demo.csv", "orca", cg::baseline_factory("orca"), o);
  REQUIRE(orca.items.size() == 10);
  CHECK(orca.summary.success_rate == 1.0);
  for (const auto& m : orca.items) CHECK(m.ade < 1e-5);
  // Straight walkers in the same condition meet in the middle: they deviate, nobody is replayed.
  const auto straight =
      cg::evaluate_controller(scene, demos, "demo.csv", "straight_line", cg::baseline_factory("straight_line"), o);
  REQUIRE(straight.items.size() == 10);
  CHECK(straight.summary.ade.mean > 0.05);
  CHECK(straight.rollouts.trajectories.size() == 10);
}

TEST_CASE("baselines on the CrowdNav scene: replayed agents keep the scene's role and visibility") {
  // episode_end = "crowdnav_robot" needs the robot among the episode's agents: replayed
  // agents take role (and visible) from the scene, as the learner's rollouts do.
  const cg::Scene scene = cg::load_scene(std::string(CROWDGAIL_SCENES_DIR) + "/crowdnav_circle_crossing.toml");
  const cg::TrajectorySet demos = expert_demos(scene, 1000);
  const auto defs = cg::demo_agent_defs(scene, demos.episode(1000), demos.end_step(1000));
  REQUIRE(defs.size() == 6);
  CHECK(defs[0].role == "robot");
  CHECK_FALSE(defs[0].visible);
  CHECK(defs[1].role == "human");
  cg::EvalOptions o;
  o.agent_defaults = cg::eval_agent_defaults(scene);
  const auto r = cg::evaluate_controller(scene, demos, "demo.csv", "orca", cg::baseline_factory("orca"), o);
  CHECK(r.items.size() == 12);
}

TEST_CASE("constant velocity walks on at the first observed velocity") {
  const cg::Scene scene =
      cg::parse_scene("time_step = 0.25\ntime_limit = 2.0\n" + std::string(kOneAgent), "inline.toml");
  cg::TrajectorySet demos = two_agent_demo();
  cg::EvalOptions o;
  o.agent_defaults.v_pref = 1.5;
  const auto r = cg::evaluate_controller(scene, demos, "demo.csv", "constant_velocity",
                                         cg::baseline_factory("constant_velocity"), o);
  // 1 m/s along the demo's straight path: ADE stays near 0 until the time limit (2 s of 4).
  CHECK(r.items[0].ade < 0.6);
  CHECK(r.items[0].outcome == cg::Outcome::Timeout);
  CHECK_THROWS_AS(cg::baseline_factory("nope"), std::invalid_argument);
}

TEST_CASE("crowdgail eval and import end to end") {
  const fs::path dir = cg::test::fresh_dir("metrics");
  const std::string log = (dir / "log.txt").string();
  const std::string data = std::string(CROWDGAIL_TESTS_DIR) + "/data/eth_ucy/";

  // import: good file, then bad lines reported FILE:LINE:COLUMN with exit 2 and no output
  const std::string csv = (dir / "small.csv").string();
  CHECK(run_cli("import eth-ucy " + data + "small.txt --out " + csv, log) == 0);
  const auto set = cg::read_trajectory_csv(csv);
  CHECK(set.trajectories.size() == 3);
  const std::string bad_out = (dir / "bad.csv").string();
  CHECK(run_cli("import eth-ucy " + data + "bad_number.txt --out " + bad_out, log) == 2);
  CHECK(slurp(log).find("bad_number.txt:2:12:") != std::string::npos);
  CHECK_FALSE(fs::exists(bad_out));
  CHECK(run_cli("import eth-ucy " + data + "gap.txt --out " + bad_out, log) == 2);
  CHECK(run_cli("import eth-ucy " + data + "small.txt --out " + bad_out + " --window -1", log) == 2);

  // eval on the imported pedestrians: scene with the data's 0.4 s step
  const std::string scene = (dir / "eth.toml").string();
  cg::write_file_atomic(scene, "time_step = 0.4\ntime_limit = 10.0\n" + std::string(kOneAgent));
  const std::string json = (dir / "m.json").string();
  const std::string roll = (dir / "roll.csv").string();
  CHECK(run_cli(
            "eval --baseline straight_line --scene " + scene + " --demos " + csv + " --json " + json + " --out " + roll,
            log) == 0);
  const auto j = nlohmann::json::parse(slurp(json));
  CHECK(j["algo"] == "straight_line");
  CHECK(j["trajectories"] == 3);
  CHECK(cg::read_trajectory_csv(roll).trajectories.size() == 3);

  // bad inputs: exit 2, nothing written
  const std::string none = (dir / "none.json").string();
  CHECK(run_cli("eval --baseline teleport --scene " + scene + " --demos " + csv + " --json " + none, log) == 2);
  CHECK(run_cli("eval --baseline orca --demos " + csv + " --json " + none, log) == 2);  // no --scene
  CHECK(run_cli("eval --baseline orca --scene " + scene + " --demos " + data + "small.txt --json " + none, log) == 2);
  const std::string scene25 = (dir / "s25.toml").string();
  cg::write_file_atomic(scene25, "time_step = 0.25\n" + std::string(kOneAgent));
  CHECK(run_cli("eval --baseline orca --scene " + scene25 + " --demos " + csv + " --json " + none, log) == 2);
  CHECK(slurp(log).find("time_step") != std::string::npos);
  CHECK(run_cli("eval --protocol sgan --baseline orca --dataset " + data, log) == 2);
  CHECK(run_cli("eval --protocol sgan --baseline constant_velocity --dataset " + (dir / "nowhere").string(), log) == 2);
  CHECK(run_cli("eval --protocol sgan --baseline constant_velocity --dataset " + data, log) == 2);  // no test/
  CHECK(run_cli("eval --protocol nope --baseline constant_velocity --dataset " + data, log) == 2);
  CHECK_FALSE(fs::exists(none));

  // sgan on a crafted two-scene dataset: averages are the mean of the scenes
  for (const char* s : {"a", "b"}) fs::create_directories(dir / "ds" / s / "test");
  fs::copy_file(data + "windows.txt", dir / "ds" / "a" / "test" / "w.txt");
  fs::copy_file(data + "windows.txt", dir / "ds" / "b" / "test" / "w.txt");
  const std::string sj = (dir / "sgan.json").string();
  CHECK(
      run_cli("eval --protocol sgan --baseline constant_velocity --dataset " + (dir / "ds").string() + " --json " + sj,
              log) == 0);
  const auto k = nlohmann::json::parse(slurp(sj));
  CHECK(k["protocol"] == "sgan");
  CHECK(k["obs_len"] == 8);
  CHECK(k["windows"] == 0);  // the crafted file is too short for 20-frame windows
  CHECK(k["scenes"].size() == 2);
  fs::remove_all(dir);
}

TEST_CASE("five straight walkers through the centre collide: the World, eval and the file audit agree") {
  // The check: `crowdgail expert --scene circle_crossing.toml --episodes 10 --seed
  // 100`, then `crowdgail eval --baseline straight_line --joint`. With the old 1 cm contact
  // skin all three said 0 collisions (the bodies pushed through each other 4-7 mm apart).
  const cg::Scene scene = cg::load_scene(std::string(CROWDGAIL_SCENES_DIR) + "/circle_crossing.toml");
  const cg::TrajectorySet demos = cg::parse_trajectory_csv(
      cg::format_trajectory_csv(cg::merge_trajectories(cg::run_episodes(scene, 100, 10, {}, 1))), "demo.csv");
  cg::EvalOptions o;
  o.agent_defaults = cg::eval_agent_defaults(scene);
  o.joint = true;
  const auto r =
      cg::evaluate_controller(scene, demos, "demo.csv", "straight_line", cg::baseline_factory("straight_line"), o);
  REQUIRE(r.items.size() == 50);
  // eval: most walkers collide (measured: all 50).
  CHECK(r.summary.collision_rate >= 0.5);
  CHECK(cg::eval_json(r)["collision_rate"].get<double>() == r.summary.collision_rate);
  // The paper's definition ignores the collisions: the walkers still end at their goals.
  CHECK(cg::eval_json(r)["goal_reach_rate"].get<double>() == r.summary.goal_reach_rate);
  CHECK(r.summary.goal_reach_rate >= 0.9);
  // The file audit of the rollouts: a collision in most episodes (measured: all 10), and
  // every walker eval counts as collided is in one of them.
  const cg::AuditReport file =
      cg::audit_trajectories(cg::parse_trajectory_csv(cg::format_trajectory_csv(r.rollouts), "rollouts.csv"),
                             scene.obstacles, scene.comfort_distance);
  CHECK(file.summary().collision_episode_rate >= 0.5);
  std::set<std::pair<int, int>> audited;  // (episode, agent) in an audit collision
  for (const auto& e : file.collisions) audited.insert({e.episode, e.a}), audited.insert({e.episode, e.b});
  int collided = 0;
  for (const auto& m : r.items) {
    collided += m.outcome == cg::Outcome::Collision;
    CHECK((m.outcome == cg::Outcome::Collision) == (audited.count({m.episode, m.agent}) == 1));
  }
  // The World: the same runs, every agent straight at its goal, nobody replayed.
  int world_episodes = 0;
  for (int episode : demos.episodes()) {
    std::vector<cg::AgentDef> defs = cg::replay_agents(demos.episode(episode), demos.end_step(episode), o.agent_defaults);
    for (auto& d : defs) {
      d.controller = "policy";
      d.v_pref = o.agent_defaults.v_pref;
      d.on_goal = o.agent_defaults.on_goal;
      d.comfort_distance = o.agent_defaults.comfort_distance;
    }
    cg::World world(scene, defs);
    cg::StraightLineController straight;
    std::vector<cg::Controller*> controllers(defs.size(), &straight);
    const cg::EpisodeResult run = cg::run_world(world, controllers, episode);
    world_episodes += !run.contacts.empty();
    // The in-simulation audit is the file audit's, event for event.
    std::vector<cg::AuditEvent> from_file;
    for (const auto& e : file.collisions)
      if (e.episode == episode) from_file.push_back(e);
    CHECK(run.audit.collisions == from_file);
  }
  CHECK(world_episodes >= 5);  // measured: 10 of 10
  MESSAGE("straight line --joint: eval collision rate "
          << r.summary.collision_rate << " (" << collided << " of 50), audit: " << file.collisions.size()
          << " pair-steps in " << file.summary().collision_episode_rate * 10 << " of 10 episodes, World: contacts in "
          << world_episodes << " of 10");
}
