#include "learning/policy_controller.h"

#include <stdexcept>

#include "learning/rollout.h"
#include "sim/world.h"

namespace cg::learn {

PolicyController::PolicyController(NavPolicy policy, int samples, std::uint64_t seed)
    : policy_(std::move(policy)), samples_(samples), rng_(seed) {
  // The World scales actions by the scene agents' own v_pref, which this controller cannot raise.
  if (policy_.spec().speed_headroom != 1.0)
    throw std::invalid_argument("PolicyController: a policy with speed_headroom " +
                                shortest_text(policy_.spec().speed_headroom) +
                                " needs its agents' top speed raised; run it with run_task (learning/rollout.h)");
}

void PolicyController::act(const World& world, std::span<const int> ids, std::span<Vec2> actions) {
  const int n = world.num_agents();
  if (static_cast<int>(history_.size()) < n) {
    history_.resize(static_cast<size_t>(n));
    last_step_.resize(static_cast<size_t>(n), -1);
  }
  const int dim = policy_.spec().dim();
  const auto B = static_cast<Eigen::Index>(ids.size());
  raw_.resize(dim, B);
  for (Eigen::Index b = 0; b < B; ++b) {
    const int a = ids[static_cast<size_t>(b)];
    auto& h = history_[static_cast<size_t>(a)];
    if (last_step_[static_cast<size_t>(a)] != world.step_index()) {
      h.push_back({world.time(), world.states()[static_cast<size_t>(a)].position});
      last_step_[static_cast<size_t>(a)] = world.step_index();
    }
    observe_agent(world, a, h, policy_.spec(), raw_.col(b).data());
  }
  policy_.normalize(raw_, normed_);
  auto& net = policy_.net();
  const Eigen::MatrixXf mean = net.mean(normed_);
  if (samples_ <= 0) {
    act_ = mean;
  } else {
    act_ = Eigen::MatrixXf::Zero(2, B);
    for (int s = 0; s < samples_; ++s) {
      net.sample(mean, rng_, sample_);
      act_ += sample_;
    }
    act_ /= static_cast<float>(samples_);
  }
  for (Eigen::Index b = 0; b < B; ++b) {
    const int a = ids[static_cast<size_t>(b)];
    const AgentDef& d = world.agents()[static_cast<size_t>(a)];
    actions[static_cast<size_t>(b)] = world_action_at(policy_.spec(), {act_(0, b), act_(1, b)},
                                                      history_[static_cast<size_t>(a)].back().position, d.goal,
                                                      d.v_pref, world.scene().time_step);
  }
}

}  // namespace cg::learn
