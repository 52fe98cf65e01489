// Agent placement for one episode: the scene's explicit agents, then each generator's,
// by rejection sampling against everything already placed. All draws go through
// NumpyRandom, so (scene, seed) gives bit-identical agents on every build, and
// crowdnav_circle_crossing reproduces CrowdNav's CrowdSim.reset (vita-epfl/CrowdNav,
// crowd_sim/envs/crowd_sim.py, generate_circle_crossing_human) with numpy seed `seed`.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <random>
#include <string>
#include <unordered_map>
#include <vector>

#include "sim/scene.h"
#include "sim/scene_geometry.h"
#include "sim/util/numpy_random.h"

namespace cg {
namespace {

/// Draws per agent (or group) before placement is declared impossible. CrowdNav loops
/// forever; in its circle crossing a human needs at most a few dozen attempts.
constexpr int kMaxAttempts = 1000;

/// Discs (centre m, radius m) hashed on a uniform grid, so a spawn test costs O(1) in the
/// number of agents already placed.
class DiscGrid {
 public:
  explicit DiscGrid(double cell) : cell_(cell) {}

  void add(Vec2 p, double r) {
    cells_[key(cell_of(p.x), cell_of(p.y))].push_back({p, r});
    r_max_ = std::max(r_max_, r);
  }

  /// True when some disc j has |p - c_j| < (r + r_j) + margin (CrowdNav's strict test,
  /// with norm = sqrt(dx*dx + dy*dy) as numpy.linalg.norm gives for a 2-vector).
  bool any_closer(Vec2 p, double r, double margin) const {
    if (cells_.empty()) return false;
    const double reach = (r + r_max_ + margin) * (1 + 1e-9) + 1e-9;
    const std::int64_t x0 = cell_of(p.x - reach), x1 = cell_of(p.x + reach);
    const std::int64_t y0 = cell_of(p.y - reach), y1 = cell_of(p.y + reach);
    for (std::int64_t ix = x0; ix <= x1; ++ix)
      for (std::int64_t iy = y0; iy <= y1; ++iy) {
        const auto it = cells_.find(key(ix, iy));
        if (it == cells_.end()) continue;
        for (const Disc& d : it->second) {
          const double dx = p.x - d.c.x, dy = p.y - d.c.y;
          if (std::sqrt(dx * dx + dy * dy) < r + d.r + margin) return true;
        }
      }
    return false;
  }

 private:
  struct Disc {
    Vec2 c;
    double r;
  };
  std::int64_t cell_of(double v) const { return static_cast<std::int64_t>(std::floor(v / cell_)); }
  static std::uint64_t key(std::int64_t ix, std::int64_t iy) {
    return (static_cast<std::uint64_t>(static_cast<std::uint32_t>(ix)) << 32) | static_cast<std::uint32_t>(iy);
  }
  double cell_;
  double r_max_ = 0;
  std::unordered_map<std::uint64_t, std::vector<Disc>> cells_;
};

/// What has been placed so far in this episode.
class Placement {
 public:
  Placement(const Scene& scene, double cell) : scene_(scene), starts_(cell), goals_(cell) {}

  /// The start is too close to a placed start or goal (circle-crossing rule).
  bool start_blocked_both(Vec2 p, double r, double m) const {
    return starts_.any_closer(p, r, m) || goals_.any_closer(p, r, m);
  }
  bool start_blocked(Vec2 p, double r, double m) const { return starts_.any_closer(p, r, m); }
  bool goal_blocked(Vec2 p, double r, double m) const { return goals_.any_closer(p, r, m); }
  /// The disc lies inside the bounds and clear of every obstacle.
  bool clear_of_walls(Vec2 p, double r) const {
    if (scene_.bounds && !disc_in_bounds(*scene_.bounds, p, r)) return false;
    for (const Obstacle& o : scene_.obstacles)
      if (disc_hits_obstacle(o, p, r)) return false;
    return true;
  }
  void add(const AgentDef& a, bool returned) {
    starts_.add(a.start, a.radius);
    goals_.add(a.goal, a.radius);
    if (returned) {
      agents.push_back(a);
      agents.back().id = static_cast<int>(agents.size()) - 1;
    }
  }

  std::vector<AgentDef> agents;
  int next_group = 0;

 private:
  const Scene& scene_;
  DiscGrid starts_, goals_;
};

[[noreturn]] void placement_failed(const GeneratorDef& g, int placed, int wanted, std::uint64_t seed,
                                   const char* what) {
  throw InputError(g.where, g.kind + " generator could not place " + what + " " + std::to_string(placed + 1) + " of " +
                                std::to_string(wanted) + " after " + std::to_string(kMaxAttempts) +
                                " attempts with seed " + std::to_string(seed) +
                                "; the spawn area is too crowded or blocked by walls: use fewer agents, a "
                                "larger area or a smaller spawn_margin");
}

/// circle_crossing and crowdnav_circle_crossing (CrowdNav's generate_circle_crossing_human):
/// angle uniform, start noise uniform in [-v_pref/2, v_pref/2) on x then y, goal = -start;
/// a candidate closer than r_i + r_j + margin to any placed start or goal is redrawn.
void circle_crossing(const GeneratorDef& g, NumpyRandom& rng, Placement& pl, std::uint64_t seed, bool crowdnav) {
  const double R = g.circle_radius;
  if (crowdnav) {
    // CrowdSim.reset: robot.set(0, -R, 0, R, 0, 0, pi/2), placed before the humans.
    AgentDef robot = g.agent;
    robot.start = {0.0, -R};
    robot.goal = {0.0, R};
    robot.radius = g.robot_radius;
    robot.v_pref = g.robot_v_pref;
    robot.controller = g.robot_controller;
    robot.visible = g.robot_visible;
    robot.on_goal = OnGoal::Stop;
    robot.role = "robot";
    if (!pl.clear_of_walls(robot.start, robot.radius) || !pl.clear_of_walls(robot.goal, robot.radius))
      throw InputError(g.where, "crowdnav_circle_crossing: the robot's start (0, -R) or goal (0, R) is blocked "
                                "by the bounds or an obstacle; allowed: a scene whose walls leave the circle free");
    pl.add(robot, g.include_robot);
  }
  for (int i = 0; i < g.num_agents; ++i) {
    AgentDef a = g.agent;
    int attempt = 0;
    for (;; ++attempt) {
      if (attempt == kMaxAttempts) placement_failed(g, i, g.num_agents, seed, "agent");
      // Three draws in CrowdNav's order; each in its own statement (argument order is unspecified).
      const double angle = rng.random_sample() * std::numbers::pi * 2;
      const double nx = (rng.random_sample() - 0.5) * a.v_pref;
      const double ny = (rng.random_sample() - 0.5) * a.v_pref;
      const Vec2 p{R * std::cos(angle) + nx, R * std::sin(angle) + ny};
      if (pl.start_blocked_both(p, a.radius, g.spawn_margin)) continue;
      a.start = p;
      a.goal = {-p.x, -p.y};
      const bool clear = pl.clear_of_walls(a.start, a.radius) && pl.clear_of_walls(a.goal, a.radius);
      if (clear) break;
      // CrowdNav has no walls: redrawing here would silently leave its draw sequence.
      if (crowdnav)
        throw InputError(g.where, "crowdnav_circle_crossing placed human " + std::to_string(i + 1) + " at " +
                                      "a start or goal blocked by the bounds or an obstacle (seed " +
                                      std::to_string(seed) +
                                      "); CrowdNav-compatible generation needs the "
                                      "circle free of walls: use circle_crossing for walled scenes");
    }
    pl.add(a, true);
  }
}

/// square_crossing (CrowdNav's generate_square_crossing_human): start on a random side
/// (x in [0, w/2) times sign, y uniform across the width), goal on the other side;
/// starts are tested against starts and goals against goals.
void square_crossing(const GeneratorDef& g, NumpyRandom& rng, Placement& pl, std::uint64_t seed) {
  const double w = g.square_width;
  for (int i = 0; i < g.num_agents; ++i) {
    AgentDef a = g.agent;
    double sign = 1;
    for (int attempt = 0;; ++attempt) {
      if (attempt == kMaxAttempts) placement_failed(g, i, g.num_agents, seed, "the start of agent");
      sign = rng.random_sample() > 0.5 ? -1.0 : 1.0;
      const double px = rng.random_sample() * w * 0.5 * sign;
      const double py = (rng.random_sample() - 0.5) * w;
      a.start = {px, py};
      if (!pl.start_blocked(a.start, a.radius, g.spawn_margin) && pl.clear_of_walls(a.start, a.radius)) break;
    }
    for (int attempt = 0;; ++attempt) {
      if (attempt == kMaxAttempts) placement_failed(g, i, g.num_agents, seed, "the goal of agent");
      const double gx = rng.random_sample() * w * 0.5 * -sign;
      const double gy = (rng.random_sample() - 0.5) * w;
      a.goal = {gx, gy};
      if (!pl.goal_blocked(a.goal, a.radius, g.spawn_margin) && pl.clear_of_walls(a.goal, a.radius)) break;
    }
    pl.add(a, true);
  }
}

/// Group sizes for group_crossing: num_groups groups of uniform size in [min, max], or
/// num_agents people split into k groups (k uniform among the feasible counts), each
/// starting at min and growing one member at a time in uniformly chosen groups.
std::vector<int> group_sizes(const GeneratorDef& g, NumpyRandom& rng) {
  std::vector<int> sizes;
  if (g.num_groups > 0) {
    for (int k = 0; k < g.num_groups; ++k) sizes.push_back(rng.uniform_int(g.group_size_min, g.group_size_max));
    return sizes;
  }
  const int n = g.num_agents;
  const int k_min = (n + g.group_size_max - 1) / g.group_size_max, k_max = n / g.group_size_min;
  const int k = rng.uniform_int(k_min, k_max);  // parse_scene checked k_min <= k_max
  sizes.assign(k, g.group_size_min);
  for (int extra = n - k * g.group_size_min; extra > 0; --extra) {
    std::vector<int> open;
    for (int j = 0; j < k; ++j)
      if (sizes[j] < g.group_size_max) open.push_back(j);
    ++sizes[open[rng.uniform_int(0, static_cast<int>(open.size()) - 1)]];
  }
  return sizes;
}

/// group_crossing: each group's centre is placed by the circle-crossing rule; members
/// stand on a regular polygon of side group_spacing around it, oriented abreast of the
/// walking direction; the group walks to the opposite centre and every member's goal is
/// the group goal plus its own start offset, so the formation is kept. Members share a
/// group id. A group is redrawn whole when any member's start or goal is blocked.
void group_crossing(const GeneratorDef& g, NumpyRandom& rng, Placement& pl, std::uint64_t seed) {
  const std::vector<int> sizes = group_sizes(g, rng);
  const double R = g.circle_radius, r = g.agent.radius, m = g.spawn_margin;
  for (std::size_t gi = 0; gi < sizes.size(); ++gi) {
    const int size = sizes[gi];
    std::vector<AgentDef> members;
    for (int attempt = 0;; ++attempt) {
      if (attempt == kMaxAttempts)
        placement_failed(g, static_cast<int>(gi), static_cast<int>(sizes.size()), seed, "group");
      const double angle = rng.random_sample() * std::numbers::pi * 2;
      const double nx = (rng.random_sample() - 0.5) * g.agent.v_pref;
      const double ny = (rng.random_sample() - 0.5) * g.agent.v_pref;
      const Vec2 centre{R * std::cos(angle) + nx, R * std::sin(angle) + ny};
      // Circumradius of a regular polygon of side s: s / (2 sin(pi / n)); a pair stands abreast.
      const double ring = size > 1 ? g.group_spacing / (2 * std::sin(std::numbers::pi / size)) : 0.0;
      const double phase = angle + std::numbers::pi / 2;
      members.clear();
      bool ok = true;
      for (int k = 0; k < size && ok; ++k) {
        const double th = phase + 2 * std::numbers::pi * k / size;
        const Vec2 offset{ring * std::cos(th), ring * std::sin(th)};
        AgentDef a = g.agent;
        a.start = centre + offset;
        a.goal = -centre + offset;
        ok = !pl.start_blocked_both(a.start, r, m) && !pl.start_blocked_both(a.goal, r, m) &&
             pl.clear_of_walls(a.start, r) && pl.clear_of_walls(a.goal, r);
        // Within the group only a start against another member's goal can collide.
        for (const AgentDef& b : members)
          ok = ok && norm(a.start - b.goal) >= 2 * r + m && norm(a.goal - b.start) >= 2 * r + m;
        if (ok) ok = norm(a.start - a.goal) >= 2 * r + m || size == 1;
        members.push_back(a);
      }
      if (ok) break;
    }
    const int group = pl.next_group++;
    for (AgentDef& a : members) {
      a.group = group;
      pl.add(a, true);
    }
  }
}

/// region_flow: starts uniform in [region_min, region_max] (x then y), then goals
/// uniform in [goal_min, goal_max]; starts tested against starts, goals against goals,
/// both inside the bounds and clear of obstacles.
void region_flow(const GeneratorDef& g, NumpyRandom& rng, Placement& pl, std::uint64_t seed) {
  const auto draw = [&rng](Vec2 lo, Vec2 hi) {
    const double x = lo.x + rng.random_sample() * (hi.x - lo.x);
    const double y = lo.y + rng.random_sample() * (hi.y - lo.y);
    return Vec2{x, y};
  };
  for (int i = 0; i < g.num_agents; ++i) {
    AgentDef a = g.agent;
    for (int attempt = 0;; ++attempt) {
      if (attempt == kMaxAttempts) placement_failed(g, i, g.num_agents, seed, "the start of agent");
      a.start = draw(g.region_min, g.region_max);
      if (!pl.start_blocked(a.start, a.radius, g.spawn_margin) && pl.clear_of_walls(a.start, a.radius)) break;
    }
    for (int attempt = 0;; ++attempt) {
      if (attempt == kMaxAttempts) placement_failed(g, i, g.num_agents, seed, "the goal of agent");
      a.goal = draw(g.goal_min, g.goal_max);
      if (!pl.goal_blocked(a.goal, a.radius, g.spawn_margin) && pl.clear_of_walls(a.goal, a.radius)) break;
    }
    pl.add(a, true);
  }
}

/// Generator k's stream: k = 0 with a 32-bit seed is numpy's np.random.seed(seed);
/// anything else is MT19937 seeded from std::seed_seq{seed_lo, seed_hi, k} (fully
/// specified by the standard, so identical everywhere).
NumpyRandom stream(std::uint64_t seed, std::size_t k) {
  if (k == 0 && seed <= 0xffffffffULL) return NumpyRandom(static_cast<std::uint32_t>(seed));
  std::seed_seq seq{static_cast<std::uint32_t>(seed), static_cast<std::uint32_t>(seed >> 32),
                    static_cast<std::uint32_t>(k)};
  return NumpyRandom(seq);
}

}  // namespace

std::vector<AgentDef> resolve_agents(const Scene& scene, std::uint64_t seed) {
  // Grid cells at least as wide as the largest blocking distance (2 r_max + margin).
  double r_max = 0, margin_max = 0;
  for (const AgentDef& a : scene.agents) r_max = std::max(r_max, a.radius);
  for (const GeneratorDef& g : scene.generators)
    r_max = std::max({r_max, g.agent.radius, g.robot_radius}), margin_max = std::max(margin_max, g.spawn_margin);
  Placement pl(scene, std::max(1.0, 2 * r_max + margin_max));

  for (const AgentDef& a : scene.agents) {
    pl.add(a, true);
    pl.next_group = std::max(pl.next_group, a.group + 1);
  }
  for (std::size_t k = 0; k < scene.generators.size(); ++k) {
    const GeneratorDef& g = scene.generators[k];
    if (g.kind == "crowdnav_circle_crossing") {
      if (seed > 0xffffffffULL)
        throw InputError(g.where,
                         "crowdnav_circle_crossing needs a numpy seed in 0 .. 4294967295; got " + std::to_string(seed));
      // Always a fresh np.random.seed(seed) stream, as CrowdSim.reset does.
      NumpyRandom rng(static_cast<std::uint32_t>(seed));
      circle_crossing(g, rng, pl, seed, true);
      continue;
    }
    NumpyRandom rng = stream(seed, k);
    if (g.kind == "circle_crossing") circle_crossing(g, rng, pl, seed, false);
    else if (g.kind == "square_crossing") square_crossing(g, rng, pl, seed);
    else if (g.kind == "group_crossing") group_crossing(g, rng, pl, seed);
    else if (g.kind == "region_flow") region_flow(g, rng, pl, seed);
    else throw InputError(g.where, "unknown generator kind '" + g.kind + "'");
  }
  return std::move(pl.agents);
}

}  // namespace cg
