// The World. box2d physics, on Box2D 2.4: agents are circle bodies driven by velocity,
// obstacles static bodies; contacts are resolved by Box2D's solver (with continuous
// collision between agents), so nothing passes through anything else. kinematic physics:
// CrowdNav's x += v * dt in double, no bodies. CrowdNav's end rule for its robot is here
// too (crowdnav_robot_end), since it reads the state before the move.
// Under box2d every shape is the true one (agent radius; obstacle polygons and edges without
// Box2D's 0.01 m polygon skin), and after every substep the overlapping pairs are recorded as
// contacts with their exact depth.
#include "sim/world.h"

#include <box2d/box2d.h>

#include <algorithm>
#include <cassert>
#include <cmath>
#include <optional>
#include <stdexcept>
#include <string>
#include <tuple>

#include "sim/scene_geometry.h"

namespace cg {
namespace {

/// Areal density (kg/m^2) giving an 80 kg person at CrowdNav's radius 0.3 m.
constexpr float kAgentDensity = 80.0f / (3.14159265f * 0.3f * 0.3f);
/// Box2D solver iterations per substep: twice Box2D's recommended 8 velocity / 3 position,
/// so velocity commands pushing through a stack of agents converge (tests: the crush); they
/// cost nothing measurable when agents do not touch (each isolated body is its own island).
constexpr int kVelocityIterations = 16;
constexpr int kPositionIterations = 6;
/// Kinematic physics: actions up to this much longer than 1 pass unclipped. RVO2's float
/// linear programs return speeds up to 0.53% above max_speed (CrowdNav's 500 test cases),
/// and CrowdNav applies them as they are.
constexpr double kKinematicSpeedSlack = 0.05;
/// s: CrowdNav's robot times out at the step that starts at time_limit - 1 s or later
/// (CrowdSim.step: `global_time >= time_limit - 1`).
constexpr double kCrowdNavTimeoutMargin = 1.0;

b2Vec2 to_b2(Vec2 v) { return b2Vec2(static_cast<float>(v.x), static_cast<float>(v.y)); }
Vec2 from_b2(b2Vec2 v) { return Vec2(v.x, v.y); }

void check_finite(double v, const char* what, int agent) {
  if (!std::isfinite(v))
    throw std::invalid_argument("World: agent " + std::to_string(agent) + " has a non-finite " + what);
}

void validate_agent(const AgentDef& a, int index) {
  if (a.id != index)
    throw std::invalid_argument("World: agent at index " + std::to_string(index) + " has id " + std::to_string(a.id) +
                                "; ids must be 0..n-1 in order");
  check_finite(a.start.x, "start", index);
  check_finite(a.start.y, "start", index);
  check_finite(a.goal.x, "goal", index);
  check_finite(a.goal.y, "goal", index);
  check_finite(a.radius, "radius", index);
  check_finite(a.v_pref, "v_pref", index);
  if (!(a.radius > 0.0)) throw std::invalid_argument("World: agent " + std::to_string(index) + " radius must be > 0");
  if (a.v_pref < 0.0) throw std::invalid_argument("World: agent " + std::to_string(index) + " v_pref must be >= 0");
  if (a.enter_step < 0) throw std::invalid_argument("World: agent " + std::to_string(index) + " enter_step must be >= 0");
  if (a.exit_step != -1 && a.exit_step < a.enter_step)
    throw std::invalid_argument("World: agent " + std::to_string(index) + " exit_step must be -1 or >= enter_step");
}

/// Twice the signed area of a polygon (m^2), positive when counter-clockwise.
double twice_area(const std::vector<Vec2>& v) {
  double a = 0.0;
  for (std::size_t i = 0; i < v.size(); ++i) a += det(v[i], v[(i + 1) % v.size()]);
  return a;
}

/// Adds one static fixture per convex piece of `ob` to `body`; each fixture's user data is
/// the obstacle's index `k`.
void add_obstacle(b2Body* body, const Obstacle& ob, int k) {
  const auto& v = ob.vertices;
  for (const Vec2& p : v)
    if (!is_finite(p)) throw InputError(ob.where, "obstacle vertex is not finite; coordinates must be finite numbers");
  b2FixtureDef fd;
  fd.friction = 0.0f;
  fd.restitution = 0.0f;
  fd.userData.pointer = static_cast<uintptr_t>(k);
  if (ob.kind == Obstacle::Kind::Segment) {
    if (v.size() != 2) throw InputError(ob.where, "a segment needs exactly 2 end points");
    if (norm(v[1] - v[0]) < b2_linearSlop)
      throw InputError(ob.where, "segment end points coincide; they must be at least 0.005 m apart");
    b2EdgeShape edge;
    edge.SetTwoSided(to_b2(v[0]), to_b2(v[1]));
    edge.m_radius = 0.0f;  // the true segment: contact means a true overlap
    fd.shape = &edge;
    body->CreateFixture(&fd);
    return;
  }
  if (v.size() < 3) throw InputError(ob.where, "a polygon needs at least 3 vertices");
  if (std::abs(twice_area(v)) < 2.0 * b2_linearSlop * b2_linearSlop)
    throw InputError(ob.where, "polygon has (almost) no area; vertices must span a convex region");
  // Box2D polygons hold at most b2_maxPolygonVertices (8): split a larger convex polygon
  // into a fan of pieces sharing vertex 0.
  const std::size_t max_v = b2_maxPolygonVertices;
  for (std::size_t first = 1; first + 1 < v.size(); first += max_v - 2) {
    const std::size_t last = std::min(v.size() - 1, first + max_v - 2);
    b2Vec2 pts[b2_maxPolygonVertices];
    int n = 0;
    pts[n++] = to_b2(v[0]);
    for (std::size_t i = first; i <= last; ++i) pts[n++] = to_b2(v[i]);
    b2PolygonShape poly;
    poly.Set(pts, n);
    poly.m_radius = 0.0f;  // the true polygon, without Box2D's 0.01 m skin
    fd.shape = &poly;
    body->CreateFixture(&fd);
  }
}

/// Orders contacts by (step, a, b), agents before obstacles, then by time.
auto contact_key(const Contact& c) { return std::make_tuple(c.step, c.a, c.b < 0, c.b < 0 ? -c.b : c.b, c.t); }

/// Collects the fixtures whose (fat) AABB overlaps a query box.
struct FixtureQuery : b2QueryCallback {
  std::vector<b2Fixture*> found;
  bool ReportFixture(b2Fixture* f) override {
    found.push_back(f);
    return true;
  }
};
/// CrowdSim.step's end test for robot `r`, before the move: `command` (m/s) is what every
/// agent will move at during this step, `states` their state now, `time` (s) now.
CrowdNavEnd crowdnav_robot_end(const std::vector<AgentDef>& agents, const std::vector<AgentState>& states,
                               const std::vector<Vec2>& command, int r, double time, double time_limit, double dt) {
  if (time >= time_limit - kCrowdNavTimeoutMargin) return CrowdNavEnd::Timeout;
  const AgentState& robot = states[r];
  const Vec2 v = command[r];
  for (int i = 0; i < static_cast<int>(agents.size()); ++i) {
    if (i == r || !states[i].active) continue;
    // The other agent's motion relative to the robot over the step, from its current
    // (previous step's) velocity: closest distance of that segment to the robot's centre.
    const double px = states[i].position.x - robot.position.x, py = states[i].position.y - robot.position.y;
    const double vx = states[i].velocity.x - v.x, vy = states[i].velocity.y - v.y;
    const double ex = px + vx * dt, ey = py + vy * dt;
    if (point_to_segment_dist(px, py, ex, ey, 0.0, 0.0) - agents[i].radius - agents[r].radius < 0.0)
      return CrowdNavEnd::Collision;
  }
  const double ex = robot.position.x + v.x * dt - agents[r].goal.x;
  const double ey = robot.position.y + v.y * dt - agents[r].goal.y;
  if (std::sqrt(ex * ex + ey * ey) < agents[r].radius) return CrowdNavEnd::ReachGoal;
  return CrowdNavEnd::None;
}

}  // namespace

struct World::Impl {
  const Scene* scene = nullptr;
  std::vector<AgentDef> agents;
  std::vector<AgentState> states;
  std::unique_ptr<b2World> world;
  std::vector<b2Body*> bodies;      ///< per agent; nullptr once removed.
  std::vector<Vec2> replay_target;  ///< m, per agent (replay agents only).
  std::vector<char> has_replay_target;
  std::vector<char> is_replay;
  std::vector<int> replay_agents;      ///< the agents with is_replay set, ascending.
  std::vector<double> radius;          ///< m, per agent (AgentDef::radius, packed for the contact loops).
  std::vector<b2Vec2> command;         ///< m/s, per agent, for the current step (Box2D's float).
  std::vector<Vec2> velocity;          ///< m/s, per agent, for the current step, in double (kinematic, robot end).
  b2Body* walls = nullptr;             ///< the static body of all obstacles (or nullptr).
  std::vector<Contact> contacts;       ///< every step's, see World::contacts().
  std::vector<Contact> step_overlaps;  ///< this step's, one per pair and substep.
  /// Overlaps of a stopped agent with a wall or another stopped agent: Box2D builds no
  /// contact between such bodies, and neither moves again, so each lasts to the end.
  std::vector<Contact> resting;
  int step_index = 0;
  double time = 0.0;
  int robot = -1;  ///< the agent with role "robot", -1 if none.
  CrowdNavEnd end = CrowdNavEnd::None;

  void build_box2d();
  /// The dynamic (kinematic for a replay agent) circle body of agent i at its start.
  void create_body(int i);
  /// Agent i enters the world at its start (AgentDef::enter_step has come).
  void enter(int i);
  /// Agent i leaves the world after this step's row (its body goes; present stays true).
  void leave(int i);
  /// After the move: agents whose enter_step or exit_step is the step just taken.
  void update_lifetimes();
  /// The second half of World::step under kinematic physics.
  void step_kinematic(double dt);

  /// The agent id of an agent's fixture, obstacle_code(k) of obstacle k's (both kept in the
  /// fixture's user data: the contact loops read no body but for its position).
  int code_of(b2Fixture* f) const {
    const int k = static_cast<int>(f->GetUserData().pointer);
    return f->GetBody() == walls ? obstacle_code(k) : k;
  }
  /// Surface distance (m) of agent i to agent or obstacle `code`, in double from Box2D's
  /// positions: negative = overlap. Agent pairs as the audit computes them (sim/audit.h).
  double surface_distance(int i, int code) const {
    const Vec2 p = from_b2(bodies[i]->GetPosition());
    if (code < 0) return obstacle_signed_distance(scene->obstacles[-1 - code], p) - radius[i];
    return norm(from_b2(bodies[code]->GetPosition()) - p) - (radius[i] + radius[code]);
  }
  /// The overlap of fixtures f and g (if any) as a contact at time t (s) of the next step.
  std::optional<Contact> overlap(b2Fixture* f, b2Fixture* g, double t) const {
    int a = code_of(f), b = code_of(g);
    if (a < 0) std::swap(a, b);
    if (a < 0 || a == b) return std::nullopt;  // two wall pieces, or the agent itself
    if (b >= 0 && b < a) std::swap(a, b);
    const double d = surface_distance(a, b);
    if (!(d < 0.0)) return std::nullopt;
    return Contact{step_index + 1, t, a, b, -d};
  }
  /// Fixtures overlapping agent i's disc (a box query of Box2D's broad phase).
  std::vector<b2Fixture*> query_near(int i) const {
    FixtureQuery q;
    const b2Vec2 c = bodies[i]->GetPosition();
    const float r = static_cast<float>(agents[i].radius);
    b2AABB box;
    box.lowerBound = c - b2Vec2(r, r);
    box.upperBound = c + b2Vec2(r, r);
    world->QueryAABB(&q, box);
    return q.found;
  }
  bool is_dynamic(b2Fixture* f) const { return f->GetBody()->GetType() == b2_dynamicBody; }
  /// After each substep (ending at time t, s): every overlapping pair, from Box2D's contact
  /// list (pairs with a dynamic body) and, for a replay agent, an AABB query against the
  /// bodies Box2D does not collide it with (kinematic agents, walls); plus the resting ones.
  void find_overlaps(double t) {
    for (b2Contact* c = world->GetContactList(); c != nullptr; c = c->GetNext())
      if (auto o = overlap(c->GetFixtureA(), c->GetFixtureB(), t)) step_overlaps.push_back(*o);
    for (int i : replay_agents) {
      if (bodies[i] == nullptr) continue;
      b2Fixture* self = bodies[i]->GetFixtureList();
      for (b2Fixture* g : query_near(i))
        if (!is_dynamic(g))
          if (auto o = overlap(self, g, t)) step_overlaps.push_back(*o);
    }
    for (Contact c : resting) {
      c.step = step_index + 1;
      c.t = t;
      step_overlaps.push_back(c);
    }
  }
  /// Agent i has just stopped (turned kinematic, never to move again): its overlaps with
  /// walls and other stopped agents become resting contacts.
  void add_resting(int i) {
    b2Fixture* self = bodies[i]->GetFixtureList();
    for (b2Fixture* g : query_near(i)) {
      const int code = code_of(g);
      if (is_dynamic(g) || (code >= 0 && is_replay[code])) continue;  // found every substep
      if (auto o = overlap(self, g, 0.0)) resting.push_back(*o);
    }
  }
  /// Merges this step's overlaps into one contact per pair (first time, deepest depth).
  void close_step() {
    std::sort(step_overlaps.begin(), step_overlaps.end(),
              [](const Contact& x, const Contact& y) { return contact_key(x) < contact_key(y); });
    for (const Contact& c : step_overlaps) {
      Contact* last = contacts.empty() ? nullptr : &contacts.back();
      if (last != nullptr && last->step == c.step && last->a == c.a && last->b == c.b) {
        last->depth = std::max(last->depth, c.depth);
      } else {
        contacts.push_back(c);
      }
    }
    step_overlaps.clear();
  }

  bool agent_done(int i) const {
    const AgentState& s = states[i];
    if (!s.active) return step_index >= agents[i].enter_step;  // left, or (false) not yet entered
    return s.reached && agents[i].on_goal != OnGoal::Continue;
  }
};

World::World(const Scene& scene, std::vector<AgentDef> agents) : impl_(std::make_unique<Impl>()) {
  if (!(scene.time_step > 0.0) || !std::isfinite(scene.time_step))
    throw std::invalid_argument("World: scene.time_step must be a positive finite number of seconds");
  if (scene.substeps < 1) throw std::invalid_argument("World: scene.substeps must be >= 1");
  Impl& m = *impl_;
  m.scene = &scene;
  m.agents = std::move(agents);
  const int n = static_cast<int>(m.agents.size());
  for (int i = 0; i < n; ++i) validate_agent(m.agents[i], i);
  int robots = 0;
  for (int i = 0; i < n; ++i)
    if (m.agents[i].role == "robot") {
      if (m.robot < 0) m.robot = i;
      ++robots;
    }
  if (scene.episode_end == EpisodeEnd::CrowdNavRobot && robots != 1)
    throw InputError({scene.path}, "episode_end = \"crowdnav_robot\" needs exactly one agent with role \"robot\"; "
                                   "this episode has " +
                                       std::to_string(robots));

  m.bodies.resize(n, nullptr);
  m.states.resize(n);
  m.replay_target.resize(n);
  m.has_replay_target.assign(n, 0);
  m.is_replay.assign(n, 0);
  m.command.assign(n, b2Vec2(0.0f, 0.0f));
  m.velocity.assign(n, Vec2{});
  for (int i = 0; i < n; ++i) {
    m.is_replay[i] = m.agents[i].controller == "replay";
    if (m.is_replay[i]) m.replay_agents.push_back(i);
    m.radius.push_back(m.agents[i].radius);
  }
  if (scene.physics == Physics::Box2D) m.build_box2d();
  for (int i = 0; i < n; ++i) {
    const AgentDef& a = m.agents[i];
    AgentState& s = m.states[i];
    s.position = m.bodies[i] != nullptr ? from_b2(m.bodies[i]->GetPosition()) : a.start;
    s.velocity = Vec2{};
    s.active = s.present = a.enter_step == 0;
    if (!s.active) continue;  // enters later (Impl::update_lifetimes)
    if (norm(s.position - a.goal) < a.radius) {
      s.reached = true;
      s.reach_time = 0.0;
      if (a.on_goal == OnGoal::Stop && m.bodies[i] != nullptr && !m.is_replay[i])
        m.bodies[i]->SetType(b2_kinematicBody);
    }
  }
  // Agents that start stopped at their goal rest against whatever they already overlap.
  for (int i = 0; i < n; ++i)
    if (m.bodies[i] != nullptr && m.bodies[i]->GetType() == b2_kinematicBody && !m.is_replay[i]) m.add_resting(i);
  for (int i = 0; i < n; ++i)
    if (m.states[i].active && m.agents[i].exit_step == 0) m.leave(i);
}

void World::Impl::build_box2d() {
  Impl& m = *this;
  const Scene& scene = *m.scene;
  m.world = std::make_unique<b2World>(b2Vec2(0.0f, 0.0f));
  // Controllers command velocities every substep; sleeping would freeze slow agents.
  m.world->SetAllowSleeping(false);
  m.world->SetContinuousPhysics(true);
  // Nothing applies a force or torque (agents are driven by velocity), so every body's force
  // stays zero and Box2D's walk over all bodies after each Step to zero it again
  // (b2World::ClearForces) only costs a cache miss per body in a large crowd.
  m.world->SetAutoClearForces(false);

  if (!scene.obstacles.empty()) {
    b2BodyDef bd;
    bd.type = b2_staticBody;
    m.walls = m.world->CreateBody(&bd);
    for (int k = 0; k < static_cast<int>(scene.obstacles.size()); ++k) add_obstacle(m.walls, scene.obstacles[k], k);
  }
  for (int i = 0; i < static_cast<int>(m.agents.size()); ++i)
    if (m.agents[i].enter_step == 0) m.create_body(i);
}

void World::Impl::create_body(int i) {
  const AgentDef& a = agents[i];
  const bool replay = is_replay[i];
  b2BodyDef bd;
  bd.type = replay ? b2_kinematicBody : b2_dynamicBody;
  bd.position = to_b2(a.start);
  bd.fixedRotation = true;
  bd.allowSleep = false;
  // Continuous collision between moving agents (Box2D only sweeps dynamic-vs-static
  // otherwise): head-on approaches at 2 v_pref cannot tunnel or sink in within a substep.
  bd.bullet = !replay;
  bd.userData.pointer = static_cast<uintptr_t>(i);
  b2Body* body = world->CreateBody(&bd);
  b2CircleShape circle;
  circle.m_radius = static_cast<float>(a.radius);
  b2FixtureDef fd;
  fd.shape = &circle;
  fd.density = kAgentDensity;
  fd.friction = 0.0f;  // people slide past each other and along walls
  fd.userData.pointer = static_cast<uintptr_t>(i);
  fd.restitution = 0.0f;
  body->CreateFixture(&fd);
  bodies[i] = body;
}

World::~World() = default;
World::World(World&&) noexcept = default;
World& World::operator=(World&&) noexcept = default;

const Scene& World::scene() const { return *impl_->scene; }
const std::vector<AgentDef>& World::agents() const { return impl_->agents; }
const std::vector<AgentState>& World::states() const { return impl_->states; }
int World::num_agents() const { return static_cast<int>(impl_->agents.size()); }
double World::time() const { return impl_->time; }
int World::step_index() const { return impl_->step_index; }
const std::vector<Contact>& World::contacts() const { return impl_->contacts; }

void World::set_replay_target(int agent, Vec2 position) {
  Impl& m = *impl_;
  if (agent < 0 || agent >= num_agents())
    throw std::out_of_range("World::set_replay_target: no agent " + std::to_string(agent));
  if (!m.is_replay[agent])
    throw std::invalid_argument("World::set_replay_target: agent " + std::to_string(agent) + " is not a replay agent");
  if (!is_finite(position)) throw std::invalid_argument("World::set_replay_target: non-finite position");
  m.replay_target[agent] = position;
  m.has_replay_target[agent] = 1;
}

void World::step(std::span<const Vec2> actions) {
  Impl& m = *impl_;
  const int n = num_agents();
  if (static_cast<int>(actions.size()) != n)
    throw std::invalid_argument("World::step: " + std::to_string(actions.size()) + " actions for " + std::to_string(n) +
                                " agents");
  const Scene& sc = *m.scene;
  const double dt = sc.time_step;
  const float sub_dt = static_cast<float>(dt / sc.substeps);
  const bool kinematic = sc.physics == Physics::Kinematic;

  // Agents that left at the end of the previous step had their last row there.
  for (AgentState& s : m.states)
    if (!s.active) s.present = false;
  // First half: turn actions into commanded velocities (m/s) held for the whole step.
  for (int i = 0; i < n; ++i) {
    if (!m.states[i].active) continue;
    const AgentDef& a = m.agents[i];
    if (m.is_replay[i]) continue;  // commanded per substep below
    Vec2 v{};
    const bool stopped = m.states[i].reached && a.on_goal == OnGoal::Stop;
    if (!stopped && is_finite(actions[i]))
      v = clip_length(actions[i], kinematic ? 1.0 + kKinematicSpeedSlack : 1.0) * a.v_pref;
    m.velocity[i] = v;
    m.command[i] = to_b2(v);
  }
  if (sc.episode_end == EpisodeEnd::CrowdNavRobot && m.end == CrowdNavEnd::None)
    m.end = crowdnav_robot_end(m.agents, m.states, m.velocity, m.robot, m.time, sc.time_limit, dt);
  if (kinematic) {
    m.step_kinematic(dt);
    return;
  }

  // Second half: Box2D integrates over the substeps; velocities are re-imposed before
  // every substep because contact impulses change them.
  for (int k = 0; k < sc.substeps; ++k) {
    const float remaining = static_cast<float>(dt - k * static_cast<double>(sub_dt));
    for (int i = 0; i < n; ++i) {
      b2Body* body = m.bodies[i];
      if (body == nullptr) continue;
      if (m.is_replay[i]) {
        // Kinematic: the velocity that reaches the target at the end of the step.
        b2Vec2 v(0.0f, 0.0f);
        if (m.has_replay_target[i]) v = (1.0f / remaining) * (to_b2(m.replay_target[i]) - body->GetPosition());
        body->SetLinearVelocity(v);
      } else {
        body->SetLinearVelocity(m.command[i]);
      }
    }
    m.world->Step(sub_dt, kVelocityIterations, kPositionIterations);
    m.find_overlaps(m.time + dt * (k + 1) / sc.substeps);
  }
  m.close_step();

  ++m.step_index;
  m.time = m.step_index * dt;
  for (int i = 0; i < n; ++i) {
    b2Body* body = m.bodies[i];
    AgentState& s = m.states[i];
    if (body == nullptr) {
      s.velocity = Vec2{};
      continue;
    }
    if (m.is_replay[i] && m.has_replay_target[i]) {
      // Snap away the float rounding of the kinematic integration.
      body->SetTransform(to_b2(m.replay_target[i]), 0.0f);
      m.has_replay_target[i] = 0;
    }
    const Vec2 p = from_b2(body->GetPosition());
    s.velocity = (p - s.position) / dt;  // the step's mean velocity, contacts included
    s.position = p;
    const AgentDef& a = m.agents[i];
    if (!s.reached && norm(p - a.goal) < a.radius) {  // CrowdNav's reaching rule
      s.reached = true;
      s.reach_time = m.time;
    }
    if (s.reached && a.on_goal == OnGoal::Stop && !m.is_replay[i] && body->GetType() == b2_dynamicBody) {
      // It stays where it stopped, an obstacle the others cannot push away.
      body->SetType(b2_kinematicBody);
      body->SetLinearVelocity(b2Vec2(0.0f, 0.0f));
      m.command[i] = b2Vec2(0.0f, 0.0f);
      m.add_resting(i);
    }
    if (s.reached && a.on_goal == OnGoal::Remove) {
      m.world->DestroyBody(body);
      m.bodies[i] = nullptr;
      s.active = false;
    }
  }
  m.update_lifetimes();
}

void World::Impl::enter(int i) {
  AgentState& s = states[i];
  const AgentDef& a = agents[i];
  if (world) create_body(i);
  s.position = a.start;
  s.velocity = Vec2{};
  s.active = s.present = true;
  if (norm(s.position - a.goal) < a.radius) {
    s.reached = true;
    s.reach_time = time;
    if (a.on_goal == OnGoal::Stop && bodies[i] != nullptr && !is_replay[i]) {
      bodies[i]->SetType(b2_kinematicBody);
      add_resting(i);
    }
  }
}

void World::Impl::leave(int i) {
  if (bodies[i] != nullptr) {
    // Resting contacts name bodies that will not move again; this one is gone.
    std::erase_if(resting, [i](const Contact& c) { return c.a == i || c.b == i; });
    world->DestroyBody(bodies[i]);
    bodies[i] = nullptr;
  }
  states[i].active = false;
}

void World::Impl::update_lifetimes() {
  for (int i = 0; i < static_cast<int>(agents.size()); ++i) {
    const AgentDef& a = agents[i];
    if (a.enter_step == step_index && a.enter_step > 0) enter(i);
    if (states[i].active && a.exit_step >= 0 && step_index >= a.exit_step) leave(i);
  }
}

void World::Impl::step_kinematic(double dt) {
  // CrowdNav's Agent.step: x += v * dt in double, each agent on its own; nothing pushes.
  ++step_index;
  time = step_index * dt;
  for (int i = 0; i < static_cast<int>(agents.size()); ++i) {
    AgentState& s = states[i];
    if (!s.active) {
      s.velocity = Vec2{};
      continue;
    }
    if (is_replay[i]) {
      const Vec2 p = has_replay_target[i] ? replay_target[i] : s.position;
      has_replay_target[i] = 0;
      s.velocity = (p - s.position) / dt;
      s.position = p;
    } else {
      s.position = s.position + velocity[i] * dt;
      s.velocity = velocity[i];
    }
    const AgentDef& a = agents[i];
    if (!s.reached && norm(s.position - a.goal) < a.radius) {  // CrowdNav's reaching rule
      s.reached = true;
      s.reach_time = time;
    }
    if (s.reached && a.on_goal == OnGoal::Remove) s.active = false;  // (stop: commanded 0 from now on)
  }
  update_lifetimes();
}

CrowdNavEnd World::crowdnav_end() const { return impl_->end; }
int World::robot() const { return impl_->robot; }

bool World::done() const {
  const Impl& m = *impl_;
  if (m.time >= m.scene->time_limit - 1e-9 * m.scene->time_step) return true;
  if (m.scene->episode_end == EpisodeEnd::CrowdNavRobot) return m.end != CrowdNavEnd::None;
  for (int i = 0; i < num_agents(); ++i)
    if (!m.agent_done(i)) return false;
  return true;
}

}  // namespace cg
