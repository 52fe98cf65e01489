#pragma once
// A trained policy as a cg::Controller (sim/controller.h), so learned agents mix with
// ORCA, social force and replayed agents in one World through run_world / run_episode
// (e.g. scene agents with controller = "policy"). It remembers each agent's positions to
// build the same observation windows as training (learning/observation.h).
#include <cstdint>
#include <vector>

#include "learning/policy.h"
#include "sim/controller.h"

namespace cg::learn {

class PolicyController final : public Controller {
 public:
  /// samples = 0: the mean action; K > 0: the average of K samples per step from `seed`.
  /// Throws std::invalid_argument for a policy whose speed_headroom is not 1.
  explicit PolicyController(NavPolicy policy, int samples = 0, std::uint64_t seed = 0);
  /// Normalised actions for agents `ids` of `world` (called once per control step).
  void act(const World& world, std::span<const int> ids, std::span<Vec2> actions) override;

 private:
  NavPolicy policy_;
  int samples_;
  nn::Rng rng_;
  std::vector<std::vector<HistoryPoint>> history_;  ///< by agent id
  std::vector<int> last_step_;                      ///< by agent id: step of its last history point
  Eigen::MatrixXf raw_, normed_, act_, sample_;
};

}  // namespace cg::learn
