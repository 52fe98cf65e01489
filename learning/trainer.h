#pragma once
// Training (Algorithm 1 of the paper): roll the policy out in the Box2D simulator from
// every demonstration's start, update the discriminator on policy vs expert
// (observation, action) pairs (Eq. 4.1), turn it into rewards, estimate advantages with
// GAE, and improve the policy with PPO-clip (Eq. 4.2) or TRPO. `bc` and the optional
// warm start fit the policy to the Sequential DemoBuffer by maximum likelihood. The steps
// of an iteration are the functions of learning/gail/ (docs/learning.md lists them).
//
// MODEL_DIR holds: config.toml (the resolved configuration), model.ckpt (the policy),
// state.ckpt (optimisers, discriminator, counters: what --resume needs), train_log.csv.
#include <atomic>
#include <functional>
#include <memory>
#include <stdexcept>
#include <string>

#include "learning/config.h"
#include "learning/policy.h"
#include "sim/scene.h"
#include "sim/trajectory.h"

namespace cg::learn {

struct TrainRequest {
  std::string scene_path;
  std::string demos_path;
  /// scene_path's scene and demos_path's trajectories when the caller has read them already
  /// (`crowdgail train` does, to choose its defaults); null: train() reads the file.
  std::shared_ptr<const Scene> scene;
  std::shared_ptr<const TrajectorySet> demos;
  std::string out_dir;
  TrainConfig config;
  int threads = 1;
  bool resume = false;       ///< continue from out_dir/state.ckpt (its config.toml wins).
  long steps_override = -1;  ///< >= 0: total env steps (also extends a resumed run).
  bool progress = true;      ///< live progress line on stderr.
  /// Test hook: called after each iteration's updates, before its finiteness check
  /// (tests inject a NaN here). Null in normal use.
  std::function<void(int iteration, NavPolicy& policy)> after_update;
};

/// A run that produced a NaN or an infinity. Training stops at once; MODEL_DIR keeps the
/// last checkpoint written before (every checkpoint holds finite numbers only).
struct TrainingDiverged : std::runtime_error {
  TrainingDiverged(int iteration, const std::string& quantity, const std::string& message)
      : std::runtime_error(message), iteration(iteration), quantity(quantity) {}
  int iteration;         ///< 1-based: the iteration whose step produced it.
  std::string quantity;  ///< e.g. "policy parameters", "value loss".
};

struct TrainSummary {
  int iterations = 0;
  long env_steps = 0;
  double wall_seconds = 0;
  double last_success_rate = 0;  ///< of the last iteration's (stochastic) rollouts.
  bool interrupted = false;
};

/// Set by a SIGINT handler: training saves a checkpoint after the current iteration and
/// returns with `interrupted` set.
std::atomic<bool>& interrupt_flag();

/// Runs a whole training job; throws InputError for bad inputs, TrainingDiverged when a
/// quantity stops being finite.
TrainSummary train(const TrainRequest& request);

}  // namespace cg::learn
