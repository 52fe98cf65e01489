// Social-GAN on navigation test cases (navigate.h).
#include "learning/sgan/navigate.h"

#include <cassert>
#include <memory>

#include "learning/rollout.h"
#include "sim/controller.h"
#include "sim/util/errors.h"
#include "sim/world.h"

namespace cg::sgan {
namespace {

using MatF = Mat<float>;

/// The mean over o.samples noise draws of the predicted displacements, (2 steps) x n (m), of one
/// window whose pedestrian i walked through history[i] (obs_len positions, m, oldest first).
/// Sample k draws its noise from task_seed(stream, k).
MatF predict(Generator<float>& gen, const std::vector<std::vector<Vec2>>& history, Index steps, const NavOptions& o,
             std::uint64_t stream) {
  const SganDef& d = gen.def();
  const auto n = static_cast<Index>(history.size());
  MatF obs_rel = MatF::Zero(2 * d.obs_len, n), last_pos(2, n);  // displacements, 0 at the first step
  for (Index i = 0; i < n; ++i) {
    const std::vector<Vec2>& h = history[static_cast<size_t>(i)];
    assert(static_cast<int>(h.size()) == d.obs_len);
    for (int k = 1; k < d.obs_len; ++k) {
      obs_rel(2 * k, i) = static_cast<float>(h[k].x - h[k - 1].x);
      obs_rel(2 * k + 1, i) = static_cast<float>(h[k].y - h[k - 1].y);
    }
    last_pos.col(i) << static_cast<float>(h.back().x), static_cast<float>(h.back().y);
  }
  const SceneRanges scene{{0, n}};
  const MatF ctx = gen.encode(obs_rel, last_pos, scene);
  MatF z(d.noise, 1), h0, rel, mean = MatF::Zero(2 * steps, n);
  for (int k = 0; k < o.samples; ++k) {
    nn::Rng rng(learn::task_seed(stream, static_cast<std::uint64_t>(k)));
    for (Index r = 0; r < d.noise; ++r) z(r, 0) = static_cast<float>(rng.normal());
    initial_state<float>(ctx, z, scene, h0);
    gen.sample(h0, obs_rel.bottomRows(2), steps, rel);
    mean += rel;
  }
  return mean / static_cast<float>(o.samples);
}

/// The point of `t` at `step`, or nullptr.
const TrajectoryPoint* at_step(const AgentTrajectory& t, int step) {
  for (const TrajectoryPoint& p : t.points)
    if (p.step == step) return &p;
  return nullptr;
}

class RecedingHorizonController final : public Controller {
 public:
  RecedingHorizonController(const Generator<float>& gen, const AgentTrajectory& demo, const NavOptions& o)
      : gen_(gen), demo_(demo), options_(o) {}

  void act(const World& world, std::span<const int> ids, std::span<Vec2> actions) override {
    const int obs = gen_.def().obs_len, t = world.step_index();
    const auto& states = world.states();
    history_.resize(states.size());
    for (size_t k = 0; k < states.size(); ++k) {  // the last obs positions of every agent active throughout
      auto& h = history_[k];
      if (!states[k].active) {
        h.clear();
        continue;
      }
      h.push_back(states[k].position);
      if (static_cast<int>(h.size()) > obs) h.erase(h.begin());
    }
    const double dt = world.scene().time_step;
    for (size_t q = 0; q < ids.size(); ++q) {
      const int i = ids[q];
      const AgentDef& a = world.agents()[static_cast<size_t>(i)];
      const Vec2 here = states[static_cast<size_t>(i)].position;
      Vec2 step{};  // m to move this step
      if (static_cast<int>(history_[static_cast<size_t>(i)].size()) < obs) {
        // Filling the observation: toward the demonstration's next point (held at its end).
        const TrajectoryPoint* next = at_step(demo_, t + 1);
        step = (next ? next->position : demo_.points.back().position) - here;
      } else {
        std::vector<std::vector<Vec2>> window;
        Index me = 0;
        for (size_t k = 0; k < history_.size(); ++k) {
          if (static_cast<int>(history_[k].size()) < obs) continue;
          if (static_cast<int>(k) == i) me = static_cast<Index>(window.size());
          window.push_back(history_[k]);
        }
        const std::uint64_t stream =
            learn::task_seed(learn::task_seed(options_.seed, static_cast<std::uint64_t>(demo_.episode) * 4096 +
                                                                 static_cast<std::uint64_t>(demo_.agent)),
                             static_cast<std::uint64_t>(t));
        const MatF rel = predict(gen_, window, 1, options_, stream);
        step = {rel(0, me), rel(1, me)};
      }
      const double reach = a.v_pref * dt;  // m per step at v_pref; the World clips to the unit disc
      actions[q] = reach > 0.0 ? step / reach : Vec2{};
    }
  }

 private:
  Generator<float> gen_;
  const AgentTrajectory& demo_;
  NavOptions options_;
  std::vector<std::vector<Vec2>> history_;  // per agent id: positions at the last steps it was active
};

}  // namespace

EvalReport evaluate_open_loop(const Scene& scene, const TrajectorySet& test, const std::string& test_path,
                              const Generator<float>& generator, const NavOptions& o) {
  check_demo_time_step(scene, test, test_path);
  Generator<float> gen(generator);
  const int obs = gen.def().obs_len, pred = gen.def().pred_len;
  const double dt = scene.time_step, comfort = eval_agent_defaults(scene).comfort_distance;
  EvalReport report;
  report.algo = "social_gan_open_loop";
  for (int e : test.episodes()) {
    const std::vector<const AgentTrajectory*> episode = test.episode(e);
    std::vector<std::vector<Vec2>> window;
    for (const AgentTrajectory* a : episode) {
      std::vector<Vec2> h;
      for (int k = 0; k <= obs; ++k) {
        const TrajectoryPoint* p = at_step(*a, k);
        if (!p)
          throw InputError({test_path}, "episode " + std::to_string(e) + " agent " + std::to_string(a->agent) +
                                            " has no row at step " + std::to_string(k) + "; the open-loop protocol "
                                            "observes steps 0.." + std::to_string(obs - 1) + " and scores from step " +
                                            std::to_string(obs));
        if (k < obs) h.push_back(p->position);
      }
      window.push_back(std::move(h));
    }
    const MatF rel = predict(gen, window, pred, o, learn::task_seed(o.seed, static_cast<std::uint64_t>(e)));
    for (size_t j = 0; j < episode.size(); ++j) {
      const AgentTrajectory& demo = *episode[j];
      AgentTrajectory observed = demo, predicted = demo, truth = demo;
      observed.points.assign(demo.points.begin(), demo.points.begin() + obs);  // steps 0 .. obs-1 (checked above)
      predicted.points.clear();
      truth.points.clear();
      for (const TrajectoryPoint& p : demo.points)
        if (p.step >= obs && p.step < obs + pred) truth.points.push_back(p);
      Vec2 pos = window[j].back();
      double reach_time = -1;
      for (int k = 0; k < pred; ++k) {
        const Vec2 d{rel(2 * k, static_cast<Index>(j)), rel(2 * k + 1, static_cast<Index>(j))};
        pos += d;
        TrajectoryPoint p;
        p.step = obs + k;
        p.t = p.step * dt;
        p.position = pos;
        p.velocity = d / dt;
        predicted.points.push_back(p);
        if (reach_time < 0 && norm(pos - demo.goal) < demo.radius) reach_time = p.t;
      }
      std::vector<const AgentTrajectory*> others;
      for (size_t k = 0; k < episode.size(); ++k)
        if (k != j) others.push_back(episode[k]);
      const SeparationStats sep = separation(predicted, others, comfort);
      const Outcome outcome = classify_outcome(sep.collision_steps > 0, reach_time, scene.time_limit);
      report.items.push_back(score_rollout(e, demo.agent, predicted, truth, outcome, reach_time, others, comfort));
      observed.points.insert(observed.points.end(), predicted.points.begin(), predicted.points.end());
      report.rollouts.trajectories.push_back(std::move(observed));
    }
  }
  report.summary = summarize(report.items);
  return report;
}

ControllerFactory receding_horizon_factory(const Generator<float>& generator, const NavOptions& options) {
  return [generator, options](const Scene&, std::span<const AgentTrajectory* const> episode,
                              int agent) -> std::unique_ptr<Controller> {
    return std::make_unique<RecedingHorizonController>(generator, *episode[static_cast<size_t>(agent)], options);
  };
}

}  // namespace cg::sgan
