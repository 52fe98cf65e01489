// Expert controllers and episodes: ORCA on CrowdNav's circle crossing (500 seeds, zero
// collisions, everyone home in time), a world mixing ORCA, social force and replay, the
// episode loop the learner reuses, and `crowdgail expert` end to end.
#include <doctest/doctest.h>

#include "cli_util.h"

#include <box2d/b2_common.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <set>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "sim/episode.h"
#include "sim/experts/experts.h"
#include "sim/scene.h"
#include "sim/trajectory.h"
#include "sim/util/atomic_file.h"
#include "sim/world.h"
#include "temp_dir.h"

namespace fs = std::filesystem;
using cg::AgentDef;
using cg::Vec2;

using cg::test::run_cli;

namespace {

const std::string kScenes = CROWDGAIL_SCENES_DIR;

AgentDef agent(int id, Vec2 start, Vec2 goal, const std::string& controller) {
  AgentDef a;
  a.id = id;
  a.start = start;
  a.goal = goal;
  a.controller = controller;
  return a;
}

}  // namespace

TEST_CASE("ORCA on circle_crossing.toml: 500 seeds, zero collisions, every agent home in time") {
  // With true radii, RVO2's rule (a stopped agent still counted on for half the avoidance)
  // touches in 42 of these 500 episodes (52 pair-steps); stopped_as_obstacle removes them.
  const cg::Scene scene = cg::load_scene(kScenes + "/circle_crossing.toml");
  REQUIRE(scene.orca.stopped_as_obstacle);
  const auto results = cg::run_episodes(scene, 0, 500, {}, 2);
  REQUIRE(results.size() == 500);
  int collisions = 0, late = 0;
  double worst = std::numeric_limits<double>::infinity();
  for (const auto& r : results) {
    collisions += static_cast<int>(r.audit.collisions.size() + r.contacts.size());
    for (const auto& o : r.agents) {
      CAPTURE(r.episode);
      CAPTURE(o.agent);
      if (o.outcome != cg::Outcome::Success) ++late;
    }
    for (const auto& e : r.audit.episodes) worst = std::min(worst, e.min_separation);
  }
  CHECK(collisions == 0);
  CHECK(late == 0);
  CHECK(worst >= 0.0);
  const cg::EpisodeSummary s = cg::summarize(results);
  CHECK(s.agent_episodes == 2500);
  CHECK(s.success_rate == 1.0);
  CHECK(s.collision_rate == 0.0);
  MESSAGE("500 seeds: min separation " << s.min_separation << " m, mean time to goal " << s.mean_time_to_goal
                                       << " s, comfort step rate " << s.comfort_violation_step_rate);
}

TEST_CASE("ORCA ignores invisible agents; the invisible agent still avoids the others") {
  cg::Scene scene;
  scene.time_step = 0.25;
  AgentDef walker = agent(0, {-3, 0}, {3, 0}, "orca");
  AgentDef ghost = agent(1, {-1, 0.1}, {-1, 0.1}, "orca");
  ghost.visible = false;
  ghost.goal = {-1, 5};
  cg::OrcaController orca(scene);
  cg::World with(scene, {walker, ghost});
  cg::World alone(scene, {walker});
  std::vector<Vec2> a2(2), a1(1);
  const std::vector<int> both = {0, 1}, first = {0};
  orca.act(with, both, a2);
  orca.act(alone, first, a1);
  CHECK(a2[0] == a1[0]);  // exactly as if the ghost were not there
  CHECK(a1[0].x == doctest::Approx(1.0));
  // The ghost sees the walker: its action differs from a lone ghost's.
  cg::World lone_ghost(scene, {[&] {
                         AgentDef g = ghost;
                         g.id = 0;
                         return g;
                       }()});
  // Put the walker right in the ghost's way for a visible difference.
  cg::World close(scene, {agent(0, {-1, 1.0}, {-1, -5}, "orca"), ghost});
  orca.act(close, both, a2);
  orca.act(lone_ghost, first, a1);
  CHECK_FALSE(a2[1] == a1[0]);
}

TEST_CASE("one world mixes ORCA, social force and replay agents") {
  cg::Scene scene;
  scene.name = "mixed";
  scene.time_step = 0.25;
  scene.time_limit = 20.0;
  // A recorded straight walk at 0.8 m/s from (0,-4) to (0,4), held at the end.
  cg::AgentTrajectory rec;
  rec.agent = 4;
  rec.goal = {0, 4};
  for (int k = 0; k <= 40; ++k) rec.points.push_back({k, 0.25 * k, {0.0, std::min(4.0, -4.0 + 0.2 * k)}, {0, 0.8}});
  std::vector<cg::AgentTrajectory> paths(5);
  paths[4] = rec;
  std::vector<AgentDef> agents = {agent(0, {-4, 0.2}, {4, 0.2}, "orca"), agent(1, {4, -0.2}, {-4, -0.2}, "orca"),
                                  agent(2, {-3, 3}, {3, -3}, "social_force"),
                                  agent(3, {3, 3}, {-3, -3}, "social_force"), agent(4, {0, -4}, {0, 4}, "replay")};
  cg::World world(scene, agents);
  cg::OrcaController orca(scene);
  cg::SocialForceController sf(scene);
  cg::ReplayController replay(paths);
  std::vector<cg::Controller*> ctl = {&orca, &orca, &sf, &sf, &replay};
  int hooks = 0;
  const auto r = cg::run_world(world, ctl, 7, {}, [&](const cg::World&, std::span<const Vec2> act) {
    ++hooks;
    CHECK(act.size() == 5);
  });
  CHECK(hooks == r.steps);
  CHECK(r.episode == 7);
  // The replay body followed its recording exactly (float rounding aside).
  for (const auto& p : r.trajectories[4].points) {
    CAPTURE(p.step);
    CHECK(p.position.y == doctest::Approx(replay.position_at(4, p.step).y).epsilon(1e-6));
  }
  // Everyone else got home. Social force (PySocialForce's parameters) brushes bodies, the
  // others and the replay (contacts of up to 1.5 cm, steps 17-24); the two ORCA agents never
  // touch each other, and every audit collision is one of the World's contacts.
  for (int i = 0; i < 4; ++i) {
    CAPTURE(i);
    CHECK(r.agents[i].reached);
  }
  CHECK_FALSE(r.contacts.empty());
  for (const auto& c : r.contacts) CHECK_FALSE((c.a == 0 && c.b == 1));
  for (const auto& e : r.audit.collisions)
    CHECK(std::any_of(r.contacts.begin(), r.contacts.end(),
                      [&](const cg::Contact& c) { return c.step == e.step && c.a == e.a && c.b == e.b; }));
  CHECK(r.audit.num_steps() == r.steps + 1);  // step 0 is audited too
}

TEST_CASE("ReplayController interpolates gaps and holds before and after the recording") {
  cg::AgentTrajectory t;
  t.agent = 0;
  t.points = {{2, 0.5, {1, 0}, {}}, {4, 1.0, {3, 2}, {}}, {5, 1.25, {4, 2}, {}}};
  cg::ReplayController r({t});
  CHECK(r.position_at(0, 0) == Vec2{1, 0});
  CHECK(r.position_at(0, 3) == Vec2{2, 1});
  CHECK(r.position_at(0, 5) == Vec2{4, 2});
  CHECK(r.position_at(0, 99) == Vec2{4, 2});
  CHECK_THROWS_AS(r.position_at(1, 0), std::out_of_range);
}

TEST_CASE("episodes: step 0 is the initial state, removed agents stop being recorded") {
  cg::Scene scene;
  scene.time_step = 0.25;
  scene.time_limit = 10.0;
  AgentDef a = agent(0, {0, 0}, {2, 0}, "orca");
  a.on_goal = cg::OnGoal::Remove;
  AgentDef b = agent(1, {0, 3}, {6, 3}, "orca");
  cg::World world(scene, {a, b});
  cg::OrcaController orca(scene);
  std::vector<cg::Controller*> ctl = {&orca, &orca};
  const auto r = cg::run_world(world, ctl, 0);
  REQUIRE(r.trajectories.size() == 2);
  CHECK(r.trajectories[0].points.front().step == 0);
  CHECK(r.trajectories[0].points.front().position.x == doctest::Approx(0.0));
  // Agent 0's last row is the step it came within 0.3 m of its goal (ORCA slows down in
  // the last metre: preferred velocity goal - position, clipped to 1 m/s).
  const auto& last = r.trajectories[0].points.back();
  CHECK(last.step * 0.25 == doctest::Approx(r.agents[0].time_to_goal));
  CHECK(cg::norm(last.position - Vec2{2, 0}) < 0.3);
  CHECK(cg::norm(r.trajectories[0].points[last.step - 1].position - Vec2{2, 0}) >= 0.3);
  CHECK(r.trajectories[1].points.size() == static_cast<std::size_t>(r.steps) + 1);
  CHECK(r.agents[1].outcome == cg::Outcome::Success);
  CHECK(r.agents[0].outcome == cg::Outcome::Success);
}

TEST_CASE("a learner's policy plugs into run_episode for \"policy\" agents") {
  cg::Scene scene = cg::load_scene(kScenes + "/circle_crossing.toml");
  for (auto& g : scene.generators) g.agent.controller = "policy";
  // Without a policy or an expert override, policy agents are an input error.
  CHECK_THROWS_AS(cg::run_episode(scene, 0), cg::InputError);
  struct Still : cg::Controller {
    void act(const cg::World&, std::span<const int>, std::span<Vec2> actions) override {
      for (auto& a : actions) a = {0, 0};
    }
  };
  int made = 0;
  const auto r = cg::run_episode(scene, 3, {}, [&](const cg::World&) {
    ++made;
    return std::make_unique<Still>();
  });
  CHECK(made == 1);
  for (const auto& o : r.agents) CHECK(o.outcome == cg::Outcome::Timeout);
  // The expert override runs them with ORCA instead.
  cg::EpisodeOptions opt;
  opt.expert_override = "orca";
  const auto e = cg::run_episode(scene, 3, opt);
  for (const auto& o : e.agents) CHECK(o.outcome == cg::Outcome::Success);
}

TEST_CASE("social force on circle_crossing gets people home") {
  const cg::Scene scene = cg::load_scene(kScenes + "/circle_crossing.toml");
  cg::EpisodeOptions opt;
  opt.expert_override = "social_force";
  const auto results = cg::run_episodes(scene, 0, 20, opt, 1);
  const cg::EpisodeSummary s = cg::summarize(results);
  int reached = 0;
  for (const auto& r : results)
    for (const auto& o : r.agents) reached += o.reached;
  // Home, but not without touching: its people brush each other (collision 0.75 with true
  // radii; 0 while the 1 cm skin hid the contacts).
  MESSAGE("social force, 20 seeds: reached " << reached << " of " << s.agent_episodes << ", success " << s.success_rate
                                             << ", collision " << s.collision_rate << ", min separation "
                                             << s.min_separation);
  CHECK(reached >= 0.9 * s.agent_episodes);
}

TEST_CASE("crowdgail expert writes trajectories and the summary; thread count changes nothing") {
  const fs::path dir = cg::test::fresh_dir("expert");
  const std::string scene = kScenes + "/circle_crossing.toml";
  const std::string a = (dir / "a.csv").string(), b = (dir / "b.csv").string(), j = (dir / "s.json").string();
  REQUIRE(run_cli("expert --scene " + scene + " --episodes 4 --seed 10 --out " + a + " --json " + j) == 0);
  REQUIRE(run_cli("expert --scene " + scene + " --episodes 4 --seed 10 --threads 2 --out " + b) == 0);
  CHECK(cg::read_file(a) == cg::read_file(b));
  const cg::TrajectorySet set = cg::read_trajectory_csv(a);
  CHECK(set.episodes() == std::vector<int>{10, 11, 12, 13});  // episode id = scene seed
  CHECK(set.trajectories.size() == 20);
  const auto s = nlohmann::json::parse(cg::read_file(j));
  for (const char* key : {"episodes", "agents", "success_rate", "collision_rate", "timeout_rate", "mean_time_to_goal",
                          "comfort_violation_step_rate", "min_separation"})
    CHECK_MESSAGE(s.contains(key), key);
  CHECK(s["episodes"] == 4);
  CHECK(s["agents"] == 20);
  CHECK(s["success_rate"] == 1.0);
  // Bad input: exit status 2, and no output file left behind.
  const std::string c = (dir / "c.csv").string();
  CHECK(run_cli("expert --scene " + scene + " --episodes 0 --out " + c) == 2);
  CHECK(run_cli("expert --scene " + scene + " --episodes 2 --policy rvo --out " + c) == 2);
  CHECK(run_cli("expert --scene " + (dir / "missing.toml").string() + " --episodes 2 --out " + c) == 2);
  CHECK(run_cli("expert --scene " + scene + " --episodes 2 --seed -1 --out " + c) == 2);
  CHECK_FALSE(fs::exists(c));
  fs::remove_all(dir);
}

TEST_CASE("merge_trajectories: moving the results out gives the set a copy gives") {
  const cg::Scene scene = cg::load_scene(kScenes + "/circle_crossing.toml");
  std::vector<cg::EpisodeResult> results = cg::run_episodes(scene, 5, 3, {}, 1);
  const std::string copied = cg::format_trajectory_csv(cg::merge_trajectories(results));
  REQUIRE(copied.size() > 100);
  const std::size_t outcomes = results[0].agents.size();
  CHECK(cg::format_trajectory_csv(cg::merge_trajectories(std::move(results))) == copied);
  REQUIRE(results.size() == 3);  // documented: everything but the trajectories stays
  CHECK(results[0].trajectories.empty());
  CHECK(results[0].agents.size() == outcomes);
}

TEST_CASE("crowdgail starts without render/'s libraries and runs render, reproduce and the help in crowdgail-draw") {
  const fs::path dir = cg::test::fresh_dir("expert_draw");
  // The dynamic loader's list of what the program loads (what ldd prints), without running it.
  const std::string libs = (dir / "libs.txt").string();
  REQUIRE(std::system(("LD_TRACE_LOADED_OBJECTS=1 " + std::string(CROWDGAIL_BIN) + " >" + libs).c_str()) == 0);
  const std::string loaded = cg::read_file(libs);
  CHECK(loaded.find("libbox2d") != std::string::npos);
  for (const char* heavy : {"libavcodec", "libavformat", "libOSMesa", "libLLVM", "libfreetype", "libpng"})
    CHECK_MESSAGE(loaded.find(heavy) == std::string::npos, heavy);
  // The bare help lists every command, those of crowdgail-draw included.
  const std::string help = (dir / "help.txt").string();
  REQUIRE(run_cli("--help", help) == 0);
  const std::string text = cg::read_file(help);
  for (const char* command : {"expert", "train", "eval", "render", "reproduce"})
    CHECK_MESSAGE(text.find(std::string("\n  ") + command + " ") != std::string::npos, command);
  const std::string png = (dir / "scene.png").string();
  REQUIRE(run_cli("render scene --scene " + kScenes + "/circle_crossing.toml --out " + png) == 0);
  CHECK(cg::read_file(png).substr(1, 3) == "PNG");
  CHECK(run_cli("exprt --episodes 2") == 2);  // a misspelt command: crowdgail-draw's parse error
  CHECK(run_cli("") == 2);                     // no command
  fs::remove_all(dir);
}

TEST_CASE("the audit's collisions are among the World's contacts; the World sees substeps too") {
  // ORCA with RVO2's rule (stopped neighbours take half) touches: contacts to compare.
  // The audit sees the recorded steps and the linear motion between them; the World each
  // of the 4 substeps, so it also finds brushes that end before the step does.
  cg::Scene scene = cg::load_scene(kScenes + "/circle_crossing.toml");
  scene.orca.stopped_as_obstacle = false;
  const auto results = cg::run_episodes(scene, 0, 500, {}, 2);
  int world_steps = 0, audit_steps = 0, same_steps = 0, world_pairs = 0, audit_pairs = 0, same_pairs = 0;
  for (const auto& r : results) {
    std::set<std::tuple<int, int, int>> w, a;
    std::set<std::pair<int, int>> wp, ap;
    for (const auto& c : r.contacts) w.insert({c.step, c.a, c.b}), wp.insert({c.a, c.b});
    for (const auto& e : r.audit.collisions) a.insert({e.step, e.a, e.b}), ap.insert({e.a, e.b});
    world_steps += w.size(), audit_steps += a.size(), world_pairs += wp.size(), audit_pairs += ap.size();
    for (const auto& k : w) same_steps += a.count(k);
    for (const auto& k : wp) same_pairs += ap.count(k);
    for (const auto& e : r.audit.collisions) {
      // The World's contact of that pair and step is at least as deep as the sample shows
      // (a collision between samples may be deeper on the chord than on Box2D's path).
      const auto it = std::find_if(r.contacts.begin(), r.contacts.end(),
                                   [&](const cg::Contact& c) { return c.step == e.step && c.a == e.a && c.b == e.b; });
      CAPTURE(r.episode);
      CAPTURE(e.step);
      REQUIRE(it != r.contacts.end());
      if (e.t == e.step * scene.time_step) CHECK(it->depth >= -e.distance - 1e-12);  // at the sample
    }
    for (const auto& o : r.agents)
      CHECK(o.collided ==
            (o.contact || std::any_of(r.audit.collisions.begin(), r.audit.collisions.end(),
                                      [&](const cg::AuditEvent& e) { return e.a == o.agent || e.b == o.agent; })));
  }
  MESSAGE("pair-steps: world " << world_steps << ", audit " << audit_steps << ", both " << same_steps
                               << "; pair-episodes: world " << world_pairs << ", audit " << audit_pairs << ", both "
                               << same_pairs);
  // Measured: World 77 pair-steps in 44 pair-episodes, audit 52 in 42, every one the World's.
  CHECK(audit_pairs > 0);
  CHECK(same_steps == audit_steps);
  CHECK(same_pairs == audit_pairs);
  CHECK(world_pairs >= audit_pairs);
  CHECK(world_pairs <= audit_pairs + audit_pairs / 10);
}
