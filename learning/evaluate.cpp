#include "learning/evaluate.h"

#include <vector>

#include "sim/eval/metrics.h"
#include "sim/util/ranks.h"

namespace cg::learn {

PolicyEval evaluate_policy(const Scene& scene, const TrajectorySet& demos, const std::string& demos_path,
                           const NavPolicy& policy, const PolicyEvalOptions& options) {
  check_demo_time_step(scene, demos, demos_path);
  const auto tasks = make_tasks(demos, options.joint);
  RolloutOptions ro;
  ro.record_training = false;
  ro.mode = options.rollouts > 0 ? RolloutOptions::Mode::AverageSamples : RolloutOptions::Mode::Mean;
  ro.samples = options.rollouts;
  PolicyEval out;
  out.results = run_tasks(scene, demos, tasks, policy, ro, options.seed, options.threads, ranks::Deliver::Root);
  if (!ranks::is_root()) return out;
  EvalReport& report = out.report;
  report.algo = to_string(policy.algo());
  report.rollouts = paths_to_trajectories(out.results, demos.has_group);
  for (size_t k = 0; k < tasks.size(); ++k) {
    const auto episode = demos.episode(tasks[k].episode);
    const auto defs = demo_agent_defs(scene, episode, demos.end_step(tasks[k].episode));
    const TaskResult& r = out.results[k];
    for (const LearnedPath& p : r.paths) {
      // Company: the other learned agents of a joint run, else the replayed recordings.
      std::vector<const AgentTrajectory*> others;
      for (const LearnedPath& q : r.paths)
        if (q.agent != p.agent) others.push_back(&q.path);
      for (const AgentTrajectory* tr : episode) {
        bool learned = false;
        for (const LearnedPath& q : r.paths) learned = learned || q.agent == tr->agent;
        if (!learned) others.push_back(tr);
      }
      const Outcome outcome = classify_outcome(p.collided, p.time_to_goal, scene.time_limit);
      report.items.push_back(score_rollout(p.episode, p.agent, p.path, *episode[static_cast<size_t>(p.agent)], outcome,
                                           p.time_to_goal, others,
                                           defs[static_cast<size_t>(p.agent)].comfort_distance));
    }
  }
  report.summary = summarize(report.items);
  return out;
}

}  // namespace cg::learn
