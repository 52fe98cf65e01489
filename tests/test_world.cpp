// The Box2D World: velocity actions, contacts that never let bodies pass through each
// other or through walls (and are all recorded), goal handling, replay bodies. Scenes are
// built in code here.
#include <doctest/doctest.h>

#include <box2d/b2_common.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "sim/world.h"

namespace {

using cg::AgentDef;
using cg::Obstacle;
using cg::Scene;
using cg::Vec2;
using cg::World;

/// Deepest overlap (m) of bodies in contact: Box2D's time of impact parks bullets up to
/// 3 linear slops deep (b2_linearSlop = 0.005 m), plus float rounding.
constexpr double kMinSurface = -3.0 * b2_linearSlop - 1e-4;

AgentDef agent(int id, Vec2 start, Vec2 goal, double radius = 0.3, double v_pref = 1.0) {
  AgentDef a;
  a.id = id;
  a.start = start;
  a.goal = goal;
  a.radius = radius;
  a.v_pref = v_pref;
  return a;
}

Scene open_scene(int substeps = 4) {
  Scene s;
  s.name = "test";
  s.time_step = 0.25;
  s.time_limit = 25.0;
  s.substeps = substeps;
  return s;
}

/// Minimum surface distance (m) between active agents.
double min_pair_surface(const World& w) {
  double best = std::numeric_limits<double>::infinity();
  const auto& st = w.states();
  const auto& ag = w.agents();
  for (int i = 0; i < w.num_agents(); ++i)
    for (int j = i + 1; j < w.num_agents(); ++j) {
      if (!st[i].active || !st[j].active) continue;
      best = std::min(best, cg::norm(st[i].position - st[j].position) - ag[i].radius - ag[j].radius);
    }
  return best;
}

/// Checks that every overlap of two active agents at the end of the last step is one of
/// the World's contacts of that step, at least as deep; returns how many there were.
int check_overlaps_recorded(const World& w) {
  int overlaps = 0;
  const auto& st = w.states();
  const auto& ag = w.agents();
  for (int i = 0; i < w.num_agents(); ++i)
    for (int j = i + 1; j < w.num_agents(); ++j) {
      if (!st[i].active || !st[j].active) continue;
      const double d = cg::norm(st[j].position - st[i].position) - (ag[i].radius + ag[j].radius);
      if (!(d < 0.0)) continue;
      ++overlaps;
      const auto& c = w.contacts();
      const auto it = std::find_if(
          c.begin(), c.end(), [&](const cg::Contact& k) { return k.step == w.step_index() && k.a == i && k.b == j; });
      CAPTURE(i);
      CAPTURE(j);
      CAPTURE(w.step_index());
      REQUIRE(it != c.end());
      CHECK(it->depth >= -d - 1e-12);
    }
  return overlaps;
}

/// Distance (m) from point p to segment ab.
double point_segment(Vec2 p, Vec2 a, Vec2 b) {
  const Vec2 ab = b - a;
  const double t = std::clamp(cg::dot(p - a, ab) / cg::norm_sq(ab), 0.0, 1.0);
  return cg::norm(p - (a + ab * t));
}

/// Actions pointing each agent straight at its goal at full speed.
std::vector<Vec2> toward_goals(const World& w) {
  std::vector<Vec2> act(w.num_agents());
  for (int i = 0; i < w.num_agents(); ++i)
    act[i] = cg::clip_length((w.agents()[i].goal - w.states()[i].position) * 100.0, 1.0);
  return act;
}

}  // namespace

TEST_CASE("an action is a velocity scaled by v_pref, clipped to the unit disc") {
  Scene s = open_scene();
  World w(s, {agent(0, {0, 0}, {100, 0}, 0.3, 1.5), agent(1, {0, 5}, {100, 5}, 0.3, 2.0)});
  const std::vector<Vec2> act = {{0.5, 0.0}, {1.0, 1.0}};
  w.step(act);
  CHECK(w.step_index() == 1);
  CHECK(w.time() == doctest::Approx(0.25));
  // Agent 0: 0.5 * 1.5 m/s for 0.25 s.
  CHECK(w.states()[0].position.x == doctest::Approx(0.1875).epsilon(1e-5));
  CHECK(w.states()[0].velocity.x == doctest::Approx(0.75).epsilon(1e-5));
  // Agent 1: (1,1) is clipped to length 1, then scaled by 2 m/s.
  CHECK(cg::norm(w.states()[1].velocity) == doctest::Approx(2.0).epsilon(1e-5));
  CHECK(w.states()[1].velocity.x == doctest::Approx(std::sqrt(2.0)).epsilon(1e-5));
}

TEST_CASE("agents driven head-on into each other never sink in beyond Box2D's slop") {
  for (int substeps : {1, 4, 10}) {
    CAPTURE(substeps);
    Scene s = open_scene(substeps);
    // Two agents aimed at each other's start, plus an off-centre pair that glances.
    World w(s, {agent(0, {-3, 0}, {3, 0}), agent(1, {3, 0}, {-3, 0}, 0.3, 1.7), agent(2, {-3, 2}, {3, 2.3}, 0.4),
                agent(3, {3, 2.3}, {-3, 2}, 0.25)});
    double worst = std::numeric_limits<double>::infinity();
    int overlaps = 0;
    for (int k = 0; k < 60; ++k) {
      w.step(toward_goals(w));
      worst = std::min(worst, min_pair_surface(w));
      overlaps += check_overlaps_recorded(w);
    }
    CHECK(worst >= kMinSurface);
    CHECK(worst < 0.0);  // they did meet, and touching bodies overlap: a contact
    CHECK(overlaps > 0);
    // Nobody tunnelled: the head-on pair keeps its order along x.
    CHECK(w.states()[0].position.x < w.states()[1].position.x);
  }
}

TEST_CASE("a crowd pushed into one point sinks in at most 4 cm and separates when it stops") {
  Scene s = open_scene();
  std::vector<AgentDef> agents;
  int id = 0;
  for (int r = 0; r < 7; ++r)
    for (int c = 0; c < 7; ++c) agents.push_back(agent(id++, {-6.0 + 2.0 * c, -6.0 + 2.0 * r}, {0, 0}, 0.3, 1.3));
  World w(s, agents);
  double worst = std::numeric_limits<double>::infinity();
  for (int k = 0; k < 80; ++k) {
    w.step(toward_goals(w));
    worst = std::min(worst, min_pair_surface(w));
    check_overlaps_recorded(w);
  }
  // Every agent re-imposes its velocity before each substep (an unbounded push), and the
  // first to reach (0, 0) stops there as an immovable kinematic body, so a sustained crush
  // sinks in deeper than a head-on pair (3.3 cm with the World's 16 velocity / 6 position
  // iterations and true radii); the position solver removes it once they stop pushing.
  MESSAGE("crush: deepest overlap " << worst << " m");
  CHECK(worst >= -0.04);
  CHECK(worst < 0.02);
  const std::vector<Vec2> rest(w.num_agents());
  for (int k = 0; k < 8; ++k) w.step(rest);
  CHECK(min_pair_surface(w) >= kMinSurface);
}

TEST_CASE("agents never pass through walls: segments, boxes and polygons") {
  Scene s = open_scene(2);
  Obstacle seg;
  seg.kind = Obstacle::Kind::Segment;
  seg.vertices = {{2, -3}, {2, 3}};
  Obstacle box;
  box.kind = Obstacle::Kind::Box;
  box.vertices = {{-3, -3}, {-2, -3}, {-2, 3}, {-3, 3}};
  Obstacle oct;  // a 10-gon: more vertices than one Box2D polygon holds
  oct.kind = Obstacle::Kind::Polygon;
  for (int k = 0; k < 10; ++k)
    oct.vertices.push_back({0.5 * std::cos(k * 0.6283185307), 6 + 0.5 * std::sin(k * 0.6283185307)});
  s.obstacles = {seg, box, oct};
  // Fast agents aimed through each obstacle (3 m/s: 0.375 m per substep).
  World w(s, {agent(0, {0, 0}, {10, 0}, 0.3, 3.0), agent(1, {0, 1}, {-10, 1}, 0.3, 3.0),
              agent(2, {0, 9}, {0, 0}, 0.2, 3.0)});
  double worst_seg = 1e9, worst_box = 1e9, worst_poly = 1e9;
  for (int k = 0; k < 40; ++k) {
    w.step(toward_goals(w));
    const auto& st = w.states();
    worst_seg = std::min(worst_seg, point_segment(st[0].position, {2, -3}, {2, 3}) - 0.3);
    worst_box = std::min(worst_box, (st[1].position.x - (-2.0)) - 0.3);  // right face at x = -2
    worst_poly = std::min(worst_poly, cg::norm(st[2].position - Vec2{0, 6}) - 0.5 - 0.2);
    CHECK(st[0].position.x < 2.0);
    CHECK(st[1].position.x > -2.0);
    CHECK(st[2].position.y > 6.0);
  }
  CHECK(worst_seg >= kMinSurface);
  CHECK(worst_seg < 0.05);
  CHECK(worst_box >= kMinSurface);
  CHECK(worst_box < 0.05);
  // The 10-gon's edges lie inside its circumcircle by up to 0.5 (1 - cos 18 deg) = 0.024 m.
  CHECK(worst_poly >= -0.025 + kMinSurface);
  CHECK(worst_poly < 0.05);
}

TEST_CASE("on_goal: stop halts, continue keeps acting, remove leaves the world") {
  Scene s = open_scene();
  AgentDef stop = agent(0, {0, 0}, {2, 0});
  stop.on_goal = cg::OnGoal::Stop;
  AgentDef cont = agent(1, {0, 3}, {2, 3});
  cont.on_goal = cg::OnGoal::Continue;
  AgentDef rem = agent(2, {0, 6}, {2, 6});
  rem.on_goal = cg::OnGoal::Remove;
  World w(s, {stop, cont, rem});
  const std::vector<Vec2> east(3, Vec2{1, 0});
  for (int k = 0; k < 8; ++k) w.step(east);  // 2 m at 1 m/s
  const auto& st = w.states();
  for (int i = 0; i < 3; ++i) {
    CAPTURE(i);
    CHECK(st[i].reached);
    // Within radius 0.3 of x = 2 first after 1.75 s (x = 1.75).
    CHECK(st[i].reach_time == doctest::Approx(1.75));
  }
  CHECK(st[0].position.x == doctest::Approx(1.75).epsilon(1e-5));  // stopped at 1.75
  CHECK(st[0].velocity.x == doctest::Approx(0.0));
  CHECK(st[1].position.x == doctest::Approx(2.0).epsilon(1e-5));  // kept going
  CHECK_FALSE(st[2].active);
  CHECK(st[2].position.x == doctest::Approx(1.75).epsilon(1e-5));  // where it left
  CHECK_FALSE(w.done());  // the "continue" agent is never done before the time limit
  while (!w.done()) w.step(east);
  CHECK(w.time() == doctest::Approx(25.0));
  CHECK(w.step_index() == 100);
}

TEST_CASE("done() when every agent stopped or left") {
  Scene s = open_scene();
  AgentDef a = agent(0, {0, 0}, {1, 0});
  AgentDef b = agent(1, {0, 2}, {1, 2});
  b.on_goal = cg::OnGoal::Remove;
  World w(s, {a, b});
  int steps = 0;
  while (!w.done()) {
    w.step(toward_goals(w));
    ++steps;
  }
  CHECK(steps == 3);  // 0.75 m covered: within 0.3 m of the goal
}

TEST_CASE("a stopped agent is an obstacle others cannot pass through") {
  Scene s = open_scene();
  AgentDef still = agent(0, {0, 0}, {0, 0});  // starts at its goal: stops at once
  World w(s, {still, agent(1, {-4, 0}, {4, 0})});
  CHECK(w.states()[0].reached);
  double worst = 1e9;
  for (int k = 0; k < 40; ++k) {
    w.step(toward_goals(w));
    worst = std::min(worst, min_pair_surface(w));
  }
  CHECK(worst >= kMinSurface);
  CHECK(w.states()[1].position.x < 0.0);
}

TEST_CASE("replay agents are kinematic: they follow targets and push dynamic agents") {
  Scene s = open_scene();
  AgentDef r = agent(0, {-2, 0}, {5, 0});
  r.controller = "replay";
  World w(s, {r, agent(1, {1, 0}, {1, 10})});  // agent 1 stands (action 0) in the way
  const std::vector<Vec2> none(2, Vec2{});
  for (int k = 1; k <= 12; ++k) {
    const Vec2 target{-2.0 + 0.25 * k, 0.0};
    w.set_replay_target(0, target);
    w.step(none);
    CHECK(w.states()[0].position.x == doctest::Approx(target.x).epsilon(1e-6));
    CHECK(w.states()[0].velocity.x == doctest::Approx(1.0).epsilon(1e-4));
  }
  // The replay body is not deflected; the standing agent got pushed out of its way.
  CHECK(min_pair_surface(w) >= kMinSurface);
  CHECK(w.states()[1].position.x > 1.0);
  CHECK_THROWS_AS(w.set_replay_target(1, {0, 0}), std::invalid_argument);
}

TEST_CASE("bad agent definitions are rejected") {
  Scene s = open_scene();
  CHECK_THROWS_AS(World(s, {agent(0, {NAN, 0}, {1, 0})}), std::invalid_argument);
  CHECK_THROWS_AS(World(s, {agent(0, {0, 0}, {1, 0}, -0.1)}), std::invalid_argument);
  CHECK_THROWS_AS(World(s, {agent(1, {0, 0}, {1, 0})}), std::invalid_argument);
  World w(s, {agent(0, {0, 0}, {1, 0})});
  const std::vector<Vec2> two(2);
  CHECK_THROWS_AS(w.step(two), std::invalid_argument);
}

TEST_CASE("contacts: the World records each overlap with its step, first time and depth") {
  SUBCASE("two agents meeting head-on") {
    Scene s = open_scene();  // 4 substeps of 0.0625 s
    World w(s, {agent(0, {-1, 0}, {5, 0}), agent(1, {1, 0}, {-5, 0})});
    for (int k = 0; k < 3; ++k) w.step(toward_goals(w));
    // 1.4 m apart closing at 2 m/s: they touch at 0.7 s, in step 3 (0.5 .. 0.75 s).
    REQUIRE_FALSE(w.contacts().empty());
    const cg::Contact& c = w.contacts().front();
    CHECK(c.step == 3);
    CHECK(c.t == doctest::Approx(0.75));  // the end of the first substep past 0.7 s
    CHECK(c.a == 0);
    CHECK(c.b == 1);
    CHECK(c.depth > 0.0);
    CHECK(c.depth <= -kMinSurface);
    CHECK_FALSE(c.with_obstacle());
    CHECK(check_overlaps_recorded(w) == 1);
  }
  SUBCASE("an agent walked into a wall: the true segment, no skin") {
    Scene s = open_scene();
    Obstacle wall;
    wall.kind = Obstacle::Kind::Segment;
    wall.vertices = {{1, -2}, {1, 2}};
    s.obstacles = {wall};
    World w(s, {agent(0, {0, 0}, {3, 0})});
    for (int k = 0; k < 8; ++k) w.step(toward_goals(w));
    REQUIRE_FALSE(w.contacts().empty());
    for (const cg::Contact& c : w.contacts()) {
      CHECK(c.b == cg::obstacle_code(0));
      // The depth is the true one: radius minus the centre's distance to the wall.
      CHECK(c.depth > 0.0);
      CHECK(c.depth <= -kMinSurface);
    }
    const double d = (1.0 - w.states()[0].position.x) - 0.3;
    CHECK(d < 0.0);
    CHECK(w.contacts().back().step == 8);
    CHECK(w.contacts().back().depth >= -d);  // the deepest of the step's substeps
  }
  SUBCASE("an agent that stops pressed against a stopped one: a contact at every later step") {
    Scene s = open_scene();
    AgentDef still = agent(0, {0, 0}, {0, 0});   // stopped from the start
    AgentDef late = agent(1, {2, 0}, {0.3, 0});  // reached (within 0.3 m) only when in contact
    World w(s, {still, late});
    for (int k = 0; k < 12; ++k) w.step(toward_goals(w));
    REQUIRE(w.states()[1].reached);
    REQUIRE(min_pair_surface(w) < 0.0);  // Box2D left them overlapping by its slop
    // Neither moves again and Box2D does not collide two kinematic bodies; the World
    // still records the overlap at every step.
    const std::size_t before = w.contacts().size();
    for (int k = 0; k < 3; ++k) {
      w.step(toward_goals(w));
      CHECK(check_overlaps_recorded(w) == 1);
    }
    CHECK(w.contacts().size() == before + 3);
    CHECK(w.contacts().back().depth == doctest::Approx(-min_pair_surface(w)).epsilon(1e-12));
  }
  SUBCASE("a replayed agent walking through a stopped one (kinematic bodies do not collide)") {
    Scene s = open_scene();
    AgentDef r = agent(0, {-2, 0}, {5, 0});
    r.controller = "replay";
    World w(s, {r, agent(1, {0, 0}, {0, 0})});
    const std::vector<Vec2> none(2, Vec2{});
    int overlaps = 0;
    for (int k = 1; k <= 16; ++k) {
      w.set_replay_target(0, {-2.0 + 0.25 * k, 0.0});
      w.step(none);
      overlaps += check_overlaps_recorded(w);
    }
    CHECK(overlaps > 0);
    // Substep m ends at x = -2 + 0.0625 m: overlapping from m = 23 (x = -0.5625, t =
    // 1.4375 s) while |x| < 0.6, 0.6 m deep at x = 0.
    REQUIRE_FALSE(w.contacts().empty());
    CHECK(w.contacts().front().t == doctest::Approx(23 * 0.0625));
    double deepest = 0.0;
    for (const cg::Contact& c : w.contacts()) deepest = std::max(deepest, c.depth);
    CHECK(deepest == doctest::Approx(0.6).epsilon(1e-5));
  }
}
