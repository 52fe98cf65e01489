// CrowdNav mode: kinematic physics (x += v dt, bodies pass through each other), CrowdNav's
// end rule for its robot, ORCA in float as RVO2, and scenes/crowdnav_circle_crossing.toml
// against the real CrowdNav's 500 ORCA test cases (tests/data/crowdnav/README.md).
#include <doctest/doctest.h>

#include "cli_util.h"

#include <cmath>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "sim/episode.h"
#include "sim/experts/orca.h"
#include "sim/scene.h"
#include "sim/util/atomic_file.h"
#include "sim/world.h"
#include "temp_dir.h"

namespace fs = std::filesystem;
using cg::AgentDef;
using cg::Vec2;
using cg::test::run_cli;

namespace {

const std::string kScene = std::string(CROWDGAIL_SCENES_DIR) + "/crowdnav_circle_crossing.toml";

AgentDef agent(int id, Vec2 start, Vec2 goal, const std::string& role = "human") {
  AgentDef a;
  a.id = id;
  a.start = start;
  a.goal = goal;
  a.role = role;
  a.on_goal = cg::OnGoal::Continue;
  return a;
}

cg::Scene kinematic_scene(cg::EpisodeEnd end = cg::EpisodeEnd::AllAgents) {
  cg::Scene s;
  s.name = "test";
  s.path = "test.toml";
  s.physics = cg::Physics::Kinematic;
  s.episode_end = end;
  return s;
}

/// One case of CrowdNav's own run (tests/data/crowdnav/orca_outcomes.csv).
struct CrowdNavCase {
  int seed = 0;
  std::string outcome;
  double time = 0;  ///< s
  int steps = 0;
  Vec2 robot;  ///< m, after the last step
};

std::vector<CrowdNavCase> crowdnav_cases() {
  std::istringstream in(cg::read_file(std::string(CROWDGAIL_TESTS_DIR) + "/data/crowdnav/orca_outcomes.csv"));
  std::string line;
  std::getline(in, line);  // header
  std::vector<CrowdNavCase> cases;
  while (std::getline(in, line)) {
    std::vector<std::string> f;
    std::istringstream row(line);
    for (std::string x; std::getline(row, x, ',');) f.push_back(x);
    REQUIRE(f.size() == 7);
    cases.push_back({std::stoi(f[1]),
                     f[2],
                     std::strtod(f[3].c_str(), nullptr),
                     std::stoi(f[4]),
                     {std::strtod(f[5].c_str(), nullptr), std::strtod(f[6].c_str(), nullptr)}});
  }
  return cases;
}

const char* crowdnav_name(cg::Outcome o) {
  return o == cg::Outcome::Success ? "success" : o == cg::Outcome::Collision ? "collision" : "timeout";
}

}  // namespace

TEST_CASE("kinematic physics: x += v dt in double, velocity = command, bodies pass through each other") {
  const cg::Scene s = kinematic_scene();
  cg::World w(s, {agent(0, {-2, 0.1}, {2, 0.1}), agent(1, {2, 0}, {-2, 0})});
  const std::vector<Vec2> act = {{0.7, 0.0}, {-1.0, 0.0}};
  Vec2 p0{-2, 0.1}, p1{2, 0};
  double closest = 1e9;
  for (int k = 0; k < 12; ++k) {
    w.step(act);
    p0 = p0 + act[0] * 0.25;  // v_pref 1: the action is the velocity
    p1 = p1 + act[1] * 0.25;
    CHECK(w.states()[0].position == p0);  // bit for bit
    CHECK(w.states()[1].position == p1);
    CHECK(w.states()[0].velocity == act[0]);
    closest = std::min(closest, cg::norm(w.states()[0].position - w.states()[1].position) - 0.6);
  }
  CHECK(closest < -0.35);                                      // they went through each other
  CHECK(w.states()[0].position.x > w.states()[1].position.x);  // and out the other side
}

TEST_CASE("kinematic physics clips actions at 1.05 (RVO2's float speeds pass), box2d at 1") {
  cg::Scene s = kinematic_scene();
  cg::World w(s, {agent(0, {0, 0}, {9, 0}), agent(1, {0, 3}, {9, 3})});
  const std::vector<Vec2> act = {{1.004, 0.0}, {3.0, 4.0}};
  w.step(act);
  CHECK(w.states()[0].velocity.x == 1.004);
  CHECK(cg::norm(w.states()[1].velocity) == doctest::Approx(1.05));
}

TEST_CASE("crowdnav_robot end: CrowdNav's timeout, swept collision and reach-goal tests, in its order") {
  SUBCASE("timeout at the step starting at time_limit - 1 s; the agents still move on it") {
    cg::Scene s = kinematic_scene(cg::EpisodeEnd::CrowdNavRobot);
    s.time_limit = 5.0;
    cg::World w(s, {agent(0, {0, 0}, {0, 100}, "robot")});
    while (!w.done()) w.step(std::vector<Vec2>{{0, 1}});
    CHECK(w.crowdnav_end() == cg::CrowdNavEnd::Timeout);
    CHECK(w.step_index() == 17);  // the step from 4.0 s to 4.25 s is the last
    CHECK(w.states()[0].position.y == doctest::Approx(4.25));
  }
  SUBCASE("collision: the human's segment over the step, at its current velocity, meets the robot's disc") {
    cg::Scene s = kinematic_scene(cg::EpisodeEnd::CrowdNavRobot);
    // Human standing 1 m ahead; the robot walks at it at 1 m/s. Step 1: relative motion
    // (1, 0) -> (0.75, 0), 0.15 m clear. Step 2: (0.75, 0) -> (0.5, 0), 0.1 m into it.
    cg::World w(s, {agent(0, {0, 0}, {5, 0}, "robot"), agent(1, {1, 0}, {1, 0})});
    const std::vector<Vec2> act = {{1, 0}, {0, 0}};
    w.step(act);
    CHECK(w.crowdnav_end() == cg::CrowdNavEnd::None);
    w.step(act);
    CHECK(w.crowdnav_end() == cg::CrowdNavEnd::Collision);
    CHECK(w.done());
    CHECK(w.states()[0].position.x == 0.5);  // updated on the last step, as CrowdNav does
  }
  SUBCASE("reach goal: the end position x + v dt within the robot's radius; a collision on the same step wins") {
    cg::Scene s = kinematic_scene(cg::EpisodeEnd::CrowdNavRobot);
    cg::World w(s, {agent(0, {0, 0}, {0, 1}, "robot"), agent(1, {5, 5}, {5, 5})});
    for (int k = 0; k < 3; ++k) w.step(std::vector<Vec2>{{0, 1}, {0, 0}});
    CHECK(w.crowdnav_end() == cg::CrowdNavEnd::ReachGoal);  // 0.25 m from the goal after step 3
    CHECK(w.time() == 0.75);
    cg::World both(s, {agent(0, {0, 0}, {0, 0.5}, "robot"), agent(1, {0, 0.8}, {0, 0.8})});
    both.step(std::vector<Vec2>{{0, 1}, {0, 0}});
    CHECK(both.crowdnav_end() == cg::CrowdNavEnd::Collision);
  }
  SUBCASE("exactly one robot") {
    const cg::Scene s = kinematic_scene(cg::EpisodeEnd::CrowdNavRobot);
    CHECK_THROWS_AS(cg::World(s, {agent(0, {0, 0}, {0, 1})}), cg::InputError);
  }
}

TEST_CASE("scene keys physics, episode_end and [orca] arithmetic are checked with file:line:column") {
  auto error = [](const std::string& text) {
    try {
      cg::parse_scene(text, "t.toml");
    } catch (const cg::InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  const std::string agents = "[[agents]]\nstart = [0, 0]\ngoal = [1, 0]\n";
  CHECK(error("physics = \"rigid\"\n" + agents).rfind("t.toml:1:11: unknown physics 'rigid'", 0) == 0);
  CHECK(error("physics = 1\n" + agents).rfind("t.toml:1:11: physics must be a string", 0) == 0);
  CHECK(error("episode_end = \"crowdnav_robot\"\n" + agents)
            .rfind("t.toml:1:15: episode_end = \"crowdnav_robot\" needs exactly one robot", 0) == 0);
  CHECK(error("[orca]\narithmetic = \"half\"\n" + agents).rfind("t.toml:2:14: unknown arithmetic 'half'", 0) == 0);
  const cg::Scene box = cg::parse_scene(agents, "t.toml");
  CHECK(box.physics == cg::Physics::Box2D);
  CHECK(box.episode_end == cg::EpisodeEnd::AllAgents);
  CHECK_FALSE(box.orca.float_arithmetic);
  const cg::Scene cn = cg::load_scene(kScene);
  CHECK(cn.physics == cg::Physics::Kinematic);
  CHECK(cn.episode_end == cg::EpisodeEnd::CrowdNavRobot);
  CHECK(cn.orca.float_arithmetic);
}

TEST_CASE("ORCA in float: inputs rounded to float, a result within float rounding of double ORCA's") {
  cg::OrcaParams p;
  std::vector<cg::OrcaAgent> agents(3);
  agents[0].position = {0.1, -3.9};
  agents[0].pref_velocity = {0.01, 0.3};
  agents[1].position = {0.3, -2.6};
  agents[1].velocity = {-0.2, -0.9};
  agents[2].position = {-1.1, -3.0};
  agents[2].velocity = {0.8, -0.1};
  std::vector<int> ids = {0, 1, 2};
  std::vector<Vec2> vd(3), vf(3);
  cg::OrcaSolver(p, {}).compute(agents, ids, 0.25, vd);
  p.float_arithmetic = true;
  cg::OrcaSolver(p, {}).compute(agents, ids, 0.25, vf);
  for (int i = 0; i < 3; ++i) {
    CAPTURE(i);
    CHECK(vf[i].x == static_cast<double>(static_cast<float>(vf[i].x)));  // a float's value
    CHECK(cg::norm(vf[i] - vd[i]) < 1e-5);
  }
  CHECK(vf[0] != vd[0]);
}

TEST_CASE(
    "crowdnav_circle_crossing.toml: the robot ends every one of CrowdNav's 500 ORCA test cases as CrowdNav does") {
  const std::vector<CrowdNavCase> cases = crowdnav_cases();
  REQUIRE(cases.size() == 500);
  const cg::Scene scene = cg::load_scene(kScene);
  cg::EpisodeOptions opt;
  opt.audit = false;  // the robot's outcome is CrowdNav's end test, not the audit
  const auto results = cg::run_episodes(scene, 1000, 500, opt, 2);
  int success = 0, collision = 0, timeout = 0, same_position = 0;
  double nav_time = 0;
  for (std::size_t k = 0; k < cases.size(); ++k) {
    const CrowdNavCase& c = cases[k];
    const cg::EpisodeResult& r = results[k];
    CAPTURE(c.seed);
    REQUIRE(r.episode == c.seed);
    const cg::AgentOutcome& robot = r.agents.at(0);
    REQUIRE(robot.role == "robot");
    CHECK(crowdnav_name(robot.outcome) == c.outcome);
    CHECK(r.steps == c.steps);
    CHECK(r.steps * scene.time_step == c.time);
    const Vec2 end = r.trajectories.at(0).points.back().position;  // the robot's terminal step
    same_position += end == c.robot;
    CHECK(cg::norm(end - c.robot) < 1e-6);  // float rounding (in fact bit for bit)
    success += robot.outcome == cg::Outcome::Success;
    collision += robot.outcome == cg::Outcome::Collision;
    timeout += robot.outcome == cg::Outcome::Timeout;
    if (robot.outcome == cg::Outcome::Success) {
      CHECK(robot.time_to_goal == c.time);
      nav_time += robot.time_to_goal;
    }
  }
  CHECK(success == 213);  // CrowdNav: success 0.426, collision 0.568, nav time 10.86 s
  CHECK(collision == 284);
  CHECK(timeout == 3);
  CHECK(nav_time / success == doctest::Approx(10.862676056338028).epsilon(1e-12));
  CHECK(same_position == 500);
}

TEST_CASE("crowdgail expert --json reports the robot's outcome apart from the humans'") {
  const fs::path dir = cg::test::fresh_dir("crowdnav");
  const std::string j = (dir / "s.json").string();
  REQUIRE(run_cli("expert --scene " + kScene + " --episodes 20 --seed 1000 --json " + j) == 0);
  const auto s = nlohmann::json::parse(cg::read_file(j));
  const std::vector<CrowdNavCase> cases = crowdnav_cases();
  int success = 0, collision = 0;
  for (int k = 0; k < 20; ++k) {
    success += cases[k].outcome == "success";
    collision += cases[k].outcome == "collision";
  }
  CHECK(s["robot"]["agents"] == 20);
  CHECK(s["robot"]["success"] == success);
  CHECK(s["robot"]["collision"] == collision);
  CHECK(s["robot"]["timeout"] == 20 - success - collision);
  CHECK(s["robot"]["success_rate"] == success / 20.0);
  CHECK(s["humans"]["agents"] == 100);
  CHECK(s["humans"]["role"] == "human");
  CHECK(s["agents"] == 120);
  CHECK(run_cli("expert --scene " + kScene + " --episodes 2") == 2);  // nothing to write
  fs::remove_all(dir);
}
