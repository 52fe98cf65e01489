#include "tools/python/step_env.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "learning/rollout.h"  // observe_agent
#include "sim/experts/experts.h"
#include "sim/scene_geometry.h"  // point_to_segment_dist
#include "sim/util/errors.h"

namespace cg::python {
namespace {

/// Agents sharing a controller, asked together (run_world's grouping).
struct Group {
  Controller* controller = nullptr;
  std::vector<int> ids;
  std::vector<Vec2> actions;
};

/// World::step's speed clip (kinematic physics lets RVO2's float velocities through).
double max_action_length(const Scene& scene) { return scene.physics == Physics::Kinematic ? 1.05 : 1.0; }

constexpr int kCrowdNavRow = 14;  ///< full state (9) + observable state (5)

}  // namespace

double crowdnav_dmin(const World& world, int a, Vec2 command) {
  const auto& st = world.states();
  const auto& defs = world.agents();
  const double dt = world.scene().time_step;
  double dmin = std::numeric_limits<double>::infinity();
  for (int j = 0; j < world.num_agents(); ++j) {
    if (j == a || !st[j].active) continue;
    const double px = st[j].position.x - st[a].position.x, py = st[j].position.y - st[a].position.y;
    const double vx = st[j].velocity.x - command.x, vy = st[j].velocity.y - command.y;
    const double d =
        point_to_segment_dist(px, py, px + vx * dt, py + vy * dt, 0.0, 0.0) - defs[j].radius - defs[a].radius;
    dmin = std::min(dmin, d);
  }
  return dmin;
}

struct StepEnv::Impl {
  std::unique_ptr<World> world;
  std::vector<std::pair<std::string, std::unique_ptr<Controller>>> owned;  ///< one per controller name
  std::vector<Group> groups;
  std::unique_ptr<ComfortAudit> audit;
  std::vector<std::vector<learn::HistoryPoint>> history;  ///< per controlled agent
  std::vector<int> crowdnav_others;                       ///< ids in a CrowdNav observation, per controlled agent
  std::vector<Vec2> actions;                              ///< per agent, normalised, world frame
  std::vector<Vec2> pos;
  std::vector<double> radius, comfort;
  std::vector<char> present, recording;
  std::vector<char> was_reached;  ///< per controlled agent, before this step
  std::vector<Vec2> start;        ///< per agent: for CrowdNav's theta

  /// The scene's controllers for the agents not controlled, one object per name, grouped as
  /// run_world groups them (run_episode's rules; `over` is EnvConfig::expert_override).
  void drive_others(const Scene& scene, const std::vector<char>& is_controlled, const std::string& over);
  /// Audits the World's current step into `report`, with run_world's rule for who is present.
  void audit_step(int episode, AuditReport& report);
};

void StepEnv::Impl::drive_others(const Scene& scene, const std::vector<char>& is_controlled, const std::string& over) {
  std::vector<Controller*> by_agent(is_controlled.size(), nullptr);
  for (const AgentDef& a : world->agents()) {
    if (is_controlled[a.id]) continue;
    std::string name = a.controller;
    if (!over.empty() && (name == "orca" || name == "social_force" || name == "policy")) name = over;
    if (name == "policy" || name == "replay")
      throw InputError({scene.path}, "agent " + std::to_string(a.id) + " has controller \"" + name +
                                         "\"; control it from Python (controlled=...) or give expert=\"orca\"");
    auto it = std::find_if(owned.begin(), owned.end(), [&](const auto& p) { return p.first == name; });
    if (it == owned.end()) {
      owned.emplace_back(name, make_expert_controller(name, scene));
      it = owned.end() - 1;
    }
    by_agent[a.id] = it->second.get();
  }
  for (std::size_t i = 0; i < by_agent.size(); ++i) {
    if (by_agent[i] == nullptr) continue;
    auto g = std::find_if(groups.begin(), groups.end(), [&](const Group& x) { return x.controller == by_agent[i]; });
    if (g == groups.end()) {
      groups.push_back({by_agent[i], {}, {}});
      g = groups.end() - 1;
    }
    g->ids.push_back(static_cast<int>(i));
  }
  for (Group& g : groups) g.actions.resize(g.ids.size());
}

void StepEnv::Impl::audit_step(int episode, AuditReport& report) {
  const auto& st = world->states();
  for (std::size_t i = 0; i < st.size(); ++i) {
    pos[i] = st[i].position;
    // A row at every step the agent was active at the start of (run_world's recording).
    present[i] = recording[i];
    if (!st[i].active) recording[i] = 0;
  }
  if (audit) audit->check_step(episode, world->step_index(), world->time(), pos, radius, comfort, present, report);
}

StepEnv::StepEnv(std::shared_ptr<const Scene> scene, EnvConfig config)
    : scene_(std::move(scene)), config_(std::move(config)), impl_(std::make_unique<Impl>()) {
  const auto& c = config_.controlled;
  for (std::size_t k = 0; k < c.size(); ++k) {
    if (c[k] < 0) throw std::invalid_argument("controlled agent id " + std::to_string(c[k]) + " is negative");
    if (std::find(c.begin(), c.begin() + static_cast<std::ptrdiff_t>(k), c[k]) !=
        c.begin() + static_cast<std::ptrdiff_t>(k))
      throw std::invalid_argument("controlled agent id " + std::to_string(c[k]) + " is listed twice");
  }
  const std::string& over = config_.expert_override;
  if (!over.empty() && over != "orca" && over != "social_force")
    throw std::invalid_argument("expert '" + over + "': allowed are orca, social_force (or empty)");
  if (config_.comfort_override && !(std::isfinite(*config_.comfort_override) && *config_.comfort_override >= 0))
    throw std::invalid_argument("comfort distance must be finite and >= 0");
}

StepEnv::~StepEnv() = default;
StepEnv::StepEnv(StepEnv&&) noexcept = default;
StepEnv& StepEnv::operator=(StepEnv&&) noexcept = default;

bool StepEnv::started() const { return impl_->world != nullptr; }

const World& StepEnv::world() const {
  if (!impl_->world) throw std::logic_error("no episode yet: call reset() first");
  return *impl_->world;
}

int StepEnv::obs_size() const {
  int s = 1;
  for (int d : obs_shape_) s *= d;
  return s;
}

void StepEnv::reset(std::uint64_t seed) {
  const Scene& scene = *scene_;
  if (seed > static_cast<std::uint64_t>(std::numeric_limits<int>::max()))
    throw std::invalid_argument("seed " + std::to_string(seed) + " is too large to be an episode id (max 2147483647)");
  Impl next;
  next.world = std::make_unique<World>(scene, resolve_agents(scene, seed));
  const World& world = *next.world;
  const int n = world.num_agents();
  const auto& controlled = config_.controlled;
  std::vector<char> is_controlled(n, 0);
  for (int a : controlled) {
    if (a >= n)
      throw std::invalid_argument("controlled agent id " + std::to_string(a) + " is out of range: episode " +
                                  std::to_string(seed) + " of " + scene.path + " has " + std::to_string(n) +
                                  " agents (ids 0.." + std::to_string(n - 1) + ")");
    if (world.agents()[a].controller == "replay")
      throw InputError({scene.path}, "agent " + std::to_string(a) + " is a \"replay\" agent and cannot be controlled");
    is_controlled[a] = 1;
  }
  next.drive_others(scene, is_controlled, config_.expert_override);

  if (config_.audit) {
    next.audit = std::make_unique<ComfortAudit>(scene.obstacles);
    next.audit->set_comfort_override(config_.comfort_override);
  }
  next.actions.resize(n);
  next.pos.resize(n);
  next.present.resize(n);
  next.recording.resize(n);
  for (const AgentDef& a : world.agents()) {
    next.radius.push_back(a.radius);
    next.comfort.push_back(config_.comfort_override ? *config_.comfort_override : a.comfort_distance);
    next.start.push_back(a.start);
  }
  for (int a : controlled) {
    next.history.push_back({{world.time(), world.states()[a].position}});
    next.was_reached.push_back(world.states()[a].reached);
  }

  std::vector<int> shape;
  if (config_.layout == ObsLayout::Learner) {
    shape = {config_.spec.dim()};
  } else {
    int rows = -1;
    for (int a : controlled) {
      int r = 0;
      for (const AgentDef& o : world.agents())
        if (o.id != a && o.visible) next.crowdnav_others.push_back(o.id), ++r;
      if (rows >= 0 && r != rows)
        throw std::invalid_argument("controlled agents see different numbers of others (" + std::to_string(rows) +
                                    " and " + std::to_string(r) + "): one CrowdNav observation array cannot hold them");
      rows = r;
    }
    shape = {std::max(rows, 0), kCrowdNavRow};
  }
  if (!obs_shape_.empty() && shape != obs_shape_)
    throw std::invalid_argument("episode " + std::to_string(seed) + " of " + scene.path +
                                " gives observations of another shape than the first episode's (its agent count "
                                "differs); one environment needs one shape");
  *impl_ = std::move(next);
  obs_shape_ = shape;
  seed_ = seed;
  over_ = false;
  report_ = AuditReport{};
  // Step 0, as run_world records it.
  for (int i = 0; i < n; ++i) impl_->recording[i] = world.states()[i].active;
  impl_->audit_step(static_cast<int>(seed), report_);
}

void StepEnv::step(std::span<const Vec2> actions, StepOutcome& out) {
  if (!impl_->world) throw std::logic_error("step() before reset()");
  if (over_) throw std::logic_error("step() after the episode ended; call reset()");
  Impl& m = *impl_;
  World& world = *m.world;
  const Scene& scene = *scene_;
  const auto& controlled = config_.controlled;
  if (actions.size() != controlled.size())
    throw std::invalid_argument(std::to_string(actions.size()) + " actions for " + std::to_string(controlled.size()) +
                                " controlled agents");
  for (const Vec2& a : actions)
    if (!is_finite(a)) throw std::invalid_argument("an action is not finite (NaN or infinity); actions are in [-1, 1]");
  const int c = static_cast<int>(controlled.size());

  // Observe: the scene's controllers read the World before anything moves.
  std::fill(m.actions.begin(), m.actions.end(), Vec2{});
  for (Group& g : m.groups) {
    g.controller->act(world, g.ids, g.actions);
    for (std::size_t k = 0; k < g.ids.size(); ++k) m.actions[g.ids[k]] = g.actions[k];
  }
  for (int k = 0; k < c; ++k) {
    const int a = controlled[k];
    if (config_.layout == ObsLayout::Learner) {
      m.actions[a] = learn::world_action_at(config_.spec, actions[k], m.history[k].back().position,
                                            world.agents()[a].goal, world.agents()[a].v_pref, world.scene().time_step);
    } else {
      m.actions[a] = actions[k];
    }
  }
  // CrowdNav's dmin needs the state before the move.
  out.rewards.assign(c, 0.0);
  std::vector<double> dmin(config_.layout == ObsLayout::CrowdNav ? c : 0);
  for (int k = 0; k < static_cast<int>(dmin.size()); ++k) {
    const int a = controlled[k];
    const AgentState& s = world.states()[a];
    const bool stopped = s.reached && world.agents()[a].on_goal == OnGoal::Stop;
    const Vec2 v = stopped ? Vec2{} : clip_length(m.actions[a], max_action_length(scene)) * world.agents()[a].v_pref;
    dmin[k] = crowdnav_dmin(world, a, v);
  }
  for (Group& g : m.groups) g.controller->before_step(world, g.ids);

  // Integrate.
  const std::size_t first_contact = world.contacts().size();
  world.step(m.actions);
  const std::size_t first_collision = report_.collisions.size();
  const std::size_t first_violation = report_.comfort_violations.size();
  m.audit_step(static_cast<int>(seed_), report_);
  out.collisions.assign(report_.collisions.begin() + static_cast<std::ptrdiff_t>(first_collision),
                        report_.collisions.end());
  out.comfort.assign(report_.comfort_violations.begin() + static_cast<std::ptrdiff_t>(first_violation),
                     report_.comfort_violations.end());
  out.contacts.assign(world.contacts().begin() + static_cast<std::ptrdiff_t>(first_contact), world.contacts().end());
  for (int k = 0; k < c; ++k) m.history[k].push_back({world.time(), world.states()[controlled[k]].position});

  // Rewards and ends, per controlled agent.
  const bool crowdnav_end = scene.episode_end == EpisodeEnd::CrowdNavRobot;
  const double dt = scene.time_step;
  out.agent_done.assign(c, 0);
  bool any_crowdnav_event = false;
  for (int k = 0; k < c; ++k) {
    const int a = controlled[k];
    const AgentState& s = world.states()[a];
    bool collided = false;
    for (const AuditEvent& e : out.collisions) collided |= e.a == a || e.b == a;
    for (const Contact& e : out.contacts) collided |= e.a == a || e.b == a;
    const bool reached_now = s.reached && !m.was_reached[k];
    m.was_reached[k] = s.reached;
    const OnGoal on_goal = world.agents()[a].on_goal;
    out.agent_done[k] = !s.active || (s.reached && on_goal != OnGoal::Continue);
    if (config_.layout == ObsLayout::Learner) {
      double penalty = collided ? config_.learner_collision_penalty : 0.0;
      for (const AuditEvent& e : out.comfort)
        if (e.a == a || e.b == a) penalty += config_.learner_comfort_coef * comfort_violation_depth(e, m.comfort);
      out.rewards[k] = -penalty;
      continue;
    }
    // CrowdNav's reward: its robot's end test on its scenes, the audit and World elsewhere.
    CrowdNavEnd end = CrowdNavEnd::None;
    if (crowdnav_end && a == world.robot()) end = world.crowdnav_end();
    else if (collided) end = CrowdNavEnd::Collision;
    else if (reached_now) end = CrowdNavEnd::ReachGoal;
    switch (end) {
      case CrowdNavEnd::Collision: out.rewards[k] = config_.collision_penalty; break;
      case CrowdNavEnd::ReachGoal: out.rewards[k] = config_.success_reward; break;
      case CrowdNavEnd::Timeout: break;
      case CrowdNavEnd::None:
        if (dmin[k] < config_.discomfort_dist)
          out.rewards[k] = (dmin[k] - config_.discomfort_dist) * config_.discomfort_penalty_factor * dt;
        break;
    }
    if (end == CrowdNavEnd::Collision || end == CrowdNavEnd::ReachGoal) {
      out.agent_done[k] = 1;
      any_crowdnav_event = true;
    }
  }
  const bool time_up =
      world.time() >= scene.time_limit - 1e-9 * dt || (crowdnav_end && world.crowdnav_end() == CrowdNavEnd::Timeout);
  const bool natural = (crowdnav_end && (world.crowdnav_end() == CrowdNavEnd::Collision ||
                                         world.crowdnav_end() == CrowdNavEnd::ReachGoal)) ||
                       any_crowdnav_event || (world.done() && !time_up);
  out.terminated = natural;
  out.truncated = !natural && (world.done() || time_up);
  over_ = out.terminated || out.truncated;
  if (over_)
    for (char& d : out.agent_done) d = 1;
}

void StepEnv::observe(std::span<float> out) const {
  const World& w = world();
  const auto& controlled = config_.controlled;
  const int size = obs_size();
  if (out.size() != controlled.size() * static_cast<std::size_t>(size))
    throw std::invalid_argument("observation buffer of the wrong size");
  const auto& st = w.states();
  const auto& defs = w.agents();
  for (std::size_t k = 0; k < controlled.size(); ++k) {
    float* o = out.data() + k * static_cast<std::size_t>(size);
    const int a = controlled[k];
    if (config_.layout == ObsLayout::Learner) {
      learn::observe_agent(w, a, impl_->history[k], config_.spec, o);
      continue;
    }
    const Vec2 dir = defs[a].goal - impl_->start[a];
    const double theta = std::atan2(dir.y, dir.x);
    const double self[9] = {st[a].position.x, st[a].position.y, st[a].velocity.x,
                            st[a].velocity.y, defs[a].radius,   defs[a].goal.x,
                            defs[a].goal.y,   defs[a].v_pref,   theta};
    const int rows = obs_shape_[0];
    for (int r = 0; r < rows; ++r) {
      const int j = impl_->crowdnav_others[k * static_cast<std::size_t>(rows) + r];
      float* row = o + r * kCrowdNavRow;
      for (int f = 0; f < 9; ++f) row[f] = static_cast<float>(self[f]);
      const double other[5] = {st[j].position.x, st[j].position.y, st[j].velocity.x, st[j].velocity.y, defs[j].radius};
      for (int f = 0; f < 5; ++f) row[9 + f] = static_cast<float>(other[f]);
    }
  }
}

}  // namespace cg::python
