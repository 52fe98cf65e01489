#include "learning/demo_buffer.h"

#include <algorithm>
#include <map>
#include <memory>

#include "sim/eval/baselines.h"
#include "sim/eval/goal_protocol.h"

namespace cg::learn {

std::vector<OtherAgent> others_at(const std::vector<const AgentTrajectory*>& episode, int end_step, int self, int step,
                                  const DemoAgentLookup& info) {
  std::vector<OtherAgent> out;
  out.reserve(episode.size());
  for (const AgentTrajectory* tr : episode) {
    if (tr->agent == self || tr->points.empty()) continue;
    // Points are sorted by step: the last point at or before `step`.
    auto it = std::upper_bound(tr->points.begin(), tr->points.end(), step,
                               [](int s, const TrajectoryPoint& p) { return s < p.step; });
    if (it == tr->points.begin()) continue;  // not yet present
    // Past its last point an agent has left, unless the recording stopped with it still there:
    // then it stands where it ended (as on_goal = "stop" leaves it).
    const Lifetime life = recorded_lifetime(*tr, end_step);
    if (life.exit_step >= 0 && step > life.exit_step) continue;
    const TrajectoryPoint& p = *std::prev(it);
    out.push_back({p.position, p.step == step ? p.velocity : Vec2{}, info(tr->episode, tr->agent).visible, tr->radius});
  }
  return out;
}

bool recorded_people(const Scene& scene, const TrajectorySet& demos) {
  for (int ep : demos.episodes()) {
    bool from_scene = false;
    demo_agent_defs(scene, demos.episode(ep), demos.end_step(ep), &from_scene);
    if (from_scene) return false;
  }
  return true;
}

DemoAgentLookup demo_agent_lookup(const Scene& scene, const TrajectorySet& demos) {
  const bool people = recorded_people(scene, demos);
  auto info = std::make_shared<std::map<std::pair<int, int>, DemoAgentInfo>>();
  for (int ep : demos.episodes()) {
    const auto trajs = demos.episode(ep);
    const auto defs = demo_agent_defs(scene, trajs, demos.end_step(ep));
    for (size_t i = 0; i < defs.size(); ++i)
      (*info)[{ep, defs[i].id}] = {people ? recorded_v_pref(*trajs[i]) : defs[i].v_pref, defs[i].visible};
  }
  return [info](int ep, int agent) {
    auto it = info->find({ep, agent});
    return it == info->end() ? DemoAgentInfo{} : it->second;
  };
}

SequentialDemoBuffer::SequentialDemoBuffer(const TrajectorySet& demos, const ObsSpec& spec, const DemoAgentLookup& info)
    : spec_(spec) {
  // A trajectory ends where the agent first reaches its goal (within its radius): what it
  // does after that (standing, or CrowdNav's "continue") is not navigation to imitate.
  auto used_points = [](const AgentTrajectory& tr) {
    for (size_t k = 0; k < tr.points.size(); ++k)
      if (norm(tr.points[k].position - tr.goal) < tr.radius) return k + 1;
    return tr.points.size();
  };
  int total = 0;
  for (const auto& tr : demos.trajectories) total += std::max(0, static_cast<int>(used_points(tr)) - 1);
  obs_.resize(spec.dim(), total);
  actions_.resize(2, total);
  reaches_goal_.assign(static_cast<size_t>(total), 0);
  int col = 0;
  std::vector<float> o(static_cast<size_t>(spec.dim()));
  std::vector<HistoryPoint> history;
  for (int ep : demos.episodes()) {
    const auto episode = demos.episode(ep);
    const int end_step = demos.end_step(ep);
    for (const AgentTrajectory* tr : episode) {
      const std::vector<TrajectoryPoint> pts(tr->points.begin(),
                                             tr->points.begin() + static_cast<long>(used_points(*tr)));
      if (pts.size() < 2) continue;
      const double v_pref = info(tr->episode, tr->agent).v_pref;
      const double vp = v_pref * spec.speed_headroom;  // m/s: the action unit
      history.clear();
      for (size_t k = 0; k + 1 < pts.size(); ++k) {
        // The policy's clock starts when the agent enters (its first row), as in the rollouts
        // (run_task) and the goal protocol: a recording's file time would tell a pedestrian who
        // enters at 300 s that it has walked for 300 s.
        history.push_back({pts[k].t - pts.front().t, pts[k].position});
        observe(spec, history, tr->goal, others_at(episode, end_step, tr->agent, pts[k].step, info), o,
                {pts[k].velocity, tr->radius, {}, v_pref});
        obs_.col(col) = Eigen::Map<const Eigen::VectorXf>(o.data(), spec.dim());
        const double dt = pts[k + 1].t - pts[k].t;
        const Vec2 a = dt > 0 && vp > 0 ? (pts[k + 1].position - pts[k].position) / (dt * vp) : Vec2{};
        // In the policy's frame (the goal frame turns it like the observation); a residual
        // policy's target is the correction to its straight-line reference.
        const Vec2 axis = frame_axis(spec, pts[k].position, tr->goal);
        const Vec2 ref = residual_reference(spec, pts[k].position, tr->goal, v_pref, dt, axis);
        Vec2 clipped = to_frame(clip_length(a, 1.0), axis) - ref;
        if (spec.residual_steer) world_action(spec, clipped, ref, axis, &clipped);  // the part the policy can apply
        actions_(0, col) = static_cast<float>(clipped.x);
        actions_(1, col) = static_cast<float>(clipped.y);
        ++col;
      }
      if (norm(pts.back().position - tr->goal) < tr->radius) {
        reaches_goal_[static_cast<size_t>(col - 1)] = 1;
        ++goal_endings_;
      }
    }
  }
}

void SequentialDemoBuffer::add_mirrored() {
  const Eigen::Index n = obs_.cols();
  obs_.conservativeResize(Eigen::NoChange, 2 * n);
  actions_.conservativeResize(Eigen::NoChange, 2 * n);
  for (Eigen::Index k = 0; k < n; ++k) {
    obs_.col(n + k) = obs_.col(k);
    mirror_observation(spec_, std::span<float>(obs_.col(n + k).data(), static_cast<size_t>(obs_.rows())));
    actions_(0, n + k) = actions_(0, k);
    actions_(1, n + k) = -actions_(1, k);
  }
  const std::vector<std::uint8_t> ends = reaches_goal_;
  reaches_goal_.insert(reaches_goal_.end(), ends.begin(), ends.end());
  goal_endings_ *= 2;
}

void SequentialDemoBuffer::sample(std::mt19937_64& rng, int batch, Eigen::MatrixXf& obs, Eigen::MatrixXf& act) const {
  obs.resize(obs_.rows(), batch);
  act.resize(2, batch);
  const std::uint64_t n = static_cast<std::uint64_t>(size());
  for (int b = 0; b < batch; ++b) {
    // rng() % n: deterministic across standard libraries (unlike uniform_int_distribution).
    const auto i = static_cast<Eigen::Index>(rng() % n);
    obs.col(b) = obs_.col(i);
    act.col(b) = actions_.col(i);
  }
}

}  // namespace cg::learn
