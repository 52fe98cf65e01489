// Social force model (Helbing & Molnar 1995) with PySocialForce's force definitions and
// default factors; equation numbers refer to HM95. Gradients are analytic (PySocialForce
// uses forward differences with delta 1e-3; the difference is below 1e-3 relative).
#include "sim/experts/social_force.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <numbers>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

namespace cg {
namespace {

/// A static obstacle as a vertex chain (closed for boxes and polygons) with its bounds.
struct Chain {
  std::vector<Vec2> points;  ///< m
  bool closed = false;
  Vec2 lo, hi;  ///< m: bounding box
};

std::string fmt_double(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

/// Nearest point (m) of segment [a, b] to p.
Vec2 nearest_on_segment(Vec2 a, Vec2 b, Vec2 p) {
  const Vec2 ab = b - a;
  const double len_sq = norm_sq(ab);
  const double t = len_sq > 0.0 ? std::clamp(dot(p - a, ab) / len_sq, 0.0, 1.0) : 0.0;
  return a + t * ab;
}

/// Nearest point of the chain's boundary to p; `inside` is set for a closed chain that
/// contains p (even-odd rule, so any simple polygon works).
Vec2 nearest_on_chain(const Chain& c, Vec2 p, bool& inside) {
  const std::size_t n = c.points.size();
  const std::size_t edges = c.closed ? n : n - 1;
  Vec2 best = c.points[0];
  double best_d2 = norm_sq(p - best);
  inside = false;
  for (std::size_t i = 0; i < edges; ++i) {
    const Vec2 a = c.points[i], b = c.points[(i + 1) % n];
    const Vec2 q = nearest_on_segment(a, b, p);
    const double d2 = norm_sq(p - q);
    if (d2 < best_d2) {
      best_d2 = d2;
      best = q;
    }
    if (c.closed && ((a.y > p.y) != (b.y > p.y)) && p.x < a.x + (p.y - a.y) * (b.x - a.x) / (b.y - a.y)) {
      inside = !inside;
    }
  }
  return best;
}

double box_dist_sq(Vec2 lo, Vec2 hi, Vec2 p) {
  const double dx = std::max({0.0, lo.x - p.x, p.x - hi.x});
  const double dy = std::max({0.0, lo.y - p.y, p.y - hi.y});
  return dx * dx + dy * dy;
}

/// Uniform grid over the visible agents, rebuilt per call (cell >= neighbor_dist, so a query
/// visits at most 3 x 3 cells).
class AgentGrid {
 public:
  void build(std::span<const SocialForceAgent> agents, double cell_min) {
    bool any = false;
    Vec2 lo, hi;
    for (const auto& a : agents) {
      if (!a.visible) continue;
      if (!any) lo = hi = a.position;
      lo = {std::min(lo.x, a.position.x), std::min(lo.y, a.position.y)};
      hi = {std::max(hi.x, a.position.x), std::max(hi.y, a.position.y)};
      any = true;
    }
    if (!any) return;
    const double extent = std::max(hi.x - lo.x, hi.y - lo.y);
    cell_ = std::max({cell_min, extent / kMaxCellsPerSide, 1e-6});
    origin_ = lo;
    nx_ = static_cast<int>(std::floor((hi.x - lo.x) / cell_)) + 1;
    ny_ = static_cast<int>(std::floor((hi.y - lo.y) / cell_)) + 1;
    offsets_.assign(static_cast<std::size_t>(nx_) * ny_ + 1, 0);
    for (const auto& a : agents) {
      if (a.visible) ++offsets_[cell_of(a.position) + 1];
    }
    for (std::size_t c = 1; c < offsets_.size(); ++c) offsets_[c] += offsets_[c - 1];
    items_.assign(offsets_.back(), 0);
    std::vector<int> fill(offsets_.begin(), offsets_.end() - 1);
    for (int i = 0; i < static_cast<int>(agents.size()); ++i) {
      if (agents[i].visible) items_[fill[cell_of(agents[i].position)]++] = i;
    }
  }

  /// Appends every agent index in cells overlapping [p - r, p + r].
  void candidates(Vec2 p, double r, std::vector<int>& out) const {
    if (offsets_.empty()) return;
    const int x0 = cx(p.x - r), x1 = cx(p.x + r), y0 = cy(p.y - r), y1 = cy(p.y + r);
    for (int y = y0; y <= y1; ++y) {
      for (int x = x0; x <= x1; ++x) {
        const int c = y * nx_ + x;
        out.insert(out.end(), items_.begin() + offsets_[c], items_.begin() + offsets_[c + 1]);
      }
    }
  }

 private:
  static constexpr double kMaxCellsPerSide = 1024.0;
  int cx(double x) const { return std::clamp(static_cast<int>(std::floor((x - origin_.x) / cell_)), 0, nx_ - 1); }
  int cy(double y) const { return std::clamp(static_cast<int>(std::floor((y - origin_.y) / cell_)), 0, ny_ - 1); }
  int cell_of(Vec2 p) const { return cy(p.y) * nx_ + cx(p.x); }

  Vec2 origin_;
  double cell_ = 1.0;
  int nx_ = 0, ny_ = 0;
  std::vector<int> offsets_;  // (nx*ny + 1)
  std::vector<int> items_;
};

}  // namespace

struct SocialForceModel::Impl {
  SocialForceParams params;
  std::vector<Chain> chains;
  double cos_half_fov = 0.0;

  /// Forces on agent `id` from the given visible neighbours (sorted by index, within
  /// neighbor_dist) and group members (sorted by index, including `id`).
  SocialForces forces(std::span<const SocialForceAgent> agents, int id, double dt, std::span<const int> neighbors,
                      std::span<const int> group) const;
};

namespace {

/// Desired direction e (unit, or 0 at the goal) of an agent.
Vec2 desired_direction(const SocialForceAgent& a) { return normalized(a.goal - a.position); }

/// Repulsion f_ab (m/s^2) on a from b: -grad_r V0 exp(-b(r)/sigma), HM95 Eq. 3-4 with
/// PySocialForce's semi-minor axis 2b = sqrt((|r| + |r - s|)^2 - |s|^2), s = dt |v_b| e_b.
/// grad_r b = (|r| + |r - s|) (r/|r| + (r - s)/|r - s|) / (4 b).
Vec2 agent_repulsion(const SocialForceParams& p, Vec2 r, Vec2 s, bool lower_index) {
  const double nr = norm(r);
  const double nrs = norm(r - s);
  const double sum = nr + nrs;
  const double in_sqrt = std::max(0.0, sum * sum - norm_sq(s));
  const double b = 0.5 * std::sqrt(in_sqrt);
  const double magnitude = p.agent_strength / p.agent_range * std::exp(-b / p.agent_range);  // |dV/db|
  constexpr double kTiny = 1e-12;
  if (b > kTiny && nr > kTiny && nrs > kTiny) {
    const Vec2 grad_b = (sum / (4.0 * b)) * (r / nr + (r - s) / nrs);
    return magnitude * grad_b;
  }
  // Degenerate ellipse (r on the segment [0, s] or coincident centres): push straight apart.
  if (nr > kTiny) return magnitude * (r / nr);
  return magnitude * Vec2{lower_index ? -1.0 : 1.0, 0.0};
}

}  // namespace

SocialForces SocialForceModel::Impl::forces(std::span<const SocialForceAgent> agents, int id, double dt,
                                            std::span<const int> neighbors, std::span<const int> group) const {
  const SocialForceParams& p = params;
  const SocialForceAgent& a = agents[id];
  SocialForces f;
  const Vec2 e = desired_direction(a);

  // Goal attraction (Eq. 2), with our optional slow-down near the goal.
  double speed = a.v_pref;
  if (p.slowdown_distance > 0.0) speed *= std::min(1.0, norm(a.goal - a.position) / p.slowdown_distance);
  f.goal = (speed * e - a.velocity) / p.relaxation_time;

  // Agent repulsion, field-of-view weighted (Eq. 8): in view when the direction toward the
  // source of the force, -f_ab, is within phi of e.
  for (int j : neighbors) {
    const SocialForceAgent& b = agents[j];
    const Vec2 s = dt * norm(b.velocity) * desired_direction(b);
    const Vec2 fab = agent_repulsion(p, a.position - b.position, s, id < j);
    const double w = dot(e, -fab) > norm(fab) * cos_half_fov ? 1.0 : p.fov_weight;
    f.agents += w * fab;
  }
  f.agents *= p.agent_factor;

  // Obstacle repulsion (Eq. 5) from the nearest point of each obstacle:
  // -grad U0 exp(-|r_aB|/R) = (U0/R) exp(-|r_aB|/R) r_aB/|r_aB|.
  const double cut_sq = p.neighbor_dist * p.neighbor_dist;
  for (const Chain& c : chains) {
    if (box_dist_sq(c.lo, c.hi, a.position) >= cut_sq) continue;
    bool inside = false;
    const Vec2 q = nearest_on_chain(c, a.position, inside);
    Vec2 r = a.position - q;
    const double d = norm(r);
    if (d >= p.neighbor_dist) continue;
    if (inside) r = -r;  // Inside a polygon: push toward the nearest boundary point.
    const Vec2 dir = d > 0.0 ? r / d : Vec2{};
    f.obstacles += (p.wall_strength / p.wall_range * std::exp(-d / p.wall_range)) * dir;
  }
  f.obstacles *= p.wall_factor;

  // Group coherence (unit pull toward the group centre when farther than (n - 1)/2 m) and
  // group repulsion (sum of r_a - r_j over members closer than group_repulsion_range), as
  // PySocialForce's GroupCoherenceForce / GroupRepulsiveForce.
  if (group.size() > 1) {
    Vec2 com;
    for (int j : group) com += agents[j].position;
    com = com / static_cast<double>(group.size());
    const Vec2 to_com = com - a.position;
    const double threshold = 0.5 * static_cast<double>(group.size() - 1);
    if (norm(to_com) >= threshold) f.group += p.group_coherence * normalized(to_com);
    Vec2 rep;
    for (int j : group) {
      if (j == id) continue;
      const Vec2 d = a.position - agents[j].position;
      if (norm(d) < p.group_repulsion_range) rep += d;
    }
    f.group += p.group_repulsion * rep;
  }
  return f;
}

SocialForceModel::SocialForceModel(const SocialForceParams& params, std::span<const Obstacle> obstacles)
    : impl_(std::make_unique<Impl>()) {
  auto check = [](bool ok, const char* name, double value, const char* allowed) {
    if (!ok || !std::isfinite(value)) {
      throw InputError({}, std::string("social_force.") + name + " = " + fmt_double(value) + " is invalid; " + allowed);
    }
  };
  const SocialForceParams& p = params;
  check(p.relaxation_time > 0.0, "relaxation_time", p.relaxation_time, "a finite s > 0");
  check(p.agent_strength >= 0.0, "agent_strength", p.agent_strength, "a finite m^2/s^2 >= 0");
  check(p.agent_range > 0.0, "agent_range", p.agent_range, "a finite m > 0");
  check(p.wall_strength >= 0.0, "wall_strength", p.wall_strength, "a finite m^2/s^2 >= 0");
  check(p.wall_range > 0.0, "wall_range", p.wall_range, "a finite m > 0");
  check(p.fov_degrees >= 0.0 && p.fov_degrees <= 360.0, "fov_degrees", p.fov_degrees, "degrees in [0, 360]");
  check(p.fov_weight >= 0.0, "fov_weight", p.fov_weight, "a finite number >= 0");
  check(p.max_speed_factor > 0.0, "max_speed_factor", p.max_speed_factor, "a finite number > 0");
  check(p.agent_factor >= 0.0, "agent_factor", p.agent_factor, "a finite number >= 0");
  check(p.wall_factor >= 0.0, "wall_factor", p.wall_factor, "a finite number >= 0");
  check(p.neighbor_dist >= 0.0, "neighbor_dist", p.neighbor_dist, "a finite m >= 0");
  check(p.slowdown_distance >= 0.0, "slowdown_distance", p.slowdown_distance, "a finite m >= 0");
  check(p.group_coherence >= 0.0, "group_coherence", p.group_coherence, "a finite m/s^2 >= 0");
  check(p.group_repulsion >= 0.0, "group_repulsion", p.group_repulsion, "a finite 1/s^2 >= 0");
  check(p.group_repulsion_range >= 0.0, "group_repulsion_range", p.group_repulsion_range, "a finite m >= 0");
  impl_->params = params;
  impl_->cos_half_fov = std::cos(0.5 * params.fov_degrees * std::numbers::pi / 180.0);

  for (const Obstacle& ob : obstacles) {
    const bool segment = ob.kind == Obstacle::Kind::Segment;
    if (segment ? ob.vertices.size() != 2 : ob.vertices.size() < 3) {
      throw InputError(ob.where, std::string("obstacle has ") + std::to_string(ob.vertices.size()) +
                                     " vertices; a segment has exactly 2, a box or polygon at least 3");
    }
    Chain c;
    c.points = ob.vertices;
    c.closed = !segment;
    c.lo = c.hi = c.points[0];
    for (const Vec2& v : c.points) {
      if (!is_finite(v))
        throw InputError(ob.where, "obstacle vertex is not finite; coordinates must be finite numbers (m)");
      c.lo = {std::min(c.lo.x, v.x), std::min(c.lo.y, v.y)};
      c.hi = {std::max(c.hi.x, v.x), std::max(c.hi.y, v.y)};
    }
    impl_->chains.push_back(std::move(c));
  }
}

SocialForceModel::~SocialForceModel() = default;
SocialForceModel::SocialForceModel(SocialForceModel&&) noexcept = default;
SocialForceModel& SocialForceModel::operator=(SocialForceModel&&) noexcept = default;

const SocialForceParams& SocialForceModel::params() const { return impl_->params; }

SocialForces SocialForceModel::forces(std::span<const SocialForceAgent> agents, int id, double time_step) const {
  assert(id >= 0 && static_cast<std::size_t>(id) < agents.size());
  const double cut_sq = impl_->params.neighbor_dist * impl_->params.neighbor_dist;
  std::vector<int> neighbors, group;
  for (int j = 0; j < static_cast<int>(agents.size()); ++j) {
    if (j != id && agents[j].visible && norm_sq(agents[j].position - agents[id].position) < cut_sq)
      neighbors.push_back(j);
    if (agents[id].group >= 0 && agents[j].group == agents[id].group && (j == id || agents[j].visible))
      group.push_back(j);
  }
  return impl_->forces(agents, id, time_step, neighbors, group);
}

void SocialForceModel::compute(std::span<const SocialForceAgent> agents, std::span<const int> ids, double time_step,
                               std::span<Vec2> out) const {
  assert(out.size() == ids.size());
  assert(time_step > 0.0);
  const Impl& m = *impl_;
  const double cut = m.params.neighbor_dist;
  AgentGrid grid;
  if (cut > 0.0) grid.build(agents, cut);

  // Group members, sorted by (group, index): an agent's group is a contiguous run.
  std::vector<std::pair<int, int>> by_group;
  for (int j = 0; j < static_cast<int>(agents.size()); ++j) {
    if (agents[j].group >= 0) by_group.emplace_back(agents[j].group, j);
  }
  std::sort(by_group.begin(), by_group.end());

  std::vector<int> neighbors, group, candidates;
  for (std::size_t k = 0; k < ids.size(); ++k) {
    const int id = ids[k];
    assert(id >= 0 && static_cast<std::size_t>(id) < agents.size());
    const SocialForceAgent& a = agents[id];
    assert(is_finite(a.position) && is_finite(a.velocity) && is_finite(a.goal));

    candidates.clear();
    if (cut > 0.0) grid.candidates(a.position, cut, candidates);
    std::sort(candidates.begin(), candidates.end());  // index order, as forces() sums
    neighbors.clear();
    for (int j : candidates) {
      if (j != id && norm_sq(agents[j].position - a.position) < cut * cut) neighbors.push_back(j);
    }
    group.clear();
    if (a.group >= 0) {
      auto it = std::lower_bound(by_group.begin(), by_group.end(), std::pair<int, int>{a.group, 0});
      for (; it != by_group.end() && it->first == a.group; ++it) {
        if (it->second == id || agents[it->second].visible) group.push_back(it->second);
      }
    }
    const Vec2 force = m.forces(agents, id, time_step, neighbors, group).total();
    out[k] = clip_length(a.velocity + force * time_step, m.params.max_speed_factor * a.v_pref);
  }
}

}  // namespace cg
