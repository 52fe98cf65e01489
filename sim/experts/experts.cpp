// Controller adapters: ORCA, social force, replay, idle.
#include "sim/experts/experts.h"

#include <algorithm>
#include <cassert>
#include <limits>
#include <stdexcept>

#include "sim/experts/social_force.h"
#include "sim/util/errors.h"
#include "sim/world.h"

namespace cg {
namespace {

/// velocity (m/s) / v_pref, clipped to the disc of radius max_len; (0, 0) for an agent with
/// v_pref 0.
Vec2 normalised_action(Vec2 velocity, double v_pref, double max_len = 1.0) {
  if (!(v_pref > 0.0)) return Vec2{};
  return clip_length(velocity / v_pref, max_len);
}

}  // namespace

// ---------------------------------------------------------------------------- ORCA

OrcaController::OrcaController(const Scene& scene) : solver_(scene.orca, scene.obstacles) {}

void OrcaController::act(const World& world, std::span<const int> ids, std::span<Vec2> actions) {
  assert(ids.size() == actions.size());
  const auto& agents = world.agents();
  const auto& states = world.states();
  const int n = world.num_agents();
  view_.clear();
  view_of_.assign(n, -1);
  for (int i = 0; i < n; ++i) {
    const AgentState& s = states[i];
    if (!s.active) continue;  // removed agents are out of the world
    const AgentDef& a = agents[i];
    OrcaAgent o;
    o.position = s.position;
    o.velocity = s.velocity;
    o.pref_velocity = orca_pref_velocity(s.position, a.goal, solver_.params().pref_speed_is_v_pref ? a.v_pref : 1.0);
    o.radius = a.radius;
    o.max_speed = a.v_pref;
    o.visible = a.visible;
    // The World ignores the actions of an agent stopped at its goal; an idle one never moves.
    // A replayed agent at its goal under on_goal = "stop" counts as stopped too: its
    // recording (an expert's, made under that rule) stands still from there.
    o.stopped = (s.reached && a.on_goal == OnGoal::Stop) || a.controller == "idle";
    view_of_[i] = static_cast<int>(view_.size());
    view_.push_back(o);
  }
  query_.clear();
  for (int id : ids) query_.push_back(view_of_.at(id) >= 0 ? view_of_[id] : 0);
  velocity_.assign(ids.size(), Vec2{});
  if (!view_.empty()) solver_.compute(view_, query_, world.scene().time_step, velocity_);
  // RVO2's float speeds can round past v_pref; CrowdNav applies them unclipped.
  const double max_len = solver_.params().float_arithmetic ? std::numeric_limits<double>::infinity() : 1.0;
  for (std::size_t k = 0; k < ids.size(); ++k)
    actions[k] = view_of_[ids[k]] >= 0 ? normalised_action(velocity_[k], agents[ids[k]].v_pref, max_len) : Vec2{};
}

// -------------------------------------------------------------------- social force

struct SocialForceController::Impl {
  explicit Impl(const Scene& scene) : model(scene.social_force, scene.obstacles) {}
  SocialForceModel model;
  std::vector<SocialForceAgent> view;  ///< active agents as the model sees them.
  std::vector<int> view_of;            ///< agent id -> index in view, -1 when inactive.
  std::vector<int> query;
  std::vector<Vec2> velocity;  ///< m/s
};

SocialForceController::SocialForceController(const Scene& scene) : impl_(std::make_unique<Impl>(scene)) {}
SocialForceController::~SocialForceController() = default;

void SocialForceController::act(const World& world, std::span<const int> ids, std::span<Vec2> actions) {
  assert(ids.size() == actions.size());
  Impl& m = *impl_;
  const auto& agents = world.agents();
  const auto& states = world.states();
  const int n = world.num_agents();
  m.view.clear();
  m.view_of.assign(n, -1);
  for (int i = 0; i < n; ++i) {
    const AgentState& s = states[i];
    if (!s.active) continue;
    const AgentDef& a = agents[i];
    SocialForceAgent o;
    o.position = s.position;
    o.velocity = s.velocity;
    o.goal = a.goal;
    o.radius = a.radius;
    o.v_pref = a.v_pref;
    o.visible = a.visible;
    o.group = a.group;
    m.view_of[i] = static_cast<int>(m.view.size());
    m.view.push_back(o);
  }
  m.query.clear();
  for (int id : ids) m.query.push_back(m.view_of.at(id) >= 0 ? m.view_of[id] : 0);
  m.velocity.assign(ids.size(), Vec2{});
  if (!m.view.empty()) m.model.compute(m.view, m.query, world.scene().time_step, m.velocity);
  for (std::size_t k = 0; k < ids.size(); ++k)
    actions[k] = m.view_of[ids[k]] >= 0 ? normalised_action(m.velocity[k], agents[ids[k]].v_pref) : Vec2{};
}

// -------------------------------------------------------------------------- replay

ReplayController::ReplayController(std::vector<AgentTrajectory> paths) : paths_(std::move(paths)) {
  for (auto& p : paths_)
    std::stable_sort(p.points.begin(), p.points.end(),
                     [](const TrajectoryPoint& a, const TrajectoryPoint& b) { return a.step < b.step; });
}

Vec2 ReplayController::position_at(int agent, int step) const {
  if (agent < 0 || agent >= static_cast<int>(paths_.size()) || paths_[agent].points.empty())
    throw std::out_of_range("ReplayController: no recording for agent " + std::to_string(agent));
  const auto& pts = paths_[agent].points;
  if (step <= pts.front().step) return pts.front().position;
  if (step >= pts.back().step) return pts.back().position;  // the recording ended: hold
  const auto hi =
      std::lower_bound(pts.begin(), pts.end(), step, [](const TrajectoryPoint& p, int s) { return p.step < s; });
  if (hi->step == step) return hi->position;
  const auto lo = hi - 1;  // a gap in the recording: interpolate linearly in steps
  const double u = static_cast<double>(step - lo->step) / (hi->step - lo->step);
  return lo->position + (hi->position - lo->position) * u;
}

void ReplayController::act(const World& world, std::span<const int> ids, std::span<Vec2> actions) {
  const double dt = world.scene().time_step;
  for (std::size_t k = 0; k < ids.size(); ++k) {
    const int i = ids[k];
    const Vec2 target = position_at(i, world.step_index() + 1);
    actions[k] = normalised_action((target - world.states()[i].position) / dt, world.agents()[i].v_pref);
  }
}

void ReplayController::before_step(World& world, std::span<const int> ids) {
  for (int i : ids)
    if (world.states()[i].active) world.set_replay_target(i, position_at(i, world.step_index() + 1));
}

std::vector<AgentDef> replay_agents(std::span<const AgentTrajectory* const> episode, int end_step,
                                    const AgentDef& defaults) {
  std::vector<AgentDef> out;
  for (std::size_t i = 0; i < episode.size(); ++i) {
    const AgentTrajectory* t = episode[i];
    if (t == nullptr || t->agent != static_cast<int>(i) || t->points.empty())
      throw InputError({},
                       "replay: the episode's agents must be numbered 0..n-1, each with at least one point; agent " +
                           std::to_string(i) + " is missing or empty");
    AgentDef a = defaults;
    a.id = static_cast<int>(i);
    a.start = t->points.front().position;
    a.goal = t->goal;
    a.radius = t->radius;
    a.group = t->group;
    a.controller = "replay";
    // A replay leaves by its rows (exit_step), never at its goal: a person standing near
    // where it will end would otherwise vanish at once.
    if (a.on_goal == OnGoal::Remove) a.on_goal = OnGoal::Stop;
    const Lifetime life = recorded_lifetime(*t, end_step);
    a.enter_step = life.enter_step;
    a.exit_step = life.exit_step;
    out.push_back(a);
  }
  return out;
}

// ---------------------------------------------------------------------------- idle

void IdleController::act(const World&, [[maybe_unused]] std::span<const int> ids, std::span<Vec2> actions) {
  assert(ids.size() == actions.size());
  std::fill(actions.begin(), actions.end(), Vec2{});
}

std::unique_ptr<Controller> make_expert_controller(const std::string& name, const Scene& scene) {
  if (name == "orca") return std::make_unique<OrcaController>(scene);
  if (name == "social_force") return std::make_unique<SocialForceController>(scene);
  if (name == "idle") return std::make_unique<IdleController>();
  throw std::invalid_argument("no expert controller named '" + name + "'; allowed: orca, social_force, idle");
}

}  // namespace cg
