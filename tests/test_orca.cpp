// ORCA as a pure function: hand-computed half-planes, the collision case, obstacles, the LP
// fallback, neighbour-search exactness, many agents, determinism. Positions are integrated
// kinematically here (x += v dt); the Box2D world is tested elsewhere.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <numbers>
#include <random>
#include <vector>

#include "sim/experts/orca.h"
#include "sim/scene.h"
#include "sim/util/errors.h"

using cg::Obstacle;
using cg::OrcaAgent;
using cg::OrcaParams;
using cg::OrcaSolver;
using cg::Vec2;

namespace {

constexpr double kDt = 0.25;  // s: CrowdNav's control step

OrcaAgent make_agent(Vec2 pos, double radius = 0.3, double v_pref = 1.0) {
  OrcaAgent a;
  a.position = pos;
  a.radius = radius;
  a.max_speed = v_pref;
  return a;
}

std::vector<int> all_ids(std::size_t n) {
  std::vector<int> ids(n);
  for (std::size_t i = 0; i < n; ++i) ids[i] = static_cast<int>(i);
  return ids;
}

double dist_point_segment(Vec2 a, Vec2 b, Vec2 p) {
  const Vec2 ab = b - a;
  const double t = std::clamp(cg::dot(p - a, ab) / cg::norm_sq(ab), 0.0, 1.0);
  return cg::norm(p - (a + t * ab));
}

/// Distance from p to a convex polygon (0 inside).
double dist_point_polygon(const std::vector<Vec2>& poly, Vec2 p) {
  bool inside = true;
  double d = 1e300;
  for (std::size_t i = 0; i < poly.size(); ++i) {
    const Vec2 a = poly[i], b = poly[(i + 1) % poly.size()];
    if (cg::det(b - a, p - a) < 0.0) inside = false;
    d = std::min(d, dist_point_segment(a, b, p));
  }
  return inside ? 0.0 : d;
}

struct Run {
  double min_pair_clearance = 1e300;  ///< m: min over steps and pairs of dist - r_i - r_j
  std::vector<bool> reached;
  std::vector<std::vector<Vec2>> positions;  ///< [step][agent]
};

/// Integrates agents toward their goals with ORCA for `steps` control steps.
Run simulate(const OrcaSolver& solver, std::vector<OrcaAgent> agents, const std::vector<Vec2>& goals, int steps) {
  Run run;
  const std::vector<int> ids = all_ids(agents.size());
  std::vector<Vec2> v(agents.size());
  run.reached.assign(agents.size(), false);
  for (int s = 0; s < steps; ++s) {
    for (std::size_t i = 0; i < agents.size(); ++i)
      agents[i].pref_velocity = cg::orca_pref_velocity(agents[i].position, goals[i]);
    solver.compute(agents, ids, kDt, v);
    for (std::size_t i = 0; i < agents.size(); ++i) {
      agents[i].velocity = v[i];
      agents[i].position += v[i] * kDt;
    }
    for (std::size_t i = 0; i < agents.size(); ++i) {
      if (cg::norm(agents[i].position - goals[i]) < 0.05) run.reached[i] = true;
      for (std::size_t j = i + 1; j < agents.size(); ++j) {
        const double c = cg::norm(agents[i].position - agents[j].position) - agents[i].radius - agents[j].radius;
        run.min_pair_clearance = std::min(run.min_pair_clearance, c);
      }
    }
    std::vector<Vec2> p;
    for (const auto& a : agents) p.push_back(a.position);
    run.positions.push_back(std::move(p));
  }
  return run;
}

Obstacle segment(Vec2 a, Vec2 b) {
  Obstacle o;
  o.kind = Obstacle::Kind::Segment;
  o.vertices = {a, b};
  o.where = {"test.toml", 1, 1};
  return o;
}

Obstacle box(Vec2 lo, Vec2 hi) {
  Obstacle o;
  o.kind = Obstacle::Kind::Box;
  o.vertices = {lo, {hi.x, lo.y}, hi, {lo.x, hi.y}};
  o.where = {"test.toml", 2, 3};
  return o;
}

/// Agents whose velocity from solving everyone together differs from solving each alone
/// with its brute-force neighbours: the max_neighbors nearest visible agents within
/// neighbor_dist by (distance^2, index). The sub-problem keeps the agents in index order, so
/// its ties break as the full one's.
int brute_force_mismatches(const std::vector<OrcaAgent>& agents, const OrcaParams& p) {
  const OrcaSolver solver(p, {});
  std::vector<Vec2> full(agents.size());
  solver.compute(agents, all_ids(agents.size()), kDt, full);
  int count = 0;
  for (std::size_t i = 0; i < agents.size(); ++i) {
    std::vector<std::pair<double, int>> cand;
    for (std::size_t j = 0; j < agents.size(); ++j) {
      const double d2 = cg::norm_sq(agents[j].position - agents[i].position);
      if (j != i && agents[j].visible && d2 < p.neighbor_dist * p.neighbor_dist)
        cand.emplace_back(d2, static_cast<int>(j));
    }
    std::sort(cand.begin(), cand.end());
    cand.resize(std::min(cand.size(), static_cast<std::size_t>(p.max_neighbors)));
    std::vector<int> keep{static_cast<int>(i)};
    for (const auto& c : cand) keep.push_back(c.second);
    std::sort(keep.begin(), keep.end());
    std::vector<OrcaAgent> sub;
    for (int j : keep) sub.push_back(agents[j]);
    const int self = static_cast<int>(std::find(keep.begin(), keep.end(), static_cast<int>(i)) - keep.begin());
    Vec2 v;
    solver.compute(sub, std::vector<int>{self}, kDt, std::span<Vec2>(&v, 1));
    if (!(v == full[i])) ++count;
  }
  return count;
}

}  // namespace

TEST_CASE("orca_pref_velocity is goal - position clipped to 1 m/s (CrowdNav)") {
  const Vec2 v = cg::orca_pref_velocity({0, 0}, {3, 4});
  CHECK(v.x == doctest::Approx(0.6));
  CHECK(v.y == doctest::Approx(0.8));
  CHECK(cg::orca_pref_velocity({1, 1}, {1.3, 1.4}).x == doctest::Approx(0.3));
  CHECK(cg::orca_pref_velocity({1, 1}, {1, 1}) == Vec2{0, 0});
}

TEST_CASE("agent half-plane matches a hand-computed leg projection") {
  // A at 0 moving +x, B at (2, 0) moving -x; radii 0.3, no margin, tau 5 s.
  // w = relVel - relPos/tau = (1.6, 0) -> legs; det(relPos, w) = 0 -> right leg:
  // dir = -(leg/2, -R/2) with leg = sqrt(4 - 0.36); u = (relVel.dir) dir - relVel;
  // the line passes through vA + u/2 = (0.91, -0.15 leg), which is also the projection of
  // the preferred velocity (1, 0) onto it.
  OrcaParams p;
  p.radius_margin = 0.0;
  const OrcaSolver solver(p, {});
  std::vector<OrcaAgent> agents{make_agent({0, 0}), make_agent({2, 0})};
  agents[0].velocity = agents[0].pref_velocity = {1, 0};
  agents[1].velocity = agents[1].pref_velocity = {-1, 0};
  std::vector<Vec2> v(2);
  solver.compute(agents, all_ids(2), kDt, v);
  const double leg = std::sqrt(3.64);
  CHECK(v[0].x == doctest::Approx(0.91).epsilon(1e-12));
  CHECK(v[0].y == doctest::Approx(-0.15 * leg).epsilon(1e-12));
  CHECK(v[1].x == doctest::Approx(-0.91).epsilon(1e-12));
  CHECK(v[1].y == doctest::Approx(0.15 * leg).epsilon(1e-12));
}

TEST_CASE("overlapping agents: the collision case separates them in one step") {
  // |relPos| = 0.5 < R = 0.6: w = -relPos/dt = (-2, 0), u = (R/dt - |w|) w_hat = (-0.4, 0);
  // each agent takes half: A -> (-0.2, 0), B -> (0.2, 0), distance 0.6 after one step.
  OrcaParams p;
  p.radius_margin = 0.0;
  const OrcaSolver solver(p, {});
  std::vector<OrcaAgent> agents{make_agent({0, 0}, 0.3, 2.0), make_agent({0.5, 0}, 0.3, 2.0)};
  std::vector<Vec2> v(2);
  solver.compute(agents, all_ids(2), kDt, v);
  CHECK(v[0].x == doctest::Approx(-0.2).epsilon(1e-12));
  CHECK(v[0].y == doctest::Approx(0.0));
  CHECK(v[1].x == doctest::Approx(0.2).epsilon(1e-12));
  const double d = cg::norm((agents[1].position + v[1] * kDt) - (agents[0].position + v[0] * kDt));
  CHECK(d == doctest::Approx(0.6).epsilon(1e-12));
}

TEST_CASE("radius_margin is added inside the solver to both agents") {
  // Same as the collision case with margin 0.05: R = 0.7, u = (0.7/0.25 - 2) = 0.8 -> 0.4 each.
  OrcaParams p;
  p.radius_margin = 0.05;
  const OrcaSolver solver(p, {});
  std::vector<OrcaAgent> agents{make_agent({0, 0}, 0.3, 2.0), make_agent({0.5, 0}, 0.3, 2.0)};
  std::vector<Vec2> v(2);
  solver.compute(agents, all_ids(2), kDt, v);
  CHECK(v[0].x == doctest::Approx(-0.4).epsilon(1e-12));
}

TEST_CASE("two agents head-on swap without touching") {
  // 5 cm lateral offset: ORCA has no symmetry breaking (see the next test).
  const OrcaSolver solver(OrcaParams{}, {});
  std::vector<OrcaAgent> agents{make_agent({-4, 0.05}), make_agent({4, 0})};
  const Run run = simulate(solver, agents, {{4, 0.05}, {-4, 0}}, 80);
  CHECK(run.min_pair_clearance >= 0.0);
  CHECK(run.min_pair_clearance < 0.2);  // they did pass close to each other
  CHECK(run.reached[0]);
  CHECK(run.reached[1]);
}

TEST_CASE("perfectly symmetric head-on agents slow down and never touch") {
  // As in RVO2: w is parallel to the relative position, the cut-off circle's constraint
  // only slows both agents; they approach without ever touching.
  const OrcaSolver solver(OrcaParams{}, {});
  std::vector<OrcaAgent> agents{make_agent({-4, 0}), make_agent({4, 0})};
  const Run run = simulate(solver, agents, {{4, 0}, {-4, 0}}, 80);
  CHECK(run.min_pair_clearance >= 0.0);
  CHECK(run.positions.back()[0].y == 0.0);
}

TEST_CASE("four agents crossing at the centre") {
  const OrcaSolver solver(OrcaParams{}, {});
  // Slightly unequal start distances and offsets, as a CrowdNav-style jittered spawn.
  std::vector<OrcaAgent> agents{make_agent({-4, 0.2}), make_agent({4.3, -0.1}), make_agent({0.15, -3.8}),
                                make_agent({-0.1, 4.1})};
  std::vector<Vec2> goals;
  for (const auto& a : agents) goals.push_back(-a.position);
  const Run run = simulate(solver, agents, goals, 100);
  CHECK(run.min_pair_clearance >= 0.0);
  CHECK(run.min_pair_clearance < 0.3);
  for (bool r : run.reached) CHECK(r);
}

TEST_CASE("an agent passes the end of a wall segment") {
  // The wall reaches down to y = 0.1; the straight path (y = 0) would hit it.
  const Vec2 a{0, 0.1}, b{0, 3};
  const std::vector<Obstacle> obstacles{segment(a, b)};
  const OrcaSolver solver(OrcaParams{}, obstacles);
  const Run run = simulate(solver, {make_agent({-3, 0})}, {{3, 0}}, 60);
  double clearance = 1e300;
  for (const auto& p : run.positions) clearance = std::min(clearance, dist_point_segment(a, b, p[0]) - 0.3);
  CHECK(clearance >= 0.0);
  CHECK(clearance < 0.1);  // it really had to go around the end
  CHECK(run.reached[0]);
}

TEST_CASE("an agent passes a box and never enters it") {
  const Obstacle bx = box({-0.5, 0.1}, {0.5, 1.5});
  const std::vector<Obstacle> obstacles{bx};
  const OrcaSolver solver(OrcaParams{}, obstacles);
  for (double y0 : {0.0, 1.6}) {  // below the box, then above it
    const Run run = simulate(solver, {make_agent({-3, y0})}, {{3, y0}}, 60);
    double clearance = 1e300;
    for (const auto& p : run.positions) clearance = std::min(clearance, dist_point_polygon(bx.vertices, p[0]) - 0.3);
    CHECK(clearance >= 0.0);
    CHECK(clearance < 0.1);
    CHECK(run.reached[0]);
  }
}

TEST_CASE("a clockwise box is accepted and behaves like the counter-clockwise one") {
  Obstacle ccw = box({-0.5, 0.1}, {0.5, 1.5});
  Obstacle cw = ccw;
  std::reverse(cw.vertices.begin(), cw.vertices.end());
  const OrcaSolver s1(OrcaParams{}, std::vector<Obstacle>{ccw});
  const OrcaSolver s2(OrcaParams{}, std::vector<Obstacle>{cw});
  const Run r1 = simulate(s1, {make_agent({-3, 0})}, {{3, 0}}, 40);
  const Run r2 = simulate(s2, {make_agent({-3, 0})}, {{3, 0}}, 40);
  double clearance = 1e300;
  for (const auto& p : r2.positions) clearance = std::min(clearance, dist_point_polygon(ccw.vertices, p[0]) - 0.3);
  CHECK(clearance >= 0.0);
  CHECK(cg::norm(r1.positions.back()[0] - r2.positions.back()[0]) < 1e-9);
}

TEST_CASE("an agent driving straight at a long wall stops before it") {
  const std::vector<Obstacle> obstacles{segment({0, -5}, {0, 5})};
  const OrcaSolver solver(OrcaParams{}, obstacles);
  const Run run = simulate(solver, {make_agent({-2, 0.5})}, {{3, 0.5}}, 40);
  double max_x = -1e300;
  for (const auto& p : run.positions) max_x = std::max(max_x, p[0].x);
  CHECK(max_x <= -0.3);
  CHECK(max_x > -0.7);  // it got close, it did not freeze far away
}

TEST_CASE("an agent with zero preferred velocity stays put") {
  const OrcaSolver solver(OrcaParams{}, std::vector<Obstacle>{box({1, 1}, {2, 2})});
  std::vector<OrcaAgent> agents{make_agent({0, 0}), make_agent({6, 0})};
  agents[1].pref_velocity = {1, 0};
  agents[1].velocity = {1, 0};
  std::vector<Vec2> v(2);
  solver.compute(agents, all_ids(2), kDt, v);
  CHECK(v[0] == Vec2{0, 0});
  CHECK(v[1] == Vec2{1, 0});
}

TEST_CASE("LP: the new velocity never exceeds max_speed") {
  const OrcaSolver solver(OrcaParams{}, {});
  std::vector<OrcaAgent> agents{make_agent({0, 0}, 0.3, 0.7)};
  agents[0].pref_velocity = {3, 4};
  std::vector<Vec2> v(1);
  solver.compute(agents, all_ids(1), kDt, v);
  CHECK(v[0].x == doctest::Approx(0.42));
  CHECK(v[0].y == doctest::Approx(0.56));
}

TEST_CASE("LP: infeasible constraints fall back to the 3-D LP") {
  // An agent surrounded by 6 overlapping neighbours, too slow to escape in one step: the 2-D
  // LP is infeasible. The 3-D LP minimises the largest violation: by symmetry, stand still.
  OrcaParams p;
  const OrcaSolver solver(p, {});
  std::vector<OrcaAgent> agents{make_agent({0, 0}, 0.3, 0.1)};
  for (int k = 0; k < 6; ++k) {
    const double a = k * std::numbers::pi / 3.0;
    agents.push_back(make_agent({0.5 * std::cos(a), 0.5 * std::sin(a)}, 0.3, 0.1));
  }
  agents[0].pref_velocity = {0.1, 0.0};
  std::vector<Vec2> v(agents.size());
  solver.compute(agents, all_ids(agents.size()), kDt, v);
  CHECK(cg::norm(v[0]) < 1e-9);
  for (std::size_t i = 1; i < agents.size(); ++i) {
    CHECK(cg::is_finite(v[i]));
    CHECK(cg::norm(v[i]) <= 0.1 + 1e-12);
    CHECK(cg::dot(v[i], agents[i].position) > 0.0);  // outer agents move away from the centre
  }
}

TEST_CASE("LP: obstacle constraints stay hard when the agent constraints are infeasible") {
  // Agent pinned between a wall on its right and a neighbour on its left that overlaps it.
  // The wall line must hold (no velocity into the wall) even though the agent constraint is
  // violated.
  OrcaParams p;
  const OrcaSolver solver(p, std::vector<Obstacle>{segment({0.32, -5}, {0.32, 5})});
  std::vector<OrcaAgent> agents{make_agent({0, 0}, 0.3, 0.2), make_agent({-0.4, 0}, 0.3, 0.2)};
  agents[1].velocity = {0.2, 0};
  agents[1].pref_velocity = {0.2, 0};
  std::vector<Vec2> v(2);
  solver.compute(agents, std::vector<int>{0}, kDt, std::span<Vec2>(v.data(), 1));
  // Cut-off line of the wall: at most (distance - radius) / time_horizon_obst toward it.
  CHECK(v[0].x <= (0.32 - 0.31) / 5.0 + 1e-12);
  CHECK(cg::norm(v[0]) <= 0.2 + 1e-12);
}

TEST_CASE("invisible agents are ignored by others but avoid them") {
  const OrcaSolver solver(OrcaParams{}, {});
  std::vector<OrcaAgent> agents{make_agent({-1, 0}), make_agent({1, 0})};
  agents[0].visible = false;
  agents[0].pref_velocity = agents[0].velocity = {1, 0};
  agents[1].pref_velocity = agents[1].velocity = {-1, 0};
  std::vector<Vec2> v(2);
  solver.compute(agents, all_ids(2), kDt, v);
  CHECK(v[1] == Vec2{-1, 0});      // does not see agent 0
  CHECK(std::fabs(v[0].y) > 0.1);  // agent 0 swerves
}

TEST_CASE("max_neighbors and neighbor_dist limit who is avoided") {
  OrcaParams p;
  p.max_neighbors = 0;
  const OrcaSolver none(p, {});
  std::vector<OrcaAgent> agents{make_agent({-1, 0}), make_agent({1, 0})};
  agents[0].pref_velocity = agents[0].velocity = {1, 0};
  agents[1].pref_velocity = agents[1].velocity = {-1, 0};
  std::vector<Vec2> v(2);
  none.compute(agents, all_ids(2), kDt, v);
  CHECK(v[0] == Vec2{1, 0});
  OrcaParams q;
  q.neighbor_dist = 1.5;  // the other agent is 2 m away
  const OrcaSolver near(q, {});
  near.compute(agents, all_ids(2), kDt, v);
  CHECK(v[0] == Vec2{1, 0});
}

TEST_CASE("k-d tree neighbours equal brute-force nearest neighbours") {
  // For each agent, solving with only itself and its brute-force max_neighbors nearest agents
  // within neighbor_dist must give bit-identical velocities to solving with everyone.
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> pos(-12.0, 12.0), vel(-1.0, 1.0);
  std::vector<OrcaAgent> agents;
  for (int i = 0; i < 400; ++i) {
    OrcaAgent a = make_agent({pos(rng), pos(rng)}, 0.2);
    a.velocity = {vel(rng), vel(rng)};
    a.pref_velocity = {vel(rng), vel(rng)};
    a.visible = i % 13 != 0;
    agents.push_back(a);
  }
  OrcaParams p;
  p.neighbor_dist = 3.0;
  p.max_neighbors = 6;
  CHECK(brute_force_mismatches(agents, p) == 0);
}

TEST_CASE("k-d tree neighbours on a lattice with ties and coincident agents equal brute force") {
  // The search starts at each agent's own leaf and climbs while its ball leaves the cell
  // searched so far. A lattice puts agents on the split lines and at equal distances (ties
  // broken by index), and a stack of coincident agents makes the tree split by count, where
  // cells say nothing: every velocity must still be the one from the brute-force neighbours.
  // 49 x 41 points 0.75 m apart: the root splits at x = 18 m, a lattice line, and so do
  // others. Indices fall with x and y, so an agent on a split line, at exactly the distance
  // of another's nearest neighbours, wins that tie against the agents inside the cell.
  std::vector<OrcaAgent> agents;
  for (int y = 40; y >= 0; --y)
    for (int x = 48; x >= 0; --x) agents.push_back(make_agent({0.75 * x, 0.75 * y}, 0.2));
  for (int k = 0; k < 25; ++k) agents.push_back(make_agent({9.0, 9.0}, 0.2));
  for (std::size_t i = 0; i < agents.size(); ++i) {
    agents[i].velocity = {0.1 * static_cast<double>(i % 7) - 0.3, 0.05 * static_cast<double>(i % 5)};
    agents[i].pref_velocity = {0.0, 1.0};
  }
  OrcaParams crowdnav;  // 10 neighbours within 10 m
  CHECK(brute_force_mismatches(agents, crowdnav) == 0);
  OrcaParams nearest;  // the one nearest: four lattice neighbours tie, the lowest index wins
  nearest.max_neighbors = 1;
  CHECK(brute_force_mismatches(agents, nearest) == 0);
}

TEST_CASE("obstacle grid finds exactly the obstacles in range") {
  // Many small boxes: solving with all of them must equal solving with only those within
  // the query range (brute force), for agents spread among them.
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-20.0, 20.0), vel(-1.0, 1.0);
  std::vector<Obstacle> boxes;
  for (int i = 0; i < 150; ++i) {
    const Vec2 c{u(rng), u(rng)};
    boxes.push_back(box(c - Vec2{0.3, 0.2}, c + Vec2{0.3, 0.2}));
  }
  boxes.push_back(segment({-25, -21}, {25, -21}));
  OrcaParams p;
  p.time_horizon_obst = 2.0;
  const OrcaSolver solver(p, boxes);
  int checked = 0, mismatches = 0, with_obstacles = 0;
  for (int k = 0; k < 120; ++k) {
    OrcaAgent a = make_agent({u(rng), u(rng)}, 0.2);
    bool inside = false;
    for (const auto& b : boxes)
      inside = inside || (b.kind == Obstacle::Kind::Box && dist_point_polygon(b.vertices, a.position) < 0.25);
    if (inside) continue;
    a.velocity = {vel(rng), vel(rng)};
    a.pref_velocity = {vel(rng), vel(rng)};
    const double range = p.time_horizon_obst * a.max_speed + a.radius + p.radius_margin;
    std::vector<Obstacle> near;
    for (const auto& b : boxes) {
      double d = 1e300;
      for (std::size_t i = 0; i < b.vertices.size(); ++i)
        d = std::min(d, dist_point_segment(b.vertices[i], b.vertices[(i + 1) % b.vertices.size()], a.position));
      if (d < range + 1e-6) near.push_back(b);
    }
    with_obstacles += !near.empty();
    const OrcaSolver local(p, near);
    Vec2 v1, v2;
    const std::vector<OrcaAgent> one{a};
    solver.compute(one, std::vector<int>{0}, kDt, std::span<Vec2>(&v1, 1));
    local.compute(one, std::vector<int>{0}, kDt, std::span<Vec2>(&v2, 1));
    ++checked;
    if (cg::norm(v1 - v2) > 1e-12) ++mismatches;
  }
  CHECK(checked > 80);
  CHECK(with_obstacles > 40);
  CHECK(mismatches == 0);
}

TEST_CASE("200 agents in two crossing flows never overlap") {
  // Two 10 x 10 blocks (2 m spacing, jittered) crossing at right angles: hundreds of
  // interactions, including 3-D LP fallbacks, and no overlap. (An antipodal circle of 200
  // agents converging on one point does overlap under ORCA; see docs/experts.md.)
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> jitter(-0.1, 0.1);
  std::vector<OrcaAgent> agents;
  std::vector<Vec2> goals;
  for (int i = 0; i < 10; ++i) {
    for (int j = 0; j < 10; ++j) {
      const Vec2 east{-20.0 - 2.0 * i + jitter(rng), (j - 4.5) * 2.0 + jitter(rng)};
      const Vec2 north{(j - 4.5) * 2.0 + jitter(rng), -20.0 - 2.0 * i + jitter(rng)};
      agents.push_back(make_agent(east));
      goals.push_back(east + Vec2{40, 0});
      agents.push_back(make_agent(north));
      goals.push_back(north + Vec2{0, 40});
    }
  }
  const OrcaSolver solver(OrcaParams{}, {});
  const Run run = simulate(solver, agents, goals, 260);  // 65 s
  CHECK(run.min_pair_clearance >= 0.0);
  CHECK(run.min_pair_clearance < 0.1);
  CHECK(std::count(run.reached.begin(), run.reached.end(), true) == 200);
}

TEST_CASE("CrowdNav-style circle crossing, 5 agents, 500 seeds: no overlap, all reach the goal") {
  // Starts on a 4 m circle with uniform +-0.5 m noise, goal = -start, spawns rejected closer
  // than r_i + r_j + 0.2 (CrowdNav's rule, our RNG); 25 s at 0.25 s steps.
  const OrcaSolver solver(OrcaParams{}, {});
  int overlapping_episodes = 0, missed = 0;
  double worst = 1e300;
  for (int seed = 0; seed < 500; ++seed) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> unit(0.0, 1.0);
    std::vector<OrcaAgent> agents;
    std::vector<Vec2> goals;
    while (agents.size() < 5) {
      const double angle = unit(rng) * 2.0 * std::numbers::pi;
      const double nx = unit(rng) - 0.5, ny = unit(rng) - 0.5;
      const Vec2 p{4.0 * std::cos(angle) + nx, 4.0 * std::sin(angle) + ny};
      bool ok = true;
      for (std::size_t j = 0; j < agents.size(); ++j)
        ok = ok && cg::norm(agents[j].position - p) >= 0.8 && cg::norm(goals[j] + p) >= 0.8;
      if (!ok) continue;
      agents.push_back(make_agent(p));
      goals.push_back(-p);
    }
    const Run run = simulate(solver, agents, goals, 100);
    worst = std::min(worst, run.min_pair_clearance);
    overlapping_episodes += run.min_pair_clearance < 0.0;
    missed += static_cast<int>(std::count(run.reached.begin(), run.reached.end(), false));
  }
  CHECK(overlapping_episodes == 0);
  CHECK(worst >= 0.0);
  CHECK(missed == 0);
}

TEST_CASE("determinism: bit-identical results, independent of how ids are split or ordered") {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-5.0, 5.0), vel(-1.0, 1.0);
  std::vector<OrcaAgent> agents;
  for (int i = 0; i < 60; ++i) {
    OrcaAgent a = make_agent({u(rng), u(rng)}, 0.25);
    a.velocity = {vel(rng), vel(rng)};
    a.pref_velocity = {vel(rng), vel(rng)};
    agents.push_back(a);
  }
  const std::vector<Obstacle> obstacles{box({-1, -1}, {1, 0}), segment({-6, 6}, {6, 6})};
  const OrcaSolver solver(OrcaParams{}, obstacles);
  const auto ids = all_ids(agents.size());
  std::vector<Vec2> a(agents.size()), b(agents.size());
  solver.compute(agents, ids, kDt, a);
  solver.compute(agents, ids, kDt, b);
  CHECK(a == b);
  // Reversed ids, computed in two halves.
  std::vector<int> rev(ids.rbegin(), ids.rend());
  std::vector<Vec2> c(agents.size());
  solver.compute(agents, std::span<const int>(rev.data(), 30), kDt, std::span<Vec2>(c.data(), 30));
  solver.compute(agents, std::span<const int>(rev.data() + 30, 30), kDt, std::span<Vec2>(c.data() + 30, 30));
  int diff = 0;
  for (std::size_t k = 0; k < rev.size(); ++k) diff += !(c[k] == a[rev[k]]);
  CHECK(diff == 0);
  // A whole rollout hashed twice.
  auto rollout_hash = [&] {
    std::vector<Vec2> goals;
    for (const auto& ag : agents) goals.push_back(-ag.position);
    const Run run = simulate(solver, agents, goals, 40);
    std::uint64_t h = 1469598103934665603ull;
    for (const auto& step : run.positions)
      for (const Vec2& p : step)
        for (double x : {p.x, p.y}) {
          std::uint64_t bits;
          std::memcpy(&bits, &x, sizeof bits);
          h = (h ^ bits) * 1099511628211ull;
        }
    return h;
  };
  CHECK(rollout_hash() == rollout_hash());
}

TEST_CASE("bad obstacles and parameters are InputErrors with a position") {
  Obstacle dup = box({0, 0}, {1, 1});
  dup.vertices.insert(dup.vertices.begin() + 1, dup.vertices[0]);
  CHECK_THROWS_WITH_AS(OrcaSolver(OrcaParams{}, std::vector<Obstacle>{dup}),
                       doctest::Contains("test.toml:2:3: obstacle has two equal consecutive vertices"), cg::InputError);
  Obstacle flat = box({0, 0}, {1, 0});
  CHECK_THROWS_AS(OrcaSolver(OrcaParams{}, std::vector<Obstacle>{flat}), cg::InputError);
  Obstacle nan = segment({0, 0}, {std::nan(""), 1});
  CHECK_THROWS_AS(OrcaSolver(OrcaParams{}, std::vector<Obstacle>{nan}), cg::InputError);
  Obstacle three = segment({0, 0}, {1, 1});
  three.vertices.push_back({2, 0});
  CHECK_THROWS_AS(OrcaSolver(OrcaParams{}, std::vector<Obstacle>{three}), cg::InputError);
  OrcaParams p;
  p.time_horizon = 0.0;
  CHECK_THROWS_WITH_AS(OrcaSolver(p, {}), doctest::Contains("orca.time_horizon"), cg::InputError);
}

TEST_CASE("stopped_as_obstacle: a neighbour that will not move gets the whole correction") {
  // A walks at 1 m/s straight at B, who stands 2 m ahead (centres; radii 0.3 + margin).
  // Against a static obstacle the new velocity must keep A outside B for the whole
  // horizon: |p_B - v t| >= R for t in [0, tau]. Half the correction (RVO2's rule, which
  // counts on B taking the other half) leaves A inside B's truncated velocity obstacle.
  OrcaAgent a, b;
  a.position = {0, 0};
  a.velocity = {1, 0};
  a.pref_velocity = {1, 0};
  b.position = {2, 0.05};
  b.velocity = {0.4, 0};  // the step it stopped in: its last velocity says nothing of the next
  b.pref_velocity = {0, 0};
  b.stopped = true;
  const std::vector<OrcaAgent> agents = {a, b};
  const std::vector<int> ids = {0};
  // Closest approach (m) over [0, tau] of A moving at v toward B standing still.
  auto clearance = [&](Vec2 v, double tau) {
    const Vec2 rel = b.position - a.position;
    const double t = std::clamp(cg::dot(rel, v) / cg::norm_sq(v), 0.0, tau);
    return cg::norm(rel - v * t);
  };
  for (const bool rule : {true, false}) {
    CAPTURE(rule);
    OrcaParams p;
    p.stopped_as_obstacle = rule;
    const OrcaSolver solver(p, {});
    Vec2 v[1];
    solver.compute(agents, ids, 0.25, v);
    const double R = 0.3 + 0.3 + 2 * p.radius_margin;
    if (rule) {
      CHECK(clearance(v[0], p.time_horizon) >= R - 1e-9);
    } else {
      CHECK(clearance(v[0], p.time_horizon) < R - 0.01);
    }
  }
}
