// Scene files (scenes/*.toml, format in docs/scenes.md): parsing with toml++ and
// validation. Every problem becomes an InputError "FILE:LINE:COLUMN: what is wrong; what
// is allowed", positioned at the offending key or value. Agent placement for one episode
// (the generators) lives in scene_generators.cpp.
#include <algorithm>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <numbers>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <toml++/toml.h>

#include "sim/scene.h"
#include "sim/scene_geometry.h"
#include "sim/util/atomic_file.h"
#include "sim/util/suggest.h"

namespace cg {
namespace {

using Keys = std::span<const std::string_view>;

/// Largest magnitude (m, s, ...) accepted for any coordinate or length: keeps every
/// derived quantity (grid cells, areas) far from overflow.
constexpr double kMaxMagnitude = 1e6;
/// Limits on valid but hostile scenes (docs/scenes.md, "Limits"), far above any real use: the
/// shipped scenes have at most 160 control steps of at most 8 substeps and 20 agents.
constexpr double kMaxEpisodeSteps = 100000;   // control steps: ceil(time_limit / time_step)
constexpr double kMaxPhysicsSteps = 1000000;  // Box2D steps an episode: control steps * substeps
constexpr long long kMaxAgents = 100000;      // per scene: explicit + every generator's
/// Box2D 2.4's b2_maxPolygonVertices.
constexpr std::size_t kMaxPolygonVertices = 8;
/// Shortest polygon edge (m): Box2D welds vertices closer than half its linear slop.
constexpr double kMinEdge = 0.01;

constexpr std::string_view kTopKeys[] = {"name",         "time_step",        "time_limit", "substeps",  "physics",
                                         "episode_end",  "comfort_distance", "bounds",     "obstacles", "orca",
                                         "social_force", "agent_defaults",   "agents",     "generators"};
constexpr std::string_view kBoundsKeys[] = {"xmin", "ymin", "xmax", "ymax"};
constexpr std::string_view kObstacleTypes[] = {"segment", "box", "polygon"};
constexpr std::string_view kOrcaKeys[] = {"neighbor_dist", "max_neighbors",       "time_horizon", "time_horizon_obst",
                                          "radius_margin", "stopped_as_obstacle", "arithmetic"};
constexpr std::string_view kPhysics[] = {"box2d", "kinematic"};
constexpr std::string_view kEpisodeEnds[] = {"all_agents", "crowdnav_robot"};
constexpr std::string_view kArithmetic[] = {"double", "float"};
constexpr std::string_view kSocialForceKeys[] = {"relaxation_time", "agent_strength",  "agent_range",
                                                 "wall_strength",   "wall_range",      "fov_degrees",
                                                 "fov_weight",      "max_speed_factor"};
constexpr std::string_view kAgentDefaultKeys[] = {"radius",           "v_pref",  "controller", "visible",
                                                  "comfort_distance", "on_goal", "role"};
constexpr std::string_view kAgentKeys[] = {"start",   "goal",  "radius",           "v_pref",  "controller",
                                           "visible", "group", "comfort_distance", "on_goal", "role"};
constexpr std::string_view kControllers[] = {"orca", "social_force", "replay", "policy", "idle"};
constexpr std::string_view kOnGoal[] = {"stop", "continue", "remove"};
constexpr std::string_view kRoles[] = {"human", "robot"};
constexpr std::string_view kGeneratorKinds[] = {"circle_crossing", "square_crossing", "group_crossing",
                                                "crowdnav_circle_crossing", "region_flow"};

/// Keys every generator takes: its kind, how many agents, the spawn margin and the
/// per-agent defaults of the agents it makes.
constexpr std::string_view kGeneratorCommonKeys[] = {
    "kind", "num_agents", "spawn_margin", "radius", "v_pref", "controller", "comfort_distance", "on_goal", "visible"};

/// The keys specific to one generator kind.
std::vector<std::string_view> kind_keys(std::string_view kind) {
  if (kind == "circle_crossing") return {"circle_radius"};
  if (kind == "square_crossing") return {"square_width"};
  if (kind == "group_crossing")
    return {"circle_radius", "num_groups", "group_size_min", "group_size_max", "group_spacing"};
  if (kind == "crowdnav_circle_crossing")
    return {"circle_radius", "include_robot", "robot_visible", "robot_radius", "robot_v_pref", "robot_controller"};
  if (kind == "region_flow") return {"region_min", "region_max", "goal_min", "goal_max"};
  return {};
}

std::string fmt(double x) {
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, x);
  return std::string(buf, r.ptr);
}

std::string fmt(Vec2 v) {
  std::string s = "(";
  s += fmt(v.x);
  s += ", ";
  s += fmt(v.y);
  s += ")";
  return s;
}

template <class Range>
std::string join(const Range& items) {
  std::string s;
  for (const auto& k : items) {
    if (!s.empty()) s += ", ";
    s += std::string(k);
  }
  return s;
}

const char* type_name(const toml::node& n) {
  switch (n.type()) {
    case toml::node_type::string: return "a string";
    case toml::node_type::integer: return "an integer";
    case toml::node_type::floating_point: return "a floating-point number";
    case toml::node_type::boolean: return "a boolean";
    case toml::node_type::date: return "a date";
    case toml::node_type::time: return "a time";
    case toml::node_type::date_time: return "a date-time";
    case toml::node_type::table: return "a table";
    case toml::node_type::array: return "an array";
    default: return "nothing";
  }
}

enum class Sign { Any, NonNegative, Positive };

/// Reads typed, checked values out of toml++ tables, turning every problem into an
/// InputError at the offending node.
class Reader {
 public:
  explicit Reader(std::string file) : file_(std::move(file)) {}

  SourcePos at(const toml::source_region& r) const {
    return {file_, static_cast<int>(r.begin.line), static_cast<int>(r.begin.column)};
  }
  SourcePos at(const toml::node& n) const { return at(n.source()); }
  [[noreturn]] void fail(const toml::node& n, const std::string& msg) const { throw InputError(at(n), msg); }
  const std::string& file() const { return file_; }

  /// Rejects any key of `t` not in `allowed`, naming the closest allowed key. When a
  /// rejected key is in `elsewhere` (valid in another variant), `elsewhere_note` says why.
  void check_keys(const toml::table& t, Keys allowed, std::string_view context, Keys elsewhere = {},
                  std::string_view elsewhere_note = {}) const {
    for (auto&& [k, v] : t) {
      const std::string_view name = k.str();
      if (std::find(allowed.begin(), allowed.end(), name) != allowed.end()) continue;
      std::string msg;
      if (std::find(elsewhere.begin(), elsewhere.end(), name) != elsewhere.end()) {
        msg = "key '" + std::string(name) + "' " + std::string(elsewhere_note) + "; ";
      } else {
        msg = "unknown key '" + std::string(name) + "' in " + std::string(context) + "; did you mean '" +
              std::string(closest(name, allowed)) + "'? ";
      }
      msg += "allowed keys: " + join(allowed);
      throw InputError(at(k.source()), msg);
    }
  }

  const toml::table& table(const toml::node& n, std::string_view key) const {
    if (!n.is_table()) fail(n, std::string(key) + " must be a table; got " + type_name(n));
    return *n.as_table();
  }

  double number(const toml::node& n, std::string_view key, Sign sign, std::string_view unit) const {
    double x = 0;
    if (n.is_integer()) {
      x = static_cast<double>(n.as_integer()->get());
    } else if (n.is_floating_point()) {
      x = n.as_floating_point()->get();
    } else {
      fail(n, std::string(key) + " must be a number (" + std::string(unit) + "); got " + type_name(n));
    }
    if (!std::isfinite(x)) fail(n, std::string(key) + " must be a finite number; got " + fmt(x));
    if (std::fabs(x) > kMaxMagnitude)
      fail(n, std::string(key) + " = " + fmt(x) + " is too large; allowed magnitude is at most " + fmt(kMaxMagnitude));
    if (sign == Sign::Positive && !(x > 0))
      fail(n, std::string(key) + " must be > 0 (" + std::string(unit) + "); got " + fmt(x));
    if (sign == Sign::NonNegative && !(x >= 0))
      fail(n, std::string(key) + " must be >= 0 (" + std::string(unit) + "); got " + fmt(x));
    return x;
  }
  double number(const toml::table& t, std::string_view key, double fallback, Sign sign, std::string_view unit) const {
    const toml::node* n = t.get(key);
    return n ? number(*n, key, sign, unit) : fallback;
  }

  long long integer(const toml::node& n, std::string_view key, long long lo, long long hi) const {
    if (!n.is_integer()) fail(n, std::string(key) + " must be an integer; got " + type_name(n));
    const long long v = n.as_integer()->get();
    if (v < lo || v > hi)
      fail(n, std::string(key) + " = " + std::to_string(v) + " is out of range; allowed: " + std::to_string(lo) +
                  " to " + std::to_string(hi));
    return v;
  }
  int integer(const toml::table& t, std::string_view key, int fallback, long long lo, long long hi) const {
    const toml::node* n = t.get(key);
    return n ? static_cast<int>(integer(*n, key, lo, hi)) : fallback;
  }

  bool boolean(const toml::table& t, std::string_view key, bool fallback) const {
    const toml::node* n = t.get(key);
    if (!n) return fallback;
    if (!n->is_boolean()) fail(*n, std::string(key) + " must be true or false; got " + type_name(*n));
    return n->as_boolean()->get();
  }

  std::string string(const toml::node& n, std::string_view key) const {
    if (!n.is_string()) fail(n, std::string(key) + " must be a string; got " + type_name(n));
    return n.as_string()->get();
  }

  /// A string that must be one of `allowed`.
  std::string choice(const toml::node& n, std::string_view key, Keys allowed) const {
    const std::string s = string(n, key);
    if (std::find(allowed.begin(), allowed.end(), s) == allowed.end())
      fail(n, "unknown " + std::string(key) + " '" + s + "'; did you mean '" + std::string(closest(s, allowed)) +
                  "'? allowed: " + join(allowed));
    return s;
  }
  std::string choice(const toml::table& t, std::string_view key, Keys allowed, const std::string& fallback) const {
    const toml::node* n = t.get(key);
    return n ? choice(*n, key, allowed) : fallback;
  }

  /// A point or extent [x, y] (metres).
  Vec2 vec2(const toml::node& n, std::string_view key, Sign sign = Sign::Any) const {
    const toml::array* a = n.as_array();
    if (!a || a->size() != 2)
      fail(n, std::string(key) + " must be an array of 2 numbers [x, y] (m); got " +
                  (a ? "an array of " + std::to_string(a->size()) : std::string(type_name(n))));
    return {number((*a)[0], std::string(key) + "[0]", sign, "m"), number((*a)[1], std::string(key) + "[1]", sign, "m")};
  }

  const toml::node& required(const toml::table& t, std::string_view key, std::string_view context) const {
    const toml::node* n = t.get(key);
    if (!n) fail(t, "missing required key '" + std::string(key) + "' in " + std::string(context));
    return *n;
  }

  /// The tables of an array of tables (`[[key]]`).
  std::vector<const toml::table*> tables(const toml::node& n, std::string_view key) const {
    const toml::array* a = n.as_array();
    if (!a)
      fail(n, std::string(key) + " must be an array of tables ([[" + std::string(key) + "]]); got " + type_name(n));
    std::vector<const toml::table*> out;
    for (const toml::node& e : *a) {
      if (!e.is_table()) fail(e, "each entry of " + std::string(key) + " must be a table; got " + type_name(e));
      out.push_back(e.as_table());
    }
    return out;
  }

 private:
  std::string file_;
};

/// The node of `key` when present, else the table itself (for error positions).
const toml::node& node_or(const toml::table& t, std::string_view key) {
  const toml::node* n = t.get(key);
  return n ? *n : t;
}

OnGoal parse_on_goal(const std::string& s) {
  if (s == "continue") return OnGoal::Continue;
  if (s == "remove") return OnGoal::Remove;
  return OnGoal::Stop;
}

/// Per-agent fields shared by [agent_defaults], [[agents]] and [[generators]]; `*_set`
/// tells which ones the table gave explicitly.
struct AgentFieldsSet {
  bool on_goal = false;
  bool visible = false;
};

AgentFieldsSet read_agent_fields(const Reader& r, const toml::table& t, AgentDef& a) {
  AgentFieldsSet set;
  a.radius = r.number(t, "radius", a.radius, Sign::Positive, "m");
  a.v_pref = r.number(t, "v_pref", a.v_pref, Sign::Positive, "m/s");
  a.controller = r.choice(t, "controller", kControllers, a.controller);
  a.visible = r.boolean(t, "visible", a.visible);
  a.comfort_distance = r.number(t, "comfort_distance", a.comfort_distance, Sign::NonNegative, "m");
  if (const toml::node* n = t.get("on_goal")) {
    a.on_goal = parse_on_goal(r.choice(*n, "on_goal", kOnGoal));
    set.on_goal = true;
  }
  set.visible = t.contains("visible");
  if (t.contains("role")) a.role = r.choice(t, "role", kRoles, a.role);
  return set;
}

Bounds read_bounds(const Reader& r, const toml::table& t) {
  r.check_keys(t, kBoundsKeys, "[bounds]");
  Bounds b;
  b.xmin = r.number(r.required(t, "xmin", "[bounds]"), "xmin", Sign::Any, "m");
  b.ymin = r.number(r.required(t, "ymin", "[bounds]"), "ymin", Sign::Any, "m");
  b.xmax = r.number(r.required(t, "xmax", "[bounds]"), "xmax", Sign::Any, "m");
  b.ymax = r.number(r.required(t, "ymax", "[bounds]"), "ymax", Sign::Any, "m");
  if (!(b.xmax > b.xmin)) r.fail(*t.get("xmax"), "xmax must be > xmin = " + fmt(b.xmin) + "; got " + fmt(b.xmax));
  if (!(b.ymax > b.ymin)) r.fail(*t.get("ymax"), "ymax must be > ymin = " + fmt(b.ymin) + "; got " + fmt(b.ymax));
  return b;
}

/// Checks a polygon (any orientation) is strictly convex and simple; returns it CCW.
std::vector<Vec2> convex_ccw(const Reader& r, const toml::node& where, std::vector<Vec2> v,
                             std::vector<const toml::node*> nodes) {
  const std::size_t n = v.size();
  double area2 = 0;  // twice the signed area (shoelace)
  for (std::size_t i = 0; i < n; ++i) area2 += det(v[i], v[(i + 1) % n]);
  if (!(std::fabs(area2) > 1e-12)) r.fail(where, "polygon has zero area; give at least 3 non-collinear vertices");
  if (area2 < 0) std::reverse(v.begin(), v.end()), std::reverse(nodes.begin(), nodes.end());
  double turning = 0;  // sum of exterior angles: 2 pi for a simple convex polygon
  for (std::size_t i = 0; i < n; ++i) {
    const Vec2 a = v[i], b = v[(i + 1) % n], c = v[(i + 2) % n];
    if (norm(b - a) < kMinEdge)
      r.fail(*nodes[(i + 1) % n], "polygon vertices " + fmt(a) + " and " + fmt(b) + " are closer than " +
                                      fmt(kMinEdge) + " m; allowed: distinct vertices at least that far apart");
    const double cross = det(b - a, c - b);
    if (!(cross > 0))
      r.fail(*nodes[(i + 1) % n], "polygon is not strictly convex at vertex " + fmt(b) +
                                      "; allowed: convex polygons (split concave shapes into several)");
    turning += std::atan2(cross, dot(b - a, c - b));
  }
  if (turning > 3 * std::numbers::pi) r.fail(where, "polygon edges cross each other; allowed: a simple convex polygon");
  return v;
}

Obstacle read_obstacle(const Reader& r, const toml::table& t) {
  const std::string type = r.choice(r.required(t, "type", "[[obstacles]]"), "type", kObstacleTypes);
  Obstacle o;
  o.where = r.at(t);
  if (type == "segment") {
    static constexpr std::string_view keys[] = {"type", "from", "to"},
                                      other[] = {"center", "size", "angle", "vertices"};
    r.check_keys(t, Keys(keys), "a segment obstacle", other, "is not used by a segment obstacle");
    const toml::node& to_node = r.required(t, "to", "a segment obstacle");
    const Vec2 a = r.vec2(r.required(t, "from", "a segment obstacle"), "from");
    const Vec2 b = r.vec2(to_node, "to");
    if (norm(b - a) < kMinEdge)
      r.fail(to_node, "segment has length " + fmt(norm(b - a)) + " m; allowed: at least " + fmt(kMinEdge) + " m");
    o.kind = Obstacle::Kind::Segment;
    o.vertices = {a, b};
  } else if (type == "box") {
    static constexpr std::string_view keys[] = {"type", "center", "size", "angle"},
                                      other[] = {"from", "to", "vertices"};
    r.check_keys(t, Keys(keys), "a box obstacle", other, "is not used by a box obstacle");
    const Vec2 c = r.vec2(r.required(t, "center", "a box obstacle"), "center");
    const toml::node& size_node = r.required(t, "size", "a box obstacle");
    const Vec2 size = r.vec2(size_node, "size", Sign::Positive);
    if (size.x < kMinEdge || size.y < kMinEdge)
      r.fail(size_node, "box size " + fmt(size) + " is too small; allowed: sides of at least " + fmt(kMinEdge) + " m");
    const double deg = r.number(t, "angle", 0.0, Sign::Any, "degrees, counter-clockwise");
    const double th = deg * std::numbers::pi / 180.0;
    const Vec2 ux{std::cos(th), std::sin(th)}, uy{-std::sin(th), std::cos(th)};
    const Vec2 h = size * 0.5;
    o.kind = Obstacle::Kind::Box;
    o.vertices = {c - ux * h.x - uy * h.y, c + ux * h.x - uy * h.y, c + ux * h.x + uy * h.y, c - ux * h.x + uy * h.y};
  } else {
    static constexpr std::string_view keys[] = {"type", "vertices"},
                                      other[] = {"from", "to", "center", "size", "angle"};
    r.check_keys(t, Keys(keys), "a polygon obstacle", other, "is not used by a polygon obstacle");
    const toml::node& vn = r.required(t, "vertices", "a polygon obstacle");
    const toml::array* a = vn.as_array();
    if (!a || a->size() < 3 || a->size() > kMaxPolygonVertices)
      r.fail(vn, "vertices must be an array of 3 to " + std::to_string(kMaxPolygonVertices) +
                     " points [[x, y], ...] (m); got " +
                     (a ? "an array of " + std::to_string(a->size()) : std::string(type_name(vn))));
    std::vector<Vec2> v;
    std::vector<const toml::node*> nodes;
    for (const toml::node& p : *a) {
      v.push_back(r.vec2(p, "vertices[" + std::to_string(v.size()) + "]"));
      nodes.push_back(&p);
    }
    o.kind = Obstacle::Kind::Polygon;
    o.vertices = convex_ccw(r, vn, std::move(v), std::move(nodes));
  }
  return o;
}

OrcaParams read_orca(const Reader& r, const toml::table& t) {
  r.check_keys(t, kOrcaKeys, "[orca]");
  OrcaParams p;
  p.neighbor_dist = r.number(t, "neighbor_dist", p.neighbor_dist, Sign::Positive, "m");
  p.max_neighbors = r.integer(t, "max_neighbors", p.max_neighbors, 1, 1000);
  p.time_horizon = r.number(t, "time_horizon", p.time_horizon, Sign::Positive, "s");
  p.time_horizon_obst = r.number(t, "time_horizon_obst", p.time_horizon_obst, Sign::Positive, "s");
  p.radius_margin = r.number(t, "radius_margin", p.radius_margin, Sign::NonNegative, "m");
  p.stopped_as_obstacle = r.boolean(t, "stopped_as_obstacle", p.stopped_as_obstacle);
  p.float_arithmetic = r.choice(t, "arithmetic", kArithmetic, "double") == "float";
  return p;
}

SocialForceParams read_social_force(const Reader& r, const toml::table& t) {
  r.check_keys(t, kSocialForceKeys, "[social_force]");
  SocialForceParams p;
  p.relaxation_time = r.number(t, "relaxation_time", p.relaxation_time, Sign::Positive, "s");
  p.agent_strength = r.number(t, "agent_strength", p.agent_strength, Sign::NonNegative, "m^2/s^2");
  p.agent_range = r.number(t, "agent_range", p.agent_range, Sign::Positive, "m");
  p.wall_strength = r.number(t, "wall_strength", p.wall_strength, Sign::NonNegative, "m^2/s^2");
  p.wall_range = r.number(t, "wall_range", p.wall_range, Sign::Positive, "m");
  p.fov_degrees = r.number(t, "fov_degrees", p.fov_degrees, Sign::Positive, "degrees");
  if (p.fov_degrees > 360) r.fail(*t.get("fov_degrees"), "fov_degrees must be at most 360; got " + fmt(p.fov_degrees));
  p.fov_weight = r.number(t, "fov_weight", p.fov_weight, Sign::NonNegative, "1");
  if (p.fov_weight > 1) r.fail(*t.get("fov_weight"), "fov_weight must be in [0, 1]; got " + fmt(p.fov_weight));
  p.max_speed_factor = r.number(t, "max_speed_factor", p.max_speed_factor, Sign::Positive, "1");
  if (p.max_speed_factor < 1)
    r.fail(*t.get("max_speed_factor"), "max_speed_factor must be >= 1; got " + fmt(p.max_speed_factor));
  return p;
}

AgentDef read_agent(const Reader& r, const toml::table& t, const AgentDef& defaults) {
  r.check_keys(t, kAgentKeys, "[[agents]]");
  AgentDef a = defaults;
  a.start = r.vec2(r.required(t, "start", "[[agents]]"), "start");
  a.goal = r.vec2(r.required(t, "goal", "[[agents]]"), "goal");
  read_agent_fields(r, t, a);
  a.group = r.integer(t, "group", -1, -1, 1000000);
  return a;
}

GeneratorDef read_generator(const Reader& r, const toml::table& t, const AgentDef& defaults,
                            const AgentFieldsSet& defaults_set) {
  const toml::node& kind_node = r.required(t, "kind", "[[generators]]");
  GeneratorDef g;
  g.kind = r.choice(kind_node, "kind", kGeneratorKinds);
  g.where = r.at(t);
  std::vector<std::string_view> allowed(std::begin(kGeneratorCommonKeys), std::end(kGeneratorCommonKeys));
  const auto specific = kind_keys(g.kind);
  allowed.insert(allowed.end(), specific.begin(), specific.end());
  std::vector<std::string_view> other;  // keys of the other kinds, for a precise message
  for (std::string_view k : kGeneratorKinds)
    for (std::string_view key : kind_keys(k))
      if (std::find(allowed.begin(), allowed.end(), key) == allowed.end()) other.push_back(key);
  const std::string context = "a " + g.kind + " generator";
  for (auto&& [k, v] : t) {
    const std::string_view name = k.str();
    if (std::find(allowed.begin(), allowed.end(), name) != allowed.end()) continue;
    std::string msg;
    if (std::find(other.begin(), other.end(), name) != other.end())
      msg = "key '" + std::string(name) + "' is not a parameter of " + g.kind + "; ";
    else
      msg = "unknown key '" + std::string(name) + "' in " + context + "; did you mean '" +
            std::string(closest(name, allowed)) + "'? ";
    throw InputError(r.at(k.source()), msg + "allowed keys: " + join(allowed));
  }

  g.agent = defaults;
  // Kind defaults sit between the built-in defaults and [agent_defaults]: CrowdNav's
  // humans keep walking to their goal after reaching it.
  if (g.kind == "crowdnav_circle_crossing" && !defaults_set.on_goal) g.agent.on_goal = OnGoal::Continue;
  read_agent_fields(r, t, g.agent);
  g.agent.group = -1;

  g.num_agents = r.integer(t, "num_agents", g.num_agents, 1, kMaxAgents);
  g.spawn_margin = r.number(t, "spawn_margin", g.spawn_margin, Sign::NonNegative, "m");
  g.circle_radius = r.number(t, "circle_radius", g.circle_radius, Sign::Positive, "m");
  g.square_width = r.number(t, "square_width", g.square_width, Sign::Positive, "m");
  g.include_robot = r.boolean(t, "include_robot", g.include_robot);
  g.robot_visible = r.boolean(t, "robot_visible", g.robot_visible);
  g.robot_radius = r.number(t, "robot_radius", g.robot_radius, Sign::Positive, "m");
  g.robot_v_pref = r.number(t, "robot_v_pref", g.robot_v_pref, Sign::Positive, "m/s");
  g.robot_controller = r.choice(t, "robot_controller", kControllers, g.robot_controller);

  if (g.kind == "group_crossing") {
    g.group_size_min = r.integer(t, "group_size_min", g.group_size_min, 1, 16);
    g.group_size_max = r.integer(t, "group_size_max", g.group_size_max, 1, 16);
    if (g.group_size_max < g.group_size_min)
      r.fail(node_or(t, t.contains("group_size_max") ? "group_size_max" : "group_size_min"),
             "group_size_max (" + std::to_string(g.group_size_max) + ") must be >= group_size_min (" +
                 std::to_string(g.group_size_min) + ")");
    g.group_spacing = r.number(t, "group_spacing", g.group_spacing, Sign::Positive, "m");
    if (!(g.group_spacing >= 2 * g.agent.radius) && g.group_size_max > 1)
      r.fail(node_or(t, "group_spacing"),
             "group_spacing " + fmt(g.group_spacing) + " m would make members of radius " + fmt(g.agent.radius) +
                 " m overlap; allowed: at least 2 * radius = " + fmt(2 * g.agent.radius) + " m");
    g.num_groups = r.integer(t, "num_groups", 0, 0, kMaxAgents);
    if (g.num_groups > 0 && t.contains("num_agents"))
      r.fail(*t.get("num_agents"), "give either num_agents (people, split into groups) or num_groups, not both");
    if (g.num_groups == 0) {
      const int n = g.num_agents;
      const int k_min = (n + g.group_size_max - 1) / g.group_size_max, k_max = n / g.group_size_min;
      if (k_min > k_max)
        r.fail(node_or(t, "num_agents"),
               std::to_string(n) + " people cannot be split into groups of " + std::to_string(g.group_size_min) +
                   " to " + std::to_string(g.group_size_max) + "; change num_agents or the group sizes");
    }
  }
  if (g.kind == "region_flow") {
    const char* ctx = "a region_flow generator";
    g.region_min = r.vec2(r.required(t, "region_min", ctx), "region_min");
    g.region_max = r.vec2(r.required(t, "region_max", ctx), "region_max");
    g.goal_min = r.vec2(r.required(t, "goal_min", ctx), "goal_min");
    g.goal_max = r.vec2(r.required(t, "goal_max", ctx), "goal_max");
    if (!(g.region_max.x > g.region_min.x && g.region_max.y > g.region_min.y))
      r.fail(*t.get("region_max"),
             "region_max " + fmt(g.region_max) + " must exceed region_min " + fmt(g.region_min) + " in both x and y");
    if (!(g.goal_max.x > g.goal_min.x && g.goal_max.y > g.goal_min.y))
      r.fail(*t.get("goal_max"),
             "goal_max " + fmt(g.goal_max) + " must exceed goal_min " + fmt(g.goal_min) + " in both x and y");
  }
  return g;
}

/// Explicit agents must fit: inside the bounds, clear of obstacles, not overlapping.
void check_explicit_agents(const Reader& r, const Scene& s, const std::vector<const toml::table*>& tables) {
  for (std::size_t i = 0; i < s.agents.size(); ++i) {
    const AgentDef& a = s.agents[i];
    const toml::table& t = *tables[i];
    for (const char* which : {"start", "goal"}) {
      const Vec2 p = which[0] == 's' ? a.start : a.goal;
      const toml::node& n = *t.get(which);
      if (s.bounds && !disc_in_bounds(*s.bounds, p, a.radius)) {
        const Bounds& b = *s.bounds;
        r.fail(n, std::string(which) + " " + fmt(p) + " of agent " + std::to_string(i) + " (radius " + fmt(a.radius) +
                      " m) is outside the bounds; allowed: discs inside x in [" + fmt(b.xmin) + ", " + fmt(b.xmax) +
                      "], y in [" + fmt(b.ymin) + ", " + fmt(b.ymax) + "]");
      }
      for (const Obstacle& o : s.obstacles) {
        const double d = obstacle_signed_distance(o, p);
        if (d < a.radius)
          r.fail(n, std::string(which) + " " + fmt(p) + " of agent " + std::to_string(i) + " (radius " + fmt(a.radius) +
                        " m) overlaps the obstacle defined at " + o.where.str() + " (" +
                        (d < 0 ? "centre " + fmt(-d) + " m deep inside" : "surface " + fmt(d) + " m away") +
                        "); allowed: discs clear of every obstacle");
      }
    }
    for (std::size_t j = 0; j < i; ++j) {
      const AgentDef& b = s.agents[j];
      const double d = norm(a.start - b.start);
      if (d < a.radius + b.radius)
        r.fail(*t.get("start"), "start " + fmt(a.start) + " of agent " + std::to_string(i) +
                                    " overlaps the start of agent " + std::to_string(j) + " defined at " +
                                    r.at(*tables[j]).str() + " (centres " + fmt(d) + " m apart < " +
                                    fmt(a.radius + b.radius) + " m = sum of radii)");
    }
  }
}

/// episode_end = "crowdnav_robot" needs exactly one robot in every episode: an explicit
/// agent with role "robot" or a crowdnav_circle_crossing generator that includes its robot.
void check_one_robot(const Reader& r, const Scene& s, const toml::node& key) {
  int robots = 0;
  for (const AgentDef& a : s.agents) robots += a.role == "robot";
  for (const GeneratorDef& g : s.generators) {
    robots += g.kind == "crowdnav_circle_crossing" && g.include_robot;
    if (g.agent.role == "robot") robots += g.num_agents;  // agent_defaults role = "robot"
  }
  if (robots != 1)
    r.fail(key, "episode_end = \"crowdnav_robot\" needs exactly one robot (an agent with role = \"robot\" or a "
                "crowdnav_circle_crossing generator with include_robot = true); the scene has " +
                    std::to_string(robots));
}

Scene parse_table(const Reader& r, const toml::table& root, const std::string& path) {
  r.check_keys(root, kTopKeys, "the top level");
  Scene s;
  s.path = path;
  s.name = std::filesystem::path(path).stem().string();
  if (const toml::node* n = root.get("name")) {
    s.name = r.string(*n, "name");
    if (s.name.empty()) r.fail(*n, "name must not be empty");
  }
  s.time_step = r.number(root, "time_step", s.time_step, Sign::Positive, "s");
  s.time_limit = r.number(root, "time_limit", s.time_limit, Sign::Positive, "s");
  if (s.time_limit < s.time_step)
    r.fail(*root.get(root.contains("time_limit") ? "time_limit" : "time_step"),
           "time_limit (" + fmt(s.time_limit) + " s) must be at least time_step (" + fmt(s.time_step) + " s)");
  s.substeps = r.integer(root, "substeps", s.substeps, 1, 1000);
  const double steps = std::ceil(s.time_limit / s.time_step);
  if (steps > kMaxEpisodeSteps || steps * s.substeps > kMaxPhysicsSteps) {
    const char* key = root.contains("time_limit")  ? "time_limit"
                      : root.contains("time_step") ? "time_step"
                                                   : "substeps";
    const auto count = [](double n) { return n < 1e15 ? std::to_string(static_cast<long long>(n)) : fmt(n); };
    r.fail(*root.get(key), "time_limit / time_step = " + count(steps) + " control steps of " +
                               std::to_string(s.substeps) + " substeps is too long an episode; allowed: at most " +
                               count(kMaxEpisodeSteps) + " control steps and " + count(kMaxPhysicsSteps) +
                               " Box2D steps (control steps * substeps)");
  }
  s.comfort_distance = r.number(root, "comfort_distance", s.comfort_distance, Sign::NonNegative, "m");
  s.physics = r.choice(root, "physics", kPhysics, "box2d") == "kinematic" ? Physics::Kinematic : Physics::Box2D;
  s.episode_end = r.choice(root, "episode_end", kEpisodeEnds, "all_agents") == "crowdnav_robot"
                      ? EpisodeEnd::CrowdNavRobot
                      : EpisodeEnd::AllAgents;
  if (const toml::node* n = root.get("bounds")) s.bounds = read_bounds(r, r.table(*n, "bounds"));
  if (const toml::node* n = root.get("obstacles"))
    for (const toml::table* t : r.tables(*n, "obstacles")) s.obstacles.push_back(read_obstacle(r, *t));
  if (const toml::node* n = root.get("orca")) s.orca = read_orca(r, r.table(*n, "orca"));
  if (const toml::node* n = root.get("social_force"))
    s.social_force = read_social_force(r, r.table(*n, "social_force"));

  AgentDef defaults;
  defaults.comfort_distance = s.comfort_distance;
  AgentFieldsSet defaults_set;
  if (const toml::node* n = root.get("agent_defaults")) {
    const toml::table& t = r.table(*n, "agent_defaults");
    r.check_keys(t, kAgentDefaultKeys, "[agent_defaults]");
    defaults_set = read_agent_fields(r, t, defaults);
  }
  std::vector<const toml::table*> agent_tables;
  if (const toml::node* n = root.get("agents")) agent_tables = r.tables(*n, "agents");
  for (const toml::table* t : agent_tables) {
    s.agents.push_back(read_agent(r, *t, defaults));
    s.agents.back().id = static_cast<int>(s.agents.size()) - 1;
  }
  check_explicit_agents(r, s, agent_tables);
  long long agents = static_cast<long long>(s.agents.size());
  if (agents > kMaxAgents)
    r.fail(*agent_tables[kMaxAgents], "more than " + std::to_string(kMaxAgents) + " agents; allowed: at most " +
                                          std::to_string(kMaxAgents) + " per scene");
  if (const toml::node* n = root.get("generators"))
    for (const toml::table* t : r.tables(*n, "generators")) {
      s.generators.push_back(read_generator(r, *t, defaults, defaults_set));
      const GeneratorDef& g = s.generators.back();
      agents += g.num_groups > 0 ? static_cast<long long>(g.num_groups) * g.group_size_max : g.num_agents;
      if (agents > kMaxAgents)
        r.fail(node_or(*t, g.num_groups > 0 ? "num_groups" : "num_agents"),
               "the scene would have up to " + std::to_string(agents) + " agents; allowed: at most " +
                   std::to_string(kMaxAgents) + " per scene (explicit agents and every generator's)");
    }
  if (s.agents.empty() && s.generators.empty())
    throw InputError({path, 1, 1}, "the scene has no agents; add [[agents]] or [[generators]] tables");
  if (s.episode_end == EpisodeEnd::CrowdNavRobot) check_one_robot(r, s, *root.get("episode_end"));
  return s;
}

}  // namespace

Scene parse_scene(std::string_view text, const std::string& path) {
  const Reader r(path);
  toml::table root;
  try {
    root = toml::parse(text, path);
  } catch (const toml::parse_error& e) {
    throw InputError(r.at(e.source()), "invalid TOML: " + std::string(e.description()));
  }
  return parse_table(r, root, path);
}

Scene load_scene(const std::string& path) { return parse_scene(read_file(path), path); }

const char* to_string(Physics p) { return p == Physics::Kinematic ? "kinematic" : "box2d"; }

const char* to_string(EpisodeEnd e) { return e == EpisodeEnd::CrowdNavRobot ? "crowdnav_robot" : "all_agents"; }

const char* to_string(OnGoal g) {
  switch (g) {
    case OnGoal::Stop: return "stop";
    case OnGoal::Continue: return "continue";
    case OnGoal::Remove: return "remove";
  }
  return "stop";
}

}  // namespace cg
