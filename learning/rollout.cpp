#include "learning/rollout.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <stdexcept>

#include "sim/distributed.h"
#include "sim/experts/experts.h"
#include "sim/util/parallel.h"
#include "sim/world.h"

namespace cg::learn {

std::uint64_t task_seed(std::uint64_t seed, std::uint64_t k) {
  std::uint64_t z = seed * 0x9E3779B97F4A7C15ull + k + 0x632BE59BD9B4E019ull;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

std::vector<RolloutTask> make_tasks(const TrajectorySet& demos, bool joint) {
  std::vector<RolloutTask> tasks;
  for (int ep : demos.episodes()) {
    const auto trajs = demos.episode(ep);
    if (joint) {
      RolloutTask t;
      t.episode = ep;
      for (const auto* tr : trajs) t.learned.push_back(tr->agent);
      tasks.push_back(std::move(t));
    } else {
      for (const auto* tr : trajs) {
        RolloutTask t;
        t.episode = ep;
        t.learned = {tr->agent};
        tasks.push_back(std::move(t));
      }
    }
  }
  return tasks;
}

void observe_agent(const World& world, int agent, std::span<const HistoryPoint> history, const ObsSpec& spec,
                   float* out) {
  thread_local std::vector<OtherAgent> others;
  others.clear();
  const auto& defs = world.agents();
  for (int j = 0; j < world.num_agents(); ++j) {
    const auto& s = world.states()[static_cast<size_t>(j)];
    if (j == agent || !s.active) continue;
    others.push_back({s.position, s.velocity, defs[static_cast<size_t>(j)].visible, defs[static_cast<size_t>(j)].radius});
  }
  const auto& me = defs[static_cast<size_t>(agent)];
  observe(spec, history, me.goal, others, std::span<float>(out, static_cast<size_t>(spec.dim())),
          {world.states()[static_cast<size_t>(agent)].velocity, me.radius, {},
           me.v_pref / spec.speed_headroom});  // the body's top speed is v_pref x headroom (run_task)
}

double same_direction_weight(Vec2 a, Vec2 b, double k) {
  const double n = norm(a) * norm(b);
  return n > 0.0 ? 1.0 + k * std::max(0.0, dot(a, b) / n) : 1.0;
}

static_assert(sizeof(LearnedPath) == 312 && sizeof(TaskResult) == 104,
              "a rollout result struct changed: update its fields() in learning/rollout.cpp");

/// What of a task's result travels between the ranks of an MPI job (sim/util/wire.h).
template <class Archive>
void fields(Archive& a, LearnedPath& p) {
  a(p.episode, p.agent, p.steps, p.obs, p.actions, p.applied, p.logp, p.values, p.penalty, p.expert_actions, p.final_obs,
    p.cuts, p.end, p.reached, p.collided, p.time_to_goal, p.path);
}
template <class Archive>
void fields(Archive& a, TaskResult& r) {
  a(r.paths, r.audit);
}

namespace {

struct Learner {
  int agent = 0;
  bool entered = false;  ///< in the world (it enters at its AgentDef::enter_step).
  bool running = true;
  double entered_at = 0.0;  ///< s, world time of its entry: its clock reads start_time + (time - entered_at).
  std::vector<HistoryPoint> history;
};

}  // namespace

TaskResult run_task(const Scene& scene, const TrajectorySet& demos, const RolloutTask& task, NavPolicy& policy,
                    const RolloutOptions& opt, nn::Rng& rng) {
  std::vector<const AgentTrajectory*> episode;
  std::vector<AgentDef> defs;
  if (task.scene_seed) {
    defs = resolve_agents(scene, *task.scene_seed);
    if (task.learned.size() != defs.size())
      throw std::invalid_argument("a generated episode has no recordings to replay: every agent must be learned");
  } else {
    episode = demos.episode(task.episode);
    defs = demo_agent_defs(scene, episode, demos.end_step(task.episode));
  }
  const int n = static_cast<int>(defs.size());
  std::vector<char> is_learned(static_cast<size_t>(n), 0);
  for (size_t k = 0; k < task.learned.size(); ++k) {
    const int a = task.learned[k];
    is_learned[static_cast<size_t>(a)] = 1;
    defs[static_cast<size_t>(a)].controller = "policy";
    defs[static_cast<size_t>(a)].on_goal = OnGoal::Stop;
    defs[static_cast<size_t>(a)].exit_step = -1;  // it enters at its first step, stays to its goal or the end
    if (!task.v_pref.empty()) defs[static_cast<size_t>(a)].v_pref = task.v_pref.at(k);
    defs[static_cast<size_t>(a)].v_pref *= policy.spec().speed_headroom;  // the body's top speed (action unit)
  }
  std::vector<AgentTrajectory> recordings;
  std::vector<int> replay_ids;
  for (size_t i = 0; i < episode.size(); ++i) {
    recordings.push_back(*episode[i]);
    if (!is_learned[i]) replay_ids.push_back(static_cast<int>(i));
  }
  ReplayController replay(std::move(recordings));
  // The labeller (RolloutOptions::expert_labels): the scene's ORCA, its radii widened by
  // expert_margin; `teacher` outlives it.
  Scene teacher;
  std::optional<OrcaController> expert;
  if (opt.expert_labels && opt.record_training) {
    teacher.orca = scene.orca;
    teacher.orca.radius_margin += opt.expert_margin;
    teacher.obstacles = scene.obstacles;
    teacher.time_step = scene.time_step;
    expert.emplace(teacher);
  }
  World world(scene, defs);
  ComfortAudit audit(scene.obstacles);
  audit.set_comfort_override(opt.comfort_override);

  const ObsSpec& spec = policy.spec();
  const int dim = spec.dim();
  TaskResult result;
  std::vector<Learner> learners;
  for (size_t k = 0; k < task.learned.size(); ++k) {
    const int a = task.learned[k];
    Learner l;
    l.agent = a;
    if (!task.history.empty()) l.history = task.history.at(k);
    learners.push_back(std::move(l));
    LearnedPath p;
    p.episode = task.episode;
    p.agent = a;
    p.path.episode = task.episode;
    p.path.agent = a;
    p.path.goal = defs[static_cast<size_t>(a)].goal;
    p.path.radius = defs[static_cast<size_t>(a)].radius;
    p.path.group = defs[static_cast<size_t>(a)].group;
    result.paths.push_back(std::move(p));
  }
  // A learner's path and history start at the step it enters (step 0 for most).
  auto enter_learners = [&] {
    for (size_t k = 0; k < learners.size(); ++k) {
      Learner& l = learners[k];
      const auto& st = world.states()[static_cast<size_t>(l.agent)];
      if (l.entered || !st.active) continue;
      l.entered = true;
      l.entered_at = world.time();
      l.history.push_back({task.start_time, st.position});
      result.paths[k].path.points.push_back({world.step_index(), world.time(), st.position, {}});
    }
  };
  enter_learners();

  std::vector<double> radius(static_cast<size_t>(n)), comfort(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) {
    radius[static_cast<size_t>(i)] = defs[static_cast<size_t>(i)].radius;
    comfort[static_cast<size_t>(i)] =
        opt.comfort_override ? *opt.comfort_override : defs[static_cast<size_t>(i)].comfort_distance;
  }
  std::vector<Vec2> positions(static_cast<size_t>(n)), actions(static_cast<size_t>(n));
  std::vector<char> active(static_cast<size_t>(n));
  std::vector<int> live;  // indices into learners of the agents acting this step
  std::vector<int> live_ids;
  std::vector<Vec2> labels;  // ORCA's actions for the live learners (expert_labels)
  Eigen::MatrixXf raw, normed, act, sample;
  std::vector<float> o(static_cast<size_t>(dim));

  auto observe = [&](const Learner& l, float* out) { observe_agent(world, l.agent, l.history, spec, out); };

  // The audit of the step just taken, over the agents present at it.
  auto audit_step = [&] {
    for (int i = 0; i < n; ++i) {
      positions[static_cast<size_t>(i)] = world.states()[static_cast<size_t>(i)].position;
      active[static_cast<size_t>(i)] = world.states()[static_cast<size_t>(i)].present ? 1 : 0;
    }
    audit.check_step(task.episode, world.step_index(), world.time(), positions, radius, comfort, active, result.audit);
  };

  // The weight of the pair (agent, other) in the comfort and ttc terms: 1, or more for two
  // agents walking the same way (same_direction_weight); 1 against an obstacle (other < 0).
  auto pair_weight = [&](int agent, int other) {
    if (opt.same_direction_coef == 0.0 || other < 0) return 1.0;
    return same_direction_weight(world.states()[static_cast<size_t>(agent)].velocity,
                                 world.states()[static_cast<size_t>(other)].velocity, opt.same_direction_coef);
  };

  // Sum over the other present agents of w (1 - t / horizon) for a time to contact t below
  // the horizon, at the velocities of the step just taken (0 with nobody closing in); w the
  // pair's weight.
  auto contact_urgency = [&](int agent) {
    const AgentState& me = world.states()[static_cast<size_t>(agent)];
    double sum = 0.0;
    for (int j = 0; j < n; ++j) {
      const AgentState& other = world.states()[static_cast<size_t>(j)];
      if (j == agent || !other.present) continue;
      const double t = time_to_contact(other.position - me.position, other.velocity - me.velocity,
                                       radius[static_cast<size_t>(agent)] + radius[static_cast<size_t>(j)]);
      if (t < opt.ttc_horizon) sum += pair_weight(agent, j) * (1.0 - t / opt.ttc_horizon);
    }
    return sum;
  };

  const double limit = scene.time_limit;
  const double dt = scene.time_step;
  // After a step: learners whose enter_step it was join; at the time limit, those still
  // waiting never entered (their path is their start, at their enter step).
  auto enter_or_expire = [&] {
    enter_learners();
    if (world.time() < limit - 1e-9 * dt) return;
    for (size_t k = 0; k < learners.size(); ++k)
      if (!learners[k].entered && learners[k].running) {
        learners[k].running = false;
        const AgentDef& d = defs[static_cast<size_t>(learners[k].agent)];
        result.paths[k].path.points.push_back({d.enter_step, d.enter_step * dt, d.start, {}});
      }
  };
  while (true) {
    live.clear();
    bool waiting = false;  // a learner that has not entered yet
    for (size_t k = 0; k < learners.size(); ++k) {
      if (!learners[k].running) continue;
      if (learners[k].entered) live.push_back(static_cast<int>(k));
      else waiting = true;
    }
    if (live.empty() && !waiting) break;
    if (live.empty()) {  // nobody to ask yet: the world moves on until the next one enters
      std::fill(actions.begin(), actions.end(), Vec2{});
      replay.before_step(world, replay_ids);
      world.step(actions);
      audit_step();
      enter_or_expire();
      continue;
    }
    // Observe and act (the first half of the step).
    const auto B = static_cast<Eigen::Index>(live.size());
    raw.resize(dim, B);
    for (Eigen::Index b = 0; b < B; ++b)
      observe(learners[static_cast<size_t>(live[static_cast<size_t>(b)])], raw.col(b).data());
    policy.normalize(raw, normed);
    auto& net = policy.net();
    if (opt.record_training) net.forward(normed);
    Eigen::MatrixXf mean = opt.record_training ? net.mean() : net.mean(normed);
    if (!opt.ensemble.empty()) {  // the members' average mean action
      assert(opt.mode == RolloutOptions::Mode::Mean && !opt.record_training);
      Eigen::MatrixXf member_normed;
      for (NavPolicy& m : opt.ensemble) {
        m.normalize(raw, member_normed);
        mean += m.net().mean(member_normed);
      }
      mean /= static_cast<float>(opt.ensemble.size() + 1);
    }
    Eigen::MatrixXf values;
    if (opt.record_training) {
      values = net.value();
      policy.to_return_units(values);
    }
    switch (opt.mode) {
      case RolloutOptions::Mode::Sample: net.sample(mean, rng, act); break;
      case RolloutOptions::Mode::Mean: act = mean; break;
      case RolloutOptions::Mode::AverageSamples: {
        act = Eigen::MatrixXf::Zero(2, B);
        for (int s = 0; s < std::max(1, opt.samples); ++s) {
          net.sample(mean, rng, sample);
          act += sample;
        }
        act /= static_cast<float>(std::max(1, opt.samples));
        break;
      }
    }
    Eigen::RowVectorXf logp;
    if (opt.record_training) net.log_prob(normed, act, logp);
    if (expert) {  // what ORCA would do in the state the policy just observed, before it moves
      live_ids.clear();
      for (int k : live) live_ids.push_back(learners[static_cast<size_t>(k)].agent);
      labels.assign(live_ids.size(), Vec2{});
      expert->act(world, live_ids, labels);
    }
    std::fill(actions.begin(), actions.end(), Vec2{});
    for (Eigen::Index b = 0; b < B; ++b) {
      const Learner& l = learners[static_cast<size_t>(live[static_cast<size_t>(b)])];
      const AgentDef& d = defs[static_cast<size_t>(l.agent)];
      // The body's v_pref is the top speed (v_pref x headroom); the reference walks at v_pref.
      Vec2 applied;
      actions[static_cast<size_t>(l.agent)] = world_action_at(spec, {act(0, b), act(1, b)}, l.history.back().position,
                                                              d.goal, d.v_pref / spec.speed_headroom, dt, &applied);
      if (opt.record_training) {
        LearnedPath& p = result.paths[static_cast<size_t>(live[static_cast<size_t>(b)])];
        p.applied.push_back(static_cast<float>(applied.x));
        p.applied.push_back(static_cast<float>(applied.y));
      }
    }
    // Integrate (the second half).
    replay.before_step(world, replay_ids);
    const size_t first_contact = world.contacts().size();
    world.step(actions);
    const size_t first_collision = result.audit.collisions.size();
    const size_t first_violation = result.audit.comfort_violations.size();
    audit_step();
    for (Eigen::Index b = 0; b < B; ++b) {
      const size_t k = static_cast<size_t>(live[static_cast<size_t>(b)]);
      Learner& l = learners[k];
      LearnedPath& p = result.paths[k];
      const auto& st = world.states()[static_cast<size_t>(l.agent)];
      float penalty = 0.0f;
      bool collided_now = false;
      for (size_t e = first_collision; e < result.audit.collisions.size(); ++e) {
        const AuditEvent& ev = result.audit.collisions[e];
        if (ev.a == l.agent || ev.b == l.agent) collided_now = true;
      }
      for (size_t c = first_contact; c < world.contacts().size(); ++c)  // between samples too
        if (world.contacts()[c].a == l.agent || world.contacts()[c].b == l.agent) collided_now = true;
      for (size_t e = first_violation; e < result.audit.comfort_violations.size(); ++e) {
        const AuditEvent& ev = result.audit.comfort_violations[e];
        if (ev.a != l.agent && ev.b != l.agent) continue;
        // The pair's comfort distance, as the audit measured it (never the agent's own alone,
        // which made a violation a bonus when the other's was larger).
        penalty += static_cast<float>(opt.comfort_coef * pair_weight(l.agent, ev.a == l.agent ? ev.b : ev.a) *
                                      comfort_violation_depth(ev, comfort));
      }
      if (opt.ttc_coef > 0) penalty += static_cast<float>(opt.ttc_coef * contact_urgency(l.agent));
      if (collided_now) {
        p.collided = true;
        penalty += static_cast<float>(opt.collision_penalty);
      }
      if (opt.record_training) {
        p.obs.insert(p.obs.end(), raw.col(b).data(), raw.col(b).data() + dim);
        p.actions.push_back(act(0, b));
        p.actions.push_back(act(1, b));
        p.logp.push_back(logp(b));
        p.values.push_back(values(0, b));
        p.penalty.push_back(penalty);
        if (expert) {
          // In the policy's frame at the observed position, as the DemoBuffer turns the expert's.
          const Vec2 axis = frame_axis(spec, l.history.back().position, defs[static_cast<size_t>(l.agent)].goal);
          const Vec2 e = to_frame(clip_length(labels[static_cast<size_t>(b)], 1.0), axis);
          p.expert_actions.push_back(static_cast<float>(e.x));
          p.expert_actions.push_back(static_cast<float>(e.y));
        }
      }
      ++p.steps;
      l.history.push_back({task.start_time + (world.time() - l.entered_at), st.position});
      p.path.points.push_back({world.step_index(), world.time(), st.position, st.velocity});
      if (st.reached) {
        p.reached = true;
        p.time_to_goal = st.reach_time;
        p.end = EndKind::Goal;
        l.running = false;
      } else if (collided_now && opt.collision_terminal && !opt.collision_continues) {
        p.end = EndKind::Collision;
        l.running = false;
      } else {
        // The return ends here, the walk goes on (until the goal or the time limit).
        if (collided_now && opt.collision_terminal) p.cuts.push_back(p.steps - 1);
        if (world.time() >= limit - 1e-9 * dt) {
          p.end = EndKind::Timeout;
          l.running = false;
        }
      }
      if (!l.running && opt.record_training) {
        p.final_obs.resize(static_cast<size_t>(dim));
        observe(l, p.final_obs.data());
      }
    }
    enter_or_expire();
  }
  return result;
}

std::vector<TaskResult> run_tasks(const Scene& scene, const TrajectorySet& demos, std::span<const RolloutTask> tasks,
                                  const NavPolicy& policy, const RolloutOptions& options, std::uint64_t seed,
                                  int threads, ranks::Deliver to) {
  // Under MPI each rank runs a block of the tasks (task k keeps its own random stream),
  // and every rank (or rank 0) gets all results back in task order (sim/util/wire.h).
  auto run_block = [&](std::size_t begin, std::size_t end) {
    std::vector<TaskResult> results(end - begin);
    parallel_for(
        end - begin, threads, [&] { return NavPolicy(policy); },  // networks keep scratch buffers: a copy per thread
        [&](NavPolicy& local, size_t i) {
          nn::Rng rng(task_seed(seed, begin + i));
          results[i] = run_task(scene, demos, tasks[begin + i], local, options, rng);
        });
    return results;
  };
  return gather_in_order<TaskResult>(tasks.size(), run_block, to);
}

TrajectorySet paths_to_trajectories(std::span<const TaskResult> results, bool with_group) {
  TrajectorySet set;
  set.has_group = with_group;
  for (const TaskResult& r : results)
    for (const LearnedPath& p : r.paths) set.trajectories.push_back(p.path);
  std::stable_sort(set.trajectories.begin(), set.trajectories.end(), [](const auto& a, const auto& b) {
    return a.episode != b.episode ? a.episode < b.episode : a.agent < b.agent;
  });
  return set;
}

}  // namespace cg::learn
