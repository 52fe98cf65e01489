// Social force model: each force term against a hand-computed value, the elliptical
// potential's gradient against central differences, field-of-view weighting, walls, groups,
// and two agents passing without overlap under a kinematic integration (x += v dt).
#include <doctest/doctest.h>

#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include "sim/experts/social_force.h"
#include "sim/util/errors.h"

using cg::Obstacle;
using cg::SocialForceAgent;
using cg::SocialForceModel;
using cg::SocialForceParams;
using cg::Vec2;

namespace {

constexpr double kDt = 0.25;  // s

SocialForceAgent make_agent(Vec2 pos, Vec2 goal, Vec2 vel = {}) {
  SocialForceAgent a;
  a.position = pos;
  a.goal = goal;
  a.velocity = vel;
  return a;
}

std::vector<int> all_ids(std::size_t n) {
  std::vector<int> ids(n);
  for (std::size_t i = 0; i < n; ++i) ids[i] = static_cast<int>(i);
  return ids;
}

Obstacle segment(Vec2 a, Vec2 b) {
  Obstacle o;
  o.kind = Obstacle::Kind::Segment;
  o.vertices = {a, b};
  o.where = {"sf.toml", 4, 2};
  return o;
}

/// PySocialForce's potential V(r) = V0 exp(-b/sigma), b from r = r_a - r_b and s.
double potential(const SocialForceParams& p, Vec2 r, Vec2 s) {
  const double sum = cg::norm(r) + cg::norm(r - s);
  const double b = 0.5 * std::sqrt(sum * sum - cg::norm_sq(s));
  return p.agent_strength * std::exp(-b / p.agent_range);
}

}  // namespace

TEST_CASE("goal attraction relaxes toward v_pref along the goal direction") {
  SocialForceParams p;
  p.slowdown_distance = 0.0;
  const SocialForceModel model(p, {});
  std::vector<SocialForceAgent> agents{make_agent({0, 0}, {5, 0})};
  agents[0].v_pref = 1.2;
  // F = (1.2 (1, 0) - 0) / 0.5 = (2.4, 0) m/s^2; v = F dt = (0.6, 0).
  const cg::SocialForces f = model.forces(agents, 0, kDt);
  CHECK(f.goal.x == doctest::Approx(2.4));
  CHECK(f.goal.y == doctest::Approx(0.0));
  std::vector<Vec2> v(1);
  model.compute(agents, all_ids(1), kDt, v);
  CHECK(v[0].x == doctest::Approx(0.6));
  // Iterating converges to v_pref; the speed never exceeds 1.3 v_pref.
  for (int i = 0; i < 40; ++i) {
    agents[0].velocity = v[0];
    model.compute(agents, all_ids(1), kDt, v);
    CHECK(cg::norm(v[0]) <= 1.3 * 1.2 + 1e-12);
  }
  CHECK(v[0].x == doctest::Approx(1.2));
}

TEST_CASE("desired speed ramps down within slowdown_distance of the goal") {
  const SocialForceModel model(SocialForceParams{}, {});  // slowdown_distance 1 m
  std::vector<SocialForceAgent> agents{make_agent({0, 0}, {0.4, 0})};
  // speed 1.0 * 0.4 / 1 = 0.4: F = 0.4 / 0.5 = 0.8 m/s^2.
  CHECK(model.forces(agents, 0, kDt).goal.x == doctest::Approx(0.8));
}

TEST_CASE("agent repulsion matches the hand-computed value and direction") {
  // b is still (s = 0) so 2b = 2|r|: f = agent_factor (V0/sigma) exp(-|r|/sigma) r_hat.
  const SocialForceParams p;
  const SocialForceModel model(p, {});
  std::vector<SocialForceAgent> agents{make_agent({0, 0}, {10, 0}), make_agent({1, 0}, {1, 5})};
  const double expected = 1.5 * 2.1 / 0.3 * std::exp(-1.0 / 0.3);  // 0.374578 m/s^2
  CHECK(expected == doctest::Approx(0.374578).epsilon(1e-5));
  const cg::SocialForces f = model.forces(agents, 0, kDt);
  CHECK(f.agents.x == doctest::Approx(-expected).epsilon(1e-12));  // pushed away, -x
  CHECK(f.agents.y == doctest::Approx(0.0));
  // Agent 1 faces +y, so agent 0 is at 90 degrees: within the 200 degree field of view.
  const cg::SocialForces g = model.forces(agents, 1, kDt);
  CHECK(g.agents.x == doctest::Approx(expected).epsilon(1e-12));
}

TEST_CASE("moving neighbour: analytic gradient equals central differences of the potential") {
  const SocialForceParams p;
  const SocialForceModel model(p, {});
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-2.0, 2.0);
  int checked = 0;
  for (int trial = 0; trial < 50; ++trial) {
    // b moves toward a varied goal; a faces its goal so that b is in view or not.
    SocialForceAgent a = make_agent({0, 0}, {u(rng), u(rng)});
    SocialForceAgent b = make_agent({u(rng), u(rng)}, {u(rng), u(rng)}, {u(rng) * 0.5, u(rng) * 0.5});
    if (cg::norm(b.position) < 0.3) continue;
    std::vector<SocialForceAgent> agents{a, b};
    const Vec2 r = a.position - b.position;
    const Vec2 s = kDt * cg::norm(b.velocity) * cg::normalized(b.goal - b.position);
    const double h = 1e-6;
    const Vec2 grad{(potential(p, r + Vec2{h, 0}, s) - potential(p, r - Vec2{h, 0}, s)) / (2 * h),
                    (potential(p, r + Vec2{0, h}, s) - potential(p, r - Vec2{0, h}, s)) / (2 * h)};
    Vec2 fab = -grad;
    const Vec2 e = cg::normalized(a.goal - a.position);
    const double cos_phi = std::cos(100.0 * std::numbers::pi / 180.0);
    const double w = cg::dot(e, -fab) > cg::norm(fab) * cos_phi ? 1.0 : 0.5;
    const Vec2 expected = 1.5 * w * fab;
    const Vec2 got = model.forces(agents, 0, kDt).agents;
    CHECK(cg::norm(got - expected) <= 1e-6 * std::max(1.0, cg::norm(expected)));
    ++checked;
  }
  CHECK(checked > 30);
}

TEST_CASE("field of view: forces from behind are weighted by 0.5") {
  const SocialForceModel model(SocialForceParams{}, {});
  const double full = 1.5 * 2.1 / 0.3 * std::exp(-1.0 / 0.3);
  // Neighbour at angle theta from a's heading (+x), 1 m away, standing still.
  auto force_at = [&](double theta_deg) {
    const double t = theta_deg * std::numbers::pi / 180.0;
    std::vector<SocialForceAgent> agents{make_agent({0, 0}, {10, 0}), make_agent({std::cos(t), std::sin(t)}, {5, 5})};
    agents[1].goal = agents[1].position;  // no desired direction: s = 0
    return cg::norm(model.forces(agents, 0, kDt).agents);
  };
  CHECK(force_at(0) == doctest::Approx(full));
  CHECK(force_at(99) == doctest::Approx(full));
  CHECK(force_at(101) == doctest::Approx(0.5 * full));
  CHECK(force_at(180) == doctest::Approx(0.5 * full));
  CHECK(force_at(-99) == doctest::Approx(full));
}

TEST_CASE("wall repulsion from the nearest point of a segment and of a box") {
  const SocialForceParams p;
  const std::vector<Obstacle> walls{segment({-5, 0}, {5, 0})};
  const SocialForceModel model(p, walls);
  std::vector<SocialForceAgent> agents{make_agent({1, 0.5}, {1, 5})};
  // r_aB = (0, 0.5): F = wall_factor (U0/R) exp(-0.5/R) (0, 1) = 3 * 50 * exp(-2.5).
  const cg::SocialForces f = model.forces(agents, 0, kDt);
  CHECK(f.obstacles.x == doctest::Approx(0.0));
  CHECK(f.obstacles.y == doctest::Approx(150.0 * std::exp(-2.5)).epsilon(1e-12));
  // Beyond the segment's end the nearest point is the end point.
  agents[0].position = {5.3, 0.4};
  const cg::SocialForces g = model.forces(agents, 0, kDt);
  CHECK(g.obstacles.x == doctest::Approx(150.0 * std::exp(-2.5) * 0.6).epsilon(1e-12));
  CHECK(g.obstacles.y == doctest::Approx(150.0 * std::exp(-2.5) * 0.8).epsilon(1e-12));
  // A box: at its corner's diagonal, and from inside, toward the nearest side.
  Obstacle bx;
  bx.kind = Obstacle::Kind::Box;
  bx.vertices = {{0, 0}, {2, 0}, {2, 1}, {0, 1}};
  const SocialForceModel boxed(p, std::vector<Obstacle>{bx});
  agents[0].position = {2.3, 1.4};
  const Vec2 fb = boxed.forces(agents, 0, kDt).obstacles;
  CHECK(fb.x == doctest::Approx(150.0 * std::exp(-2.5) * 0.6).epsilon(1e-12));
  CHECK(fb.y == doctest::Approx(150.0 * std::exp(-2.5) * 0.8).epsilon(1e-12));
  agents[0].position = {1.0, 0.9};
  const Vec2 fi = boxed.forces(agents, 0, kDt).obstacles;
  CHECK(fi.y > 0.0);  // out through the top side, 0.1 m away
  CHECK(std::fabs(fi.x) < 1e-12);
  // Obstacles beyond neighbor_dist are ignored.
  agents[0].position = {1.0, 6.0};
  CHECK(model.forces(agents, 0, kDt).obstacles == Vec2{0, 0});
}

TEST_CASE("an agent walking along a wall is deflected away from it and never touches it") {
  const std::vector<Obstacle> walls{segment({-5, 0}, {5, 0})};
  const SocialForceModel model(SocialForceParams{}, walls);
  std::vector<SocialForceAgent> agents{make_agent({-4, 0.45}, {4, 0.1})};  // goal hugs the wall
  std::vector<Vec2> v(1);
  double min_y = 1e300;
  for (int s = 0; s < 60; ++s) {
    model.compute(agents, all_ids(1), kDt, v);
    agents[0].velocity = v[0];
    agents[0].position += v[0] * kDt;
    min_y = std::min(min_y, agents[0].position.y);
  }
  CHECK(min_y > 0.3);  // radius 0.3: never touches the wall
  CHECK(agents[0].position.x > 3.0);
}

TEST_CASE("two agents pass each other without overlapping") {
  // Lanes 0.5 m apart: radii 0.3 would overlap by 0.1 m walking straight; the repulsion
  // deflects both. (With PySocialForce's defaults a near head-on meeting does overlap: the
  // model is soft, the Box2D world resolves the contact; see docs/experts.md.)
  auto min_distance = [](double agent_factor) {
    SocialForceParams p;
    p.agent_factor = agent_factor;
    const SocialForceModel model(p, {});
    std::vector<SocialForceAgent> agents{make_agent({-4, 0.25}, {4, 0.25}), make_agent({4, -0.25}, {-4, -0.25})};
    std::vector<Vec2> v(2);
    double min_dist = 1e300;
    for (int s = 0; s < 80; ++s) {
      model.compute(agents, all_ids(2), kDt, v);
      for (int i = 0; i < 2; ++i) {
        agents[i].velocity = v[i];
        agents[i].position += v[i] * kDt;
      }
      min_dist = std::min(min_dist, cg::norm(agents[0].position - agents[1].position));
    }
    CHECK(cg::norm(agents[0].position - agents[0].goal) < 0.05);
    CHECK(cg::norm(agents[1].position - agents[1].goal) < 0.05);
    return min_dist;
  };
  CHECK(min_distance(1.5) >= 0.6);
  CHECK(min_distance(0.0) < 0.6);  // without the agent force they would collide
}

TEST_CASE("invisible agents exert no force but feel the others") {
  const SocialForceModel model(SocialForceParams{}, {});
  std::vector<SocialForceAgent> agents{make_agent({0, 0}, {10, 0}), make_agent({1, 0}, {1, 5})};
  agents[1].visible = false;
  CHECK(model.forces(agents, 0, kDt).agents == Vec2{0, 0});
  CHECK(model.forces(agents, 1, kDt).agents.x > 0.0);
}

TEST_CASE("group coherence pulls a straggler toward the group centre") {
  SocialForceParams p;
  const SocialForceModel model(p, {});
  std::vector<SocialForceAgent> agents{make_agent({0, 0}, {0, 10}), make_agent({0.8, 0}, {0, 10}),
                                       make_agent({4, 0}, {0, 10})};
  for (auto& a : agents) a.group = 7;
  // Centre (1.6, 0); agent 2 is 2.4 m from it (> threshold (3 - 1)/2 = 1): unit pull * 2.
  const cg::SocialForces f = model.forces(agents, 2, kDt);
  CHECK(f.group.x == doctest::Approx(-2.0));
  CHECK(f.group.y == doctest::Approx(0.0));
  // Agent 1 is 0.8 m from the centre: within the threshold, no pull; members 0.8 m apart
  // are beyond the 0.5 m repulsion range.
  CHECK(model.forces(agents, 1, kDt).group == Vec2{0, 0});
  // Two members 0.3 m apart repel by group_repulsion * (r_a - r_j).
  agents[1].position = {0.3, 0};
  const cg::SocialForces g = model.forces(agents, 0, kDt);
  // Agent 0: centre 4.3/3 m ahead (> 1 m): +2 coherence, -0.3 repulsion from agent 1.
  CHECK(g.group.x == doctest::Approx(2.0 - 0.3));
  // No group id: no group force.
  for (auto& a : agents) a.group = -1;
  CHECK(model.forces(agents, 2, kDt).group == Vec2{0, 0});
}

TEST_CASE("compute's neighbour grid gives exactly the brute-force forces; determinism") {
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> u(-15.0, 15.0), vel(-1.0, 1.0);
  std::vector<SocialForceAgent> agents;
  for (int i = 0; i < 300; ++i) {
    SocialForceAgent a = make_agent({u(rng), u(rng)}, {u(rng), u(rng)}, {vel(rng), vel(rng)});
    a.visible = i % 11 != 0;
    a.group = i % 17 == 0 ? i % 3 : -1;
    agents.push_back(a);
  }
  const std::vector<Obstacle> walls{segment({-16, -16}, {16, -16}), segment({-16, 16}, {16, 16})};
  const SocialForceModel model(SocialForceParams{}, walls);
  std::vector<Vec2> v(agents.size()), w(agents.size());
  model.compute(agents, all_ids(agents.size()), kDt, v);
  model.compute(agents, all_ids(agents.size()), kDt, w);
  CHECK(v == w);
  int mismatches = 0;
  for (std::size_t i = 0; i < agents.size(); ++i) {
    const Vec2 f = model.forces(agents, static_cast<int>(i), kDt).total();
    const Vec2 expected = cg::clip_length(agents[i].velocity + f * kDt, 1.3 * agents[i].v_pref);
    mismatches += !(expected == v[i]);
  }
  CHECK(mismatches == 0);
}

TEST_CASE("bad parameters and obstacles are InputErrors") {
  SocialForceParams p;
  p.relaxation_time = 0.0;
  CHECK_THROWS_WITH_AS(SocialForceModel(p, {}), doctest::Contains("social_force.relaxation_time"), cg::InputError);
  SocialForceParams q;
  q.agent_range = std::nan("");
  CHECK_THROWS_AS(SocialForceModel(q, {}), cg::InputError);
  Obstacle bad = segment({0, 0}, {1, 1});
  bad.vertices.pop_back();
  CHECK_THROWS_WITH_AS(SocialForceModel(SocialForceParams{}, std::vector<Obstacle>{bad}),
                       doctest::Contains("sf.toml:4:2: obstacle has 1 vertices"), cg::InputError);
}
