// The episode loop: observe (controllers act), integrate (World::step), record, audit.
#include "sim/episode.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <stdexcept>
#include <type_traits>

#include <nlohmann/json.hpp>

#include "sim/experts/experts.h"
#include "sim/util/errors.h"
#include "sim/util/memory.h"
#include "sim/util/parallel.h"

namespace cg {
namespace {

/// Agents grouped by controller, in order of each controller's first agent.
struct ControllerGroup {
  Controller* controller = nullptr;
  std::vector<int> ids;
  std::vector<Vec2> actions;
};

std::vector<ControllerGroup> group_agents(std::span<Controller* const> controllers) {
  std::vector<ControllerGroup> groups;
  for (int i = 0; i < static_cast<int>(controllers.size()); ++i) {
    Controller* c = controllers[i];
    if (c == nullptr) continue;
    auto it = std::find_if(groups.begin(), groups.end(), [c](const ControllerGroup& g) { return g.controller == c; });
    if (it == groups.end()) {
      groups.push_back({c, {}, {}});
      it = groups.end() - 1;
    }
    it->ids.push_back(i);
  }
  for (auto& g : groups) g.actions.resize(g.ids.size());
  return groups;
}

/// Per-step scratch for the audit and the recorder.
struct StepBuffers {
  std::vector<Vec2> pos;        ///< m
  std::vector<double> radius;   ///< m
  std::vector<double> comfort;  ///< m
  std::vector<char> present;    ///< agent has a row at this step
};

void record_step(const World& world, int episode, StepBuffers& buf, EpisodeResult& result, ComfortAudit* audit,
                 const EpisodeOptions& options) {
  const int n = world.num_agents();
  const auto& st = world.states();
  const int step = world.step_index();
  const double t = world.time();
  for (int i = 0; i < n; ++i) {
    buf.pos[i] = st[i].position;
    // A row at every step it is present (AgentState::present): from the step it enters to
    // the step it leaves at, that one included (it stood at its goal, or its last recorded point).
    buf.present[i] = st[i].present;
    if (st[i].present && options.record)
      result.trajectories[i].points.push_back({step, t, st[i].position, st[i].velocity});
  }
  if (audit != nullptr)
    audit->check_step(episode, step, t, buf.pos, buf.radius, buf.comfort, buf.present, result.audit);
}

/// The robot's outcome under episode_end = "crowdnav_robot": CrowdNav's info at its last
/// step (a success's time is the time after that step, CrowdNav's global_time).
void apply_crowdnav_end(const World& world, AgentOutcome& robot) {
  switch (world.crowdnav_end()) {
    case CrowdNavEnd::ReachGoal:
      robot.reached = true;
      robot.time_to_goal = world.time();
      robot.outcome = Outcome::Success;
      return;
    case CrowdNavEnd::Collision: robot.outcome = Outcome::Collision; break;
    case CrowdNavEnd::Timeout:
    case CrowdNavEnd::None:  // the scene's time limit came first
      robot.outcome = Outcome::Timeout;
      break;
  }
  robot.reached = false;
  robot.time_to_goal = -1.0;
}

}  // namespace

EpisodeResult run_world(World& world, std::span<Controller* const> controllers, int episode,
                        const EpisodeOptions& options, const StepHook& hook) {
  const int n = world.num_agents();
  if (static_cast<int>(controllers.size()) != n)
    throw std::invalid_argument("run_world: " + std::to_string(controllers.size()) + " controllers for " +
                                std::to_string(n) + " agents");
  const auto& agents = world.agents();
  EpisodeResult result;
  result.episode = episode;
  if (options.record) {
    result.trajectories.resize(n);
    for (int i = 0; i < n; ++i) {
      AgentTrajectory& tr = result.trajectories[i];
      tr.episode = episode;
      tr.agent = i;
      tr.goal = agents[i].goal;
      tr.radius = agents[i].radius;
      tr.group = agents[i].group;
      tr.points.reserve(static_cast<std::size_t>(world.scene().time_limit / world.scene().time_step) + 2);
    }
  }
  std::unique_ptr<ComfortAudit> audit;
  if (options.audit) {
    audit = std::make_unique<ComfortAudit>(world.scene().obstacles);
    audit->set_comfort_override(options.comfort_override);
  }
  StepBuffers buf;
  buf.pos.resize(n);
  buf.present.resize(n);
  for (const AgentDef& a : agents) {
    buf.radius.push_back(a.radius);
    buf.comfort.push_back(a.comfort_distance);
  }

  std::vector<ControllerGroup> groups = group_agents(controllers);
  std::vector<Vec2> actions(n);
  record_step(world, episode, buf, result, audit.get(), options);  // step 0
  while (!world.done()) {
    // Observe: every controller reads the same World before anything moves.
    std::fill(actions.begin(), actions.end(), Vec2{});
    for (ControllerGroup& g : groups) {
      g.controller->act(world, g.ids, g.actions);
      for (std::size_t k = 0; k < g.ids.size(); ++k) actions[g.ids[k]] = g.actions[k];
    }
    for (ControllerGroup& g : groups) g.controller->before_step(world, g.ids);
    // Integrate.
    world.step(actions);
    record_step(world, episode, buf, result, audit.get(), options);
    if (hook) hook(world, actions);
  }
  result.steps = world.step_index();
  result.contacts = world.contacts();

  result.agents.resize(n);
  const double limit = world.scene().time_limit;
  for (int i = 0; i < n; ++i) {
    const AgentState& s = world.states()[i];
    AgentOutcome& o = result.agents[i];
    o.agent = i;
    o.role = agents[i].role;
    o.reached = s.reached && s.reach_time <= limit + 1e-9;
    o.time_to_goal = o.reached ? s.reach_time : -1.0;
  }
  auto mark = [&](const AuditEvent& e) {
    result.agents.at(e.a).collided = true;
    if (!e.with_obstacle()) result.agents.at(e.b).collided = true;
  };
  for (const AuditEvent& e : result.audit.collisions) mark(e);
  for (const Contact& c : result.contacts) {
    for (int id : {c.a, c.b})
      if (id >= 0) result.agents.at(id).collided = result.agents.at(id).contact = true;
  }
  for (AgentOutcome& o : result.agents) o.outcome = classify_outcome(o.collided, o.time_to_goal, limit);
  if (world.scene().episode_end == EpisodeEnd::CrowdNavRobot)
    apply_crowdnav_end(world, result.agents.at(world.robot()));
  return result;
}

EpisodeResult run_episode(const Scene& scene, std::uint64_t seed, const EpisodeOptions& options,
                          const PolicyFactory& policy, const StepHook& hook) {
  const std::string& over = options.expert_override;
  if (!over.empty() && over != "orca" && over != "social_force")
    throw std::invalid_argument("expert override '" + over + "': allowed are orca, social_force");
  if (seed > static_cast<std::uint64_t>(std::numeric_limits<int>::max()))
    throw std::invalid_argument("seed " + std::to_string(seed) + " is too large to be an episode id (max 2147483647)");
  World world(scene, resolve_agents(scene, seed));

  // One controller object per controller name, shared by the agents using it.
  std::vector<std::pair<std::string, std::unique_ptr<Controller>>> owned;
  auto get = [&](const std::string& name) -> Controller* {
    for (auto& [k, c] : owned)
      if (k == name) return c.get();
    owned.emplace_back(name, make_expert_controller(name, scene));
    return owned.back().second.get();
  };
  std::unique_ptr<Controller> learned;
  std::vector<Controller*> controllers(world.num_agents(), nullptr);
  for (const AgentDef& a : world.agents()) {
    std::string name = a.controller;
    if (name == "policy" && policy) {
      if (!learned) learned = policy(world);
      controllers[a.id] = learned.get();
      continue;
    }
    if (!over.empty() && (name == "orca" || name == "social_force" || name == "policy")) name = over;
    if (name == "policy")
      throw InputError({scene.path},
                       "agent " + std::to_string(a.id) +
                           " has controller \"policy\" but no policy was given; use --policy orca|social_force "
                           "to run it with an expert");
    if (name == "replay")
      throw InputError({scene.path}, "agent " + std::to_string(a.id) +
                                         " has controller \"replay\", which needs a recording; episodes from a scene "
                                         "allow orca, social_force, idle and policy");
    controllers[a.id] = get(name);
  }
  return run_world(world, controllers, static_cast<int>(seed), options, hook);
}

std::vector<EpisodeResult> run_episodes(const Scene& scene, std::uint64_t first_seed, int count,
                                        const EpisodeOptions& options, int threads, const PolicyFactory& policy) {
  if (count < 0) throw std::invalid_argument("run_episodes: negative episode count");
  // Each worker thread allocates from its own malloc arena, whose heap glibc grows by a few
  // pages at a time (mprotect) and trims again: 32,718 mprotect and 111 madvise calls for
  // CrowdNav's 5,000 episodes on 2 threads (`strace -c -f crowdgail expert ... --threads 2`),
  // each taking the address-space lock the other thread's page faults wait on; 26 and 110
  // with M_TOP_PAD at 64 MiB (1 thread: 1,200 brk calls). Same bytes either way.
  keep_freed_memory();
  std::vector<EpisodeResult> results(count);
  threads = std::clamp(threads, 1, std::max(1, count));
  if (threads == 1) {
    for (int i = 0; i < count; ++i) results[i] = run_episode(scene, first_seed + i, options, policy);
    return results;
  }
  // Episode i always runs seed first_seed + i into slot i: the interleaving of threads
  // cannot change any result. Episodes are handed out one at a time, so a batch whose
  // episodes differ in length (early ends) keeps every thread busy to the end. After an
  // error no later episode starts (every earlier one still runs), and the first error (lowest
  // episode) is rethrown.
  std::vector<std::exception_ptr> errors(count);
  std::atomic<std::size_t> first_error{static_cast<std::size_t>(count)};
  parallel_for(
      static_cast<std::size_t>(count), threads, [] { return 0; },
      [&](int&, std::size_t i) {
        if (i > first_error.load()) return;
        try {
          results[i] = run_episode(scene, first_seed + i, options, policy);
        } catch (...) {
          errors[i] = std::current_exception();
          std::size_t seen = first_error.load();
          while (i < seen && !first_error.compare_exchange_weak(seen, i)) {
          }
        }
      });
  for (auto& e : errors)
    if (e) std::rethrow_exception(e);
  return results;
}

EpisodeSummary summarize(std::span<const EpisodeResult> results, bool audited) {
  EpisodeSummary s;
  s.audited = audited;
  s.episodes = static_cast<int>(results.size());
  int success = 0, collision = 0, timeout = 0, reached = 0;
  double ttg = 0.0;
  for (const EpisodeResult& r : results) {
    s.max_agents = std::max(s.max_agents, static_cast<int>(r.agents.size()));
    s.world_contact_count += static_cast<int>(r.contacts.size());
    for (const AgentOutcome& o : r.agents) {
      ++s.agent_episodes;
      success += o.outcome == Outcome::Success;
      collision += o.outcome == Outcome::Collision;
      timeout += o.outcome == Outcome::Timeout;
      if (o.outcome == Outcome::Success) {
        ++reached;
        ttg += o.time_to_goal;
      }
    }
  }
  s.successes = success;
  s.collisions = collision;
  s.timeouts = timeout;
  if (s.agent_episodes > 0) {
    s.success_rate = static_cast<double>(success) / s.agent_episodes;
    s.collision_rate = static_cast<double>(collision) / s.agent_episodes;
    s.timeout_rate = static_cast<double>(timeout) / s.agent_episodes;
  }
  if (reached > 0) s.mean_time_to_goal = ttg / reached;
  if (audited) {
    const AuditSummary a = merge_audits(results).summary();
    s.comfort_violation_step_rate = a.comfort_violation_step_rate;
    s.min_separation = a.min_separation;
    s.collision_count = a.collision_count;
    s.comfort_violation_count = a.comfort_violation_count;
  }
  return s;
}

namespace {
nlohmann::json finite_or_null(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }
}  // namespace

nlohmann::json summarize_role(std::span<const EpisodeResult> results, const std::string& role) {
  std::vector<EpisodeResult> only(results.size());
  for (std::size_t k = 0; k < results.size(); ++k) {
    only[k].episode = results[k].episode;
    for (const AgentOutcome& o : results[k].agents)
      if (o.role == role) only[k].agents.push_back(o);
  }
  const EpisodeSummary s = summarize(only, false);
  return {{"role", role},
          {"episodes", s.episodes},
          {"agents", s.agent_episodes},
          {"success", s.successes},
          {"collision", s.collisions},
          {"timeout", s.timeouts},
          {"success_rate", s.success_rate},
          {"collision_rate", s.collision_rate},
          {"timeout_rate", s.timeout_rate},
          {"mean_time_to_goal", finite_or_null(s.mean_time_to_goal)}};
}

nlohmann::json EpisodeSummary::to_json() const {
  nlohmann::json j;
  j["episodes"] = episodes;
  j["agents"] = agent_episodes;
  j["success_rate"] = success_rate;
  j["collision_rate"] = audited ? nlohmann::json(collision_rate) : nlohmann::json(nullptr);
  j["timeout_rate"] = timeout_rate;
  j["mean_time_to_goal"] = finite_or_null(mean_time_to_goal);
  j["comfort_violation_step_rate"] = audited ? nlohmann::json(comfort_violation_step_rate) : nlohmann::json(nullptr);
  j["min_separation"] = audited ? finite_or_null(min_separation) : nlohmann::json(nullptr);
  j["max_agents_per_episode"] = max_agents;
  j["collision_count"] = collision_count;
  j["comfort_violation_count"] = comfort_violation_count;
  j["world_contact_count"] = world_contact_count;
  j["audited"] = audited;
  return j;
}

std::string EpisodeSummary::to_text() const {
  std::ostringstream out;
  char buf[256];
  std::snprintf(buf, sizeof buf, "%d episodes, %d agent-episodes (up to %d agents)\n", episodes, agent_episodes,
                max_agents);
  out << buf;
  std::snprintf(buf, sizeof buf, "success %.4f  collision %.4f  timeout %.4f\n", success_rate, collision_rate,
                timeout_rate);
  out << buf;
  std::snprintf(buf, sizeof buf, "mean time to goal %.3f s\n", mean_time_to_goal);
  out << buf;
  if (audited) {
    std::snprintf(buf, sizeof buf,
                  "comfort violations: %d pair-steps, step rate %.4f; collisions: %d pair-steps (audit), %d (World)\n",
                  comfort_violation_count, comfort_violation_step_rate, collision_count, world_contact_count);
    out << buf;
    std::snprintf(buf, sizeof buf, "min separation %.4f m\n", min_separation);
    out << buf;
  } else {
    out << "audit off: collisions and comfort not measured\n";
  }
  return out.str();
}

namespace {

/// Every trajectory of `results`, copied or (Results = std::vector<EpisodeResult>) moved out,
/// by (episode, agent).
template <class Results>
TrajectorySet merge_trajectories_of(Results& results) {
  TrajectorySet set;
  std::size_t total = 0;
  for (const EpisodeResult& r : results) total += r.trajectories.size();
  set.trajectories.reserve(total);
  for (auto& r : results) {
    for (auto& t : r.trajectories) {
      if (t.group >= 0) set.has_group = true;
      if constexpr (std::is_const_v<std::remove_reference_t<decltype(t)>>)
        set.trajectories.push_back(t);
      else
        set.trajectories.push_back(std::move(t));
    }
  }
  std::stable_sort(set.trajectories.begin(), set.trajectories.end(),
                   [](const AgentTrajectory& a, const AgentTrajectory& b) {
                     return a.episode != b.episode ? a.episode < b.episode : a.agent < b.agent;
                   });
  return set;
}

}  // namespace

TrajectorySet merge_trajectories(std::span<const EpisodeResult> results) { return merge_trajectories_of(results); }

TrajectorySet merge_trajectories(std::vector<EpisodeResult>&& results) {
  TrajectorySet set = merge_trajectories_of(results);
  for (EpisodeResult& r : results) r.trajectories.clear();
  return set;
}

AuditReport merge_audits(std::span<const EpisodeResult> results) {
  AuditReport all;
  for (const EpisodeResult& r : results) {
    all.agents = std::max(all.agents, r.audit.agents);
    all.episodes.insert(all.episodes.end(), r.audit.episodes.begin(), r.audit.episodes.end());
    all.collisions.insert(all.collisions.end(), r.audit.collisions.begin(), r.audit.collisions.end());
    all.comfort_violations.insert(all.comfort_violations.end(), r.audit.comfort_violations.begin(),
                                  r.audit.comfort_violations.end());
  }
  return all;
}

}  // namespace cg
