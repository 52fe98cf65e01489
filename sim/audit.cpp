// Collision and comfort audit on FCL (sim/audit.h, docs/audit.md).
//
// Agents are fcl::Sphered at z = 0 in one DynamicAABBTreeCollisionManager that persists
// between steps (translations set, computeAABB(), manager.update()). Obstacles are static
// prisms in a second manager: a segment is a zero-radius fcl::Capsuled lying in the plane,
// a rectangle an fcl::Boxd, any other convex polygon an fcl::Convexd prism. Because every
// shape is a prism around z = 0 (or a sphere centred there), FCL's 3-D distances are the
// exact 2-D circle/segment/box distances.
//
// One broad-phase distance traversal per manager pair finds the candidates: FCL prunes
// subtrees whose AABB distance is >= the callback's running `dist`, and the callback holds
// that at max(smallest agent-agent distance so far, largest comfort distance). So every pair
// closer than its comfort distance is visited, and so is the closest agent pair (the
// episode's minimum separation), while far pairs are pruned: O(n log n) per step.
// Candidates get fcl::distance; a non-positive answer (FCL's specialised sphere routines
// return -1 on contact) is replaced by -penetration depth from fcl::collide's contact.
//
// Swept (between samples): an agent that moved m metres since the previous step can have
// touched, in between, only what is now within m of it (two agents: within the sum of both
// moves), so the traversal's floor grows by twice the largest move of the step and the
// candidates get the exact closest approach of their linear motions.
#include "sim/audit.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <sstream>
#include <stdexcept>

#include <fcl/fcl.h>
#include <nlohmann/json.hpp>

#include "sim/scene_geometry.h"
#include "sim/util/atomic_file.h"

namespace cg {
namespace {

using fcl::CollisionObjectd;
using fcl::Vector3d;

constexpr double kInf = std::numeric_limits<double>::infinity();

/// User data of an FCL object: agent index i >= 0, obstacle k as -1 - k.
void* tag(int code) { return reinterpret_cast<void*>(static_cast<std::intptr_t>(code)); }
int untag(const CollisionObjectd* o) { return static_cast<int>(reinterpret_cast<std::intptr_t>(o->getUserData())); }

/// Exact surface distance (m) between two FCL objects; negative = -penetration depth.
double exact_distance(const CollisionObjectd* o1, const CollisionObjectd* o2) {
  fcl::DistanceRequestd request;
  request.distance_tolerance = 1e-12;  // only the GJK path (Convexd) uses it
  fcl::DistanceResultd result;
  fcl::distance(o1, o2, request, result);
  if (result.min_distance > 0.0) return result.min_distance;
  // In contact: FCL's distance says -1; the contact gives the penetration depth.
  fcl::CollisionRequestd creq(1, true);
  fcl::CollisionResultd cres;
  fcl::collide(o1, o2, creq, cres);
  if (!cres.isCollision() || cres.numContacts() == 0) return 0.0;
  return 0.0 - cres.getContact(0).penetration_depth;
}

/// Signed surface distance (m) from a disc (centre c, radius r) to a convex CCW polygon:
/// exact, for the contact case where FCL's sphere-convex penetration depth (libccd MPR)
/// is only approximate (errors of 10% measured).
double disc_polygon_distance(Vec2 c, double r, const std::vector<Vec2>& poly) {
  double edge = kInf;
  bool inside = true;
  for (std::size_t i = 0; i < poly.size(); ++i) {
    const Vec2 a = poly[i], ab = poly[(i + 1) % poly.size()] - a;
    const double s = std::clamp(dot(c - a, ab) / norm_sq(ab), 0.0, 1.0);
    edge = std::min(edge, norm(c - (a + ab * s)));
    inside = inside && det(ab, c - a) > 0;
  }
  return inside ? -(edge + r) : edge - r;
}

/// An obstacle as an FCL shape and pose (z is the extrusion axis, half-height `h`).
/// The vertices counter-clockwise (reversed when the polygon's signed area is negative).
std::vector<Vec2> counter_clockwise(std::vector<Vec2> v) {
  double area2 = 0;
  for (std::size_t i = 0; i < v.size(); ++i) area2 += det(v[i], v[(i + 1) % v.size()]);
  if (area2 < 0) std::reverse(v.begin(), v.end());
  return v;
}

std::unique_ptr<CollisionObjectd> make_obstacle(const Obstacle& ob) {
  const std::vector<Vec2> v = ob.vertices.size() > 2 ? counter_clockwise(ob.vertices) : ob.vertices;
  if (v.empty()) throw std::invalid_argument("audit: obstacle without vertices");
  for (const Vec2& p : v) {
    if (!is_finite(p)) throw std::invalid_argument("audit: obstacle vertex is not finite");
  }
  double extent = 0;
  for (const Vec2& p : v) extent = std::max(extent, norm(p - v.front()));
  // Half-height well beyond any in-plane depth, so the z faces are never the nearest.
  const double h = 2.0 * extent + 10.0;
  fcl::Transform3d tf = fcl::Transform3d::Identity();

  if (ob.kind == Obstacle::Kind::Segment || v.size() <= 2) {
    const Vec2 a = v.front(), b = v.back();
    const double len = norm(b - a);
    const Vec2 u = len > 0 ? (b - a) / len : Vec2{1, 0};
    // Columns: x -> +z, y -> (u_y, -u_x), z -> u (the capsule axis along the segment).
    fcl::Matrix3d r;
    r << 0, u.y, u.x,  //
        0, -u.x, u.y,  //
        1, 0, 0;
    tf.linear() = r;
    tf.translation() = Vector3d(0.5 * (a.x + b.x), 0.5 * (a.y + b.y), 0);
    return std::make_unique<CollisionObjectd>(std::make_shared<fcl::Capsuled>(0.0, len), tf);
  }

  if (v.size() == 4) {
    // A rectangle becomes a box: sides v0v1 and v1v2 perpendicular, v3 = v0 + (v2 - v1).
    const Vec2 e0 = v[1] - v[0], e1 = v[2] - v[1];
    const double w = norm(e0), d = norm(e1);
    const double scale = std::max(w, d);
    if (w > 0 && d > 0 && std::abs(dot(e0, e1)) <= 1e-12 * scale * scale &&
        norm(v[3] - (v[0] + (v[2] - v[1]))) <= 1e-12 * scale) {
      const Vec2 u = e0 / w;
      fcl::Matrix3d r;
      r << u.x, -u.y, 0,  //
          u.y, u.x, 0,    //
          0, 0, 1;
      tf.linear() = r;
      const Vec2 c = (v[0] + v[2]) * 0.5;
      tf.translation() = Vector3d(c.x, c.y, 0);
      return std::make_unique<CollisionObjectd>(std::make_shared<fcl::Boxd>(w, d, 2 * h), tf);
    }
  }

  // A convex polygon, counter-clockwise, as a prism: vertices 0..n-1 at z = -h, n..2n-1 at +h.
  const int n = static_cast<int>(v.size());
  auto verts = std::make_shared<std::vector<Vector3d>>();
  for (int i = 0; i < n; ++i) verts->emplace_back(v[i].x, v[i].y, -h);
  for (int i = 0; i < n; ++i) verts->emplace_back(v[i].x, v[i].y, h);
  auto faces = std::make_shared<std::vector<int>>();
  faces->push_back(n);  // bottom, seen from below: clockwise in the plane
  for (int i = n - 1; i >= 0; --i) faces->push_back(i);
  faces->push_back(n);  // top
  for (int i = 0; i < n; ++i) faces->push_back(n + i);
  for (int i = 0; i < n; ++i) {  // sides
    const int j = (i + 1) % n;
    faces->insert(faces->end(), {4, i, j, n + j, n + i});
  }
  return std::make_unique<CollisionObjectd>(std::make_shared<fcl::Convexd>(verts, n + 2, faces), tf);
}

/// An event before its ids are known: agent index i, and j (agent index) or obstacle code.
struct Pending {
  int i = 0;
  int j = 0;
  double distance = 0;
  double t = 0;  ///< s
};

/// The first s in (0, s_neg] where a convex f, >= 0 at 0 and < 0 at s_neg, becomes < 0
/// (bisection to 2^-60).
template <class F>
double first_negative(F f, double s_neg) {
  double lo = 0.0, hi = s_neg;
  for (int it = 0; it < 60; ++it) {
    const double mid = 0.5 * (lo + hi);
    (f(mid) < 0.0 ? hi : lo) = mid;
  }
  return hi;
}

}  // namespace

std::optional<SweptContact> swept_disc_contact(Vec2 a0, Vec2 a1, double ra, Vec2 b0, Vec2 b1, double rb) {
  // Relative centre d(s) = d0 + s e, s in [0, 1]; contact when |d(s)| < R = ra + rb.
  const Vec2 d0 = b0 - a0, e = (b1 - b0) - (a1 - a0);
  const double R = ra + rb;
  if (norm(d0) - R < 0.0) return std::nullopt;  // already in contact: the previous step's
  const double ee = norm_sq(e);
  if (ee == 0.0) return std::nullopt;                           // no relative motion: as at s = 0
  const double s_min = std::clamp(-dot(d0, e) / ee, 0.0, 1.0);  // closest approach
  const double closest = norm(d0 + s_min * e) - R;
  if (!(closest < 0.0)) return std::nullopt;
  // |d0 + s e|^2 = R^2: the smaller root (ee s^2 + 2 b s + c = 0, c >= 0, b < 0 here).
  const double b = dot(d0, e), c = norm_sq(d0) - R * R;
  const double s = std::clamp(c / (-b + std::sqrt(std::max(0.0, b * b - ee * c))), 0.0, s_min);
  return SweptContact{s, closest};
}

std::optional<SweptContact> swept_obstacle_contact(Vec2 p0, Vec2 p1, double r, const Obstacle& obstacle) {
  const auto f = [&](double s) { return obstacle_signed_distance(obstacle, p0 + s * (p1 - p0)) - r; };
  if (f(0.0) < 0.0) return std::nullopt;
  // Golden-section search for the minimum of the convex f on [0, 1].
  constexpr double kInvPhi = 0.6180339887498949;
  double lo = 0.0, hi = 1.0;
  double x1 = hi - kInvPhi * (hi - lo), x2 = lo + kInvPhi * (hi - lo);
  double f1 = f(x1), f2 = f(x2);
  while (hi - lo > 1e-12) {
    if (f1 <= f2) {
      hi = x2, x2 = x1, f2 = f1;
      x1 = hi - kInvPhi * (hi - lo), f1 = f(x1);
    } else {
      lo = x1, x1 = x2, f1 = f2;
      x2 = lo + kInvPhi * (hi - lo), f2 = f(x2);
    }
  }
  double s_min = 0.5 * (lo + hi), closest = f(s_min);
  if (const double end = f(1.0); end < closest) s_min = 1.0, closest = end;
  if (!(closest < 0.0)) return std::nullopt;
  return SweptContact{first_negative(f, s_min), closest};
}

struct ComfortAudit::Impl {
  std::vector<std::unique_ptr<CollisionObjectd>> obstacle_objects;
  /// Vertices (CCW) of obstacles built as fcl::Convexd, empty for the exact primitives.
  std::vector<std::vector<Vec2>> convex_polygons;
  fcl::DynamicAABBTreeCollisionManagerd obstacle_manager;
  std::vector<std::shared_ptr<fcl::Sphered>> spheres;
  std::vector<std::unique_ptr<CollisionObjectd>> agent_objects;
  fcl::DynamicAABBTreeCollisionManagerd agent_manager;
  std::optional<double> comfort_override;
  /// The obstacles as given (polygons counter-clockwise), for the swept check.
  std::vector<Obstacle> obstacles;
  bool swept = true;

  /// The previous check_step of the same episode (swept check).
  int prev_episode = -1;
  double prev_t = 0;               ///< s
  std::vector<Vec2> prev_pos;      ///< m, per agent index
  std::vector<char> prev_present;  ///< per agent index: audited in the previous step
  std::vector<double> moved;       ///< m, per agent index: distance since then (0 if absent)

  // Per-step inputs and scratch, read by the FCL callbacks.
  std::span<const char> active;
  std::span<const Vec2> pos;
  double t = 0;                ///< s: this step's time
  double sweep_margin = 0;     ///< m: twice the largest move since the previous step
  double floor_threshold = 0;  ///< m: largest comfort distance of the step (> 0).
  double best_separation = kInf;
  /// m: smallest distance of an agent-agent event, collisions between samples included.
  double best_swept = kInf;
  std::vector<double> comfort_buf;
  std::vector<Pending> pending;
  std::vector<AuditEvent> events;

  bool is_active(int i) const { return active.empty() || active[i] != 0; }
  bool was_present(int i) const { return swept && i < static_cast<int>(prev_present.size()) && prev_present[i]; }
  /// A collision between the previous step and this one, of agents i and j, apart at both.
  std::optional<SweptContact> swept_agents(int i, int j) const {
    if (!was_present(i) || !was_present(j)) return std::nullopt;
    return swept_disc_contact(prev_pos[i], pos[i], spheres[i]->radius, prev_pos[j], pos[j], spheres[j]->radius);
  }
  std::optional<SweptContact> swept_obstacle(int i, int k) const {
    if (!was_present(i) || moved[i] == 0.0) return std::nullopt;
    return swept_obstacle_contact(prev_pos[i], pos[i], spheres[i]->radius, obstacles[k]);
  }
  /// The pending event of a candidate pair at surface distance d (m) now: a collision now,
  /// else one between samples, else a comfort violation; nullopt when none.
  template <class Swept>
  std::optional<Pending> classify(int i, int j, double d, double comfort, Swept swept_contact) const {
    if (d >= 0.0)
      if (const auto hit = swept_contact()) return Pending{i, j, hit->distance, prev_t + hit->s * (t - prev_t)};
    if (d < comfort) return Pending{i, j, d, t};
    return std::nullopt;
  }
  double comfort_of(int i) const { return comfort_buf[i]; }

  bool needs_build = true;  ///< the agent tree must be built from the current poses.
  /// m: an agent moving this far (x or y) since the last build triggers a rebuild.
  /// Between builds the tree is only refitted (FCL's update()), which keeps its topology:
  /// cheap, but pruning worsens as agents cross. FCL's own incremental rebalancing
  /// (10 leaf reinsertions per update) is switched off: it cost more than the whole audit
  /// at 6 agents. The distance is measured: docs/audit.md, "How it is computed".
  static constexpr double kRebuildDistance = 1.5;
  std::vector<Vector3d> built_at;  ///< m: agent translations when the tree was last built.

  /// Keeps one sphere per agent; the tree is rebuilt (after the poses are set) when the
  /// count changes, since a tree built from stale poses prunes nothing.
  void resize(int n) {
    if (static_cast<int>(agent_objects.size()) == n) return;
    while (static_cast<int>(agent_objects.size()) < n) {
      const int i = static_cast<int>(agent_objects.size());
      auto s = std::make_shared<fcl::Sphered>(0.3);
      auto o = std::make_unique<CollisionObjectd>(s);
      o->setUserData(tag(i));
      o->computeAABB();
      spheres.push_back(std::move(s));
      agent_objects.push_back(std::move(o));
    }
    spheres.resize(n);
    agent_objects.resize(n);
    needs_build = true;
  }

  /// Registers the agents afresh (top-down build from their current AABBs) when needed,
  /// else refits the tree to the new AABBs.
  void build_or_update() {
    double moved_max = 0;
    if (built_at.size() != agent_objects.size()) needs_build = true;
    for (std::size_t i = 0; !needs_build && i < agent_objects.size(); ++i) {
      const Vector3d d = agent_objects[i]->getTranslation() - built_at[i];
      moved_max = std::max(moved_max, std::max(std::abs(d.x()), std::abs(d.y())));
    }
    if (moved_max > kRebuildDistance) needs_build = true;
    if (needs_build) {
      built_at.resize(agent_objects.size());
      for (std::size_t i = 0; i < agent_objects.size(); ++i) built_at[i] = agent_objects[i]->getTranslation();
      agent_manager.clear();
      std::vector<CollisionObjectd*> objs;
      for (auto& o : agent_objects) objs.push_back(o.get());
      agent_manager.registerObjects(objs);
      agent_manager.tree_incremental_balance_pass = 0;
      agent_manager.setup();
      needs_build = false;
    } else {
      agent_manager.update();
    }
  }

  static bool agent_agent(CollisionObjectd* o1, CollisionObjectd* o2, void* data, double& dist) {
    auto* self = static_cast<Impl*>(data);
    const int i = untag(o1), j = untag(o2);
    if (self->is_active(i) && self->is_active(j)) {
      const double threshold = std::max(self->best_separation, self->floor_threshold);
      if (o1->getAABB().distance(o2->getAABB()) < threshold) {
        const double d = exact_distance(o1, o2);
        self->best_separation = std::min(self->best_separation, d);
        const double comfort = pair_comfort_distance(self->comfort_of(i), self->comfort_of(j));
        const auto p = self->classify(i, j, d, comfort, [&] { return self->swept_agents(i, j); });
        if (p) {
          self->pending.push_back(*p);
          self->best_swept = std::min(self->best_swept, p->distance);
        }
      }
    }
    dist = std::max(self->best_separation, self->floor_threshold);
    return false;
  }

  static bool agent_obstacle(CollisionObjectd* o1, CollisionObjectd* o2, void* data, double& dist) {
    auto* self = static_cast<Impl*>(data);
    int i = untag(o1), k = untag(o2);
    if (i < 0) std::swap(i, k);
    // At least 1e-9 m, so an overlap is visited even with a comfort distance of 0.
    const double reach = std::max({self->comfort_of(i), self->was_present(i) ? self->moved[i] : 0.0, 1e-9});
    if (self->is_active(i) && o1->getAABB().distance(o2->getAABB()) < reach) {
      const CollisionObjectd* agent = untag(o1) >= 0 ? o1 : o2;
      double d = exact_distance(o1, o2);
      const auto& poly = self->convex_polygons[-1 - k];
      if (d <= 0 && !poly.empty()) {
        const Vector3d c = agent->getTranslation();
        d = disc_polygon_distance({c.x(), c.y()}, self->spheres[i]->radius, poly);
      }
      const int index = -1 - k;
      const auto p = self->classify(i, k, d, self->comfort_of(i), [&] { return self->swept_obstacle(i, index); });
      if (p) self->pending.push_back(*p);
    }
    dist = self->floor_threshold;
    return false;
  }
};

double event_comfort_distance(const AuditEvent& e, std::span<const double> comfort) {
  const double own = comfort[static_cast<std::size_t>(e.a)];
  return e.with_obstacle() ? own : pair_comfort_distance(own, comfort[static_cast<std::size_t>(e.b)]);
}

double comfort_violation_depth(const AuditEvent& e, std::span<const double> comfort) {
  const double c = event_comfort_distance(e, comfort);
  return c > 0 ? std::clamp((c - e.distance) / c, 0.0, 1.0) : 0.0;
}

ComfortAudit::ComfortAudit(std::span<const Obstacle> obstacles) : impl_(std::make_unique<Impl>()) {
  std::vector<CollisionObjectd*> objs;
  for (std::size_t k = 0; k < obstacles.size(); ++k) {
    Obstacle ob = obstacles[k];
    if (ob.vertices.size() > 2) ob.vertices = counter_clockwise(std::move(ob.vertices));
    impl_->obstacles.push_back(std::move(ob));
    auto o = make_obstacle(obstacles[k]);
    o->setUserData(tag(obstacle_code(static_cast<int>(k))));
    const bool convex = o->getObjectType() == fcl::OT_GEOM && o->getNodeType() == fcl::GEOM_CONVEX;
    impl_->convex_polygons.push_back(convex ? counter_clockwise(obstacles[k].vertices) : std::vector<Vec2>{});
    o->computeAABB();
    objs.push_back(o.get());
    impl_->obstacle_objects.push_back(std::move(o));
  }
  impl_->obstacle_manager.registerObjects(objs);
  impl_->obstacle_manager.setup();
}

ComfortAudit::~ComfortAudit() = default;
ComfortAudit::ComfortAudit(ComfortAudit&&) noexcept = default;
ComfortAudit& ComfortAudit::operator=(ComfortAudit&&) noexcept = default;

void ComfortAudit::set_comfort_override(std::optional<double> d) {
  if (d && !(std::isfinite(*d) && *d >= 0))
    throw std::invalid_argument("audit: comfort distance must be finite and >= 0");
  impl_->comfort_override = d;
}

void ComfortAudit::set_swept(bool swept) { impl_->swept = swept; }

void ComfortAudit::check_step(int episode, int step, double t, std::span<const Vec2> pos,
                              std::span<const double> radius, std::span<const double> comfort,
                              std::span<const char> active, AuditReport& report, std::span<const int> ids) {
  Impl& m = *impl_;
  const int n = static_cast<int>(pos.size());
  if (radius.size() != pos.size() || (!comfort.empty() && comfort.size() != pos.size()) ||
      (!active.empty() && active.size() != pos.size()) || (!ids.empty() && ids.size() != pos.size())) {
    throw std::invalid_argument("audit: check_step spans must have one entry per agent");
  }
  m.resize(n);
  m.active = active;
  m.comfort_buf.resize(n);
  double cmax = 0;
  for (int i = 0; i < n; ++i) {
    const double c = m.comfort_override ? *m.comfort_override : comfort.empty() ? kDefaultComfortDistance : comfort[i];
    if (!(std::isfinite(c) && c >= 0)) throw std::invalid_argument("audit: comfort distance must be finite and >= 0");
    m.comfort_buf[i] = c;
    if (!m.is_active(i)) continue;  // a removed agent keeps its last pose in the tree
    if (!is_finite(pos[i]) || !(std::isfinite(radius[i]) && radius[i] > 0)) {
      throw std::invalid_argument("audit: agent position and radius must be finite, radius > 0");
    }
    cmax = std::max(cmax, c);
    fcl::Sphered& s = *m.spheres[i];
    if (s.radius != radius[i]) {
      s.radius = radius[i];
      s.computeLocalAABB();
    }
    CollisionObjectd& o = *m.agent_objects[i];
    o.setTranslation(Vector3d(pos[i].x, pos[i].y, 0.0));
    o.computeAABB();  // setTranslation does not refresh the AABB
  }
  m.build_or_update();

  // Moves since the previous step of this episode (a new episode starts afresh).
  if (episode != m.prev_episode) m.prev_present.clear();
  m.moved.assign(n, 0.0);
  double max_moved = 0;
  for (int i = 0; i < n; ++i) {
    if (!m.was_present(i) || !m.is_active(i)) continue;
    m.moved[i] = norm(pos[i] - m.prev_pos[i]);
    max_moved = std::max(max_moved, m.moved[i]);
  }
  m.pos = pos;
  m.t = t;

  // Strictly positive, so overlapping AABBs (distance 0) are never pruned.
  m.floor_threshold = std::max({cmax, 2.0 * max_moved, 1e-9});
  m.best_separation = kInf;
  m.best_swept = kInf;
  m.pending.clear();
  m.agent_manager.distance(&m, &Impl::agent_agent);
  if (!m.obstacle_objects.empty()) m.agent_manager.distance(&m.obstacle_manager, &m, &Impl::agent_obstacle);

  // Events with ids, sorted by (a, b): agents first by id, then obstacles by index.
  auto id_of = [&](int i) { return ids.empty() ? i : ids[i]; };
  std::vector<AuditEvent>& events = m.events;
  events.clear();
  for (const Pending& p : m.pending) {
    AuditEvent e{episode, step, p.t, id_of(p.i), 0, p.distance};
    if (p.j >= 0) {
      e.b = id_of(p.j);
      if (e.b < e.a) std::swap(e.a, e.b);
    } else {
      e.b = p.j;
    }
    events.push_back(e);
  }
  std::sort(events.begin(), events.end(), [](const AuditEvent& x, const AuditEvent& y) {
    const auto key = [](const AuditEvent& e) { return std::make_tuple(e.a, e.b < 0, e.b < 0 ? -e.b : e.b); };
    return key(x) < key(y);
  });

  // The step counts in its episode's tally (usually the last one; a new one if unseen).
  auto ep_it = report.episodes.end();
  if (report.episodes.empty() || report.episodes.back().episode != episode) {
    ep_it = std::find_if(report.episodes.begin(), report.episodes.end(),
                         [&](const EpisodeAudit& e) { return e.episode == episode; });
    if (ep_it == report.episodes.end()) {
      report.episodes.push_back({});
      report.episodes.back().episode = episode;
      ep_it = report.episodes.end() - 1;
    }
  } else {
    ep_it = report.episodes.end() - 1;
  }
  EpisodeAudit& ep = *ep_it;
  ++ep.steps;
  bool any_collision = false, any_violation = false;
  for (const AuditEvent& e : events) {
    if (e.distance < 0) {
      report.collisions.push_back(e);
      any_collision = true;
    } else {
      report.comfort_violations.push_back(e);
      any_violation = true;
    }
  }
  ep.collision_steps += any_collision;
  ep.violation_steps += any_violation;
  ep.min_separation = std::min({ep.min_separation, m.best_separation, m.best_swept});
  report.agents = std::max(report.agents, n);

  m.prev_episode = episode;
  m.prev_t = t;
  m.prev_pos.assign(pos.begin(), pos.end());
  m.prev_present.resize(n);
  for (int i = 0; i < n; ++i) m.prev_present[i] = m.is_active(i);
}

int AuditReport::num_steps() const {
  int s = 0;
  for (const auto& e : episodes) s += e.steps;
  return s;
}

AuditSummary AuditReport::summary() const {
  AuditSummary s;
  s.collision_count = static_cast<int>(collisions.size());
  s.comfort_violation_count = static_cast<int>(comfort_violations.size());
  int collided = 0, violation_steps = 0, steps = 0;
  for (const auto& e : episodes) {
    collided += e.collision_steps > 0;
    violation_steps += e.violation_steps;
    steps += e.steps;
    s.min_separation = std::min(s.min_separation, e.min_separation);
  }
  s.collision_episode_rate = episodes.empty() ? 0.0 : static_cast<double>(collided) / episodes.size();
  s.comfort_violation_step_rate = steps == 0 ? 0.0 : static_cast<double>(violation_steps) / steps;
  return s;
}

namespace {
nlohmann::json event_json(const AuditEvent& e) {
  nlohmann::json b =
      e.with_obstacle() ? nlohmann::json("obstacle:" + std::to_string(e.obstacle_index())) : nlohmann::json(e.b);
  return {{"episode", e.episode}, {"step", e.step}, {"t", e.t}, {"a", e.a}, {"b", b}, {"distance", e.distance}};
}
nlohmann::json finite_or_null(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }
}  // namespace

nlohmann::json AuditReport::to_json() const {
  const AuditSummary s = summary();
  nlohmann::json j;
  j["episodes"] = num_episodes();
  j["agents"] = agents;
  j["steps"] = num_steps();
  j["collisions"] = nlohmann::json::array();
  for (const auto& e : collisions) j["collisions"].push_back(event_json(e));
  j["comfort_violations"] = nlohmann::json::array();
  for (const auto& e : comfort_violations) j["comfort_violations"].push_back(event_json(e));
  j["summary"] = {{"collision_count", s.collision_count},
                  {"collision_episode_rate", s.collision_episode_rate},
                  {"comfort_violation_count", s.comfort_violation_count},
                  {"comfort_violation_step_rate", s.comfort_violation_step_rate},
                  {"min_separation", finite_or_null(s.min_separation)}};
  return j;
}

std::string AuditReport::to_text() const {
  const AuditSummary s = summary();
  int collided = 0, violation_steps = 0;
  for (const auto& e : episodes) {
    collided += e.collision_steps > 0;
    violation_steps += e.violation_steps;
  }
  char buf[512];
  std::ostringstream out;
  std::snprintf(buf, sizeof buf, "audited %d episodes, %d agents, %d steps\n", num_episodes(), agents, num_steps());
  out << buf;
  std::snprintf(buf, sizeof buf, "collisions:         %d pair-steps in %d episodes (episode rate %.4f)\n",
                s.collision_count, collided, s.collision_episode_rate);
  out << buf;
  std::snprintf(buf, sizeof buf, "comfort violations: %d pair-steps in %d steps (step rate %.4f)\n",
                s.comfort_violation_count, violation_steps, s.comfort_violation_step_rate);
  out << buf;
  if (std::isfinite(s.min_separation)) {
    std::snprintf(buf, sizeof buf, "min separation:     %.4f m (agent-agent surface distance)\n", s.min_separation);
  } else {
    std::snprintf(buf, sizeof buf, "min separation:     none (no step had two agents)\n");
  }
  out << buf;
  const std::size_t shown = std::min<std::size_t>(collisions.size(), 10);
  for (std::size_t k = 0; k < shown; ++k) {
    const AuditEvent& e = collisions[k];
    std::string b =
        e.with_obstacle() ? "obstacle " + std::to_string(e.obstacle_index()) : "agent " + std::to_string(e.b);
    std::snprintf(buf, sizeof buf, "  collision: episode %d step %d t=%.3f s agent %d - %s, distance %.4f m\n",
                  e.episode, e.step, e.t, e.a, b.c_str(), e.distance);
    out << buf;
  }
  if (collisions.size() > shown) out << "  ... " << collisions.size() - shown << " more collisions\n";
  return out.str();
}

void AuditReport::write_json(const std::string& path) const { write_file_atomic(path, to_json().dump(2) + "\n"); }

AuditReport audit_trajectories(const TrajectorySet& set, std::span<const Obstacle> obstacles, double comfort,
                               bool swept) {
  if (!(std::isfinite(comfort) && comfort >= 0))
    throw std::invalid_argument("audit: comfort distance must be finite and >= 0");
  ComfortAudit audit(obstacles);
  audit.set_comfort_override(comfort);
  audit.set_swept(swept);
  AuditReport report;
  std::vector<Vec2> pos;
  std::vector<double> radius;
  std::vector<char> active;
  std::vector<int> ids, steps;
  std::vector<std::size_t> cursor;
  for (int ep : set.episodes()) {
    const auto trs = set.episode(ep);
    const std::size_t n = trs.size();
    pos.assign(n, Vec2{});
    radius.assign(n, 0.3);
    active.assign(n, 0);
    ids.resize(n);
    cursor.assign(n, 0);
    steps.clear();
    for (std::size_t i = 0; i < n; ++i) {
      ids[i] = trs[i]->agent;
      radius[i] = trs[i]->radius;
      for (const auto& p : trs[i]->points) steps.push_back(p.step);
    }
    std::sort(steps.begin(), steps.end());
    steps.erase(std::unique(steps.begin(), steps.end()), steps.end());
    // A step's agents are those with a row at that step; t comes from the first of them.
    for (int step : steps) {
      double t = 0;
      bool have_t = false;
      for (std::size_t i = 0; i < n; ++i) {
        const auto& pts = trs[i]->points;
        std::size_t& c = cursor[i];
        while (c < pts.size() && pts[c].step < step) ++c;
        active[i] = c < pts.size() && pts[c].step == step;
        if (active[i]) {
          pos[i] = pts[c].position;
          if (!have_t) t = pts[c].t, have_t = true;
        }
      }
      audit.check_step(ep, step, t, pos, radius, {}, active, report, ids);
    }
  }
  return report;
}

}  // namespace cg
