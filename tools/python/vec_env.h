#pragma once
// Many StepEnvs stepped together on a few C++ threads, with Gymnasium's vector-env
// auto-reset: an environment whose episode ends starts its next one within the same step,
// and the observation returned for it is the new episode's first (the last one is kept
// apart as the final observation). Environment i runs the scene seeds seed + i,
// seed + i + E, seed + i + 2E, ... (E environments), so E environments together cover the
// seeds seed, seed + 1, ... as `crowdgail expert --seed S` does. Which thread steps which
// environment never changes a result.
#include <condition_variable>
#include <cstdint>
#include <exception>
#include <functional>
#include <memory>
#include <mutex>
#include <span>
#include <thread>
#include <vector>

#include "tools/python/step_env.h"

namespace cg::python {

/// Runs job(i) for every i in [0, n) on `threads` (>= 1) threads kept between calls (the caller's
/// thread is one of them); thread t takes i = t, t + T, ... The first exception (lowest i)
/// is rethrown.
class WorkerPool {
 public:
  explicit WorkerPool(int threads);
  ~WorkerPool();
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;
  int threads() const { return static_cast<int>(workers_.size()) + 1; }
  void run(std::size_t n, const std::function<void(std::size_t)>& job);

 private:
  void work(int t);
  void run_share(int t);
  std::vector<std::thread> workers_;
  std::mutex mutex_;
  std::condition_variable start_, done_;
  std::uint64_t generation_ = 0;
  int pending_ = 0;
  bool stop_ = false;
  std::size_t n_ = 0;
  const std::function<void(std::size_t)>* job_ = nullptr;
  std::vector<std::exception_ptr> errors_;
};

/// What one vector step wrote, per environment e (c controlled agents, D floats each).
struct VecStepBuffers {
  float* obs = nullptr;                ///< E x c x D: after the step (the new episode's first where it ended).
  float* final_obs = nullptr;          ///< E x c x D: the ended episode's last observation (where it ended).
  double* rewards = nullptr;           ///< E x c
  bool* terminated = nullptr;          ///< E
  bool* truncated = nullptr;           ///< E
  std::int64_t* episode = nullptr;     ///< E: the episode the step was taken in.
  std::int32_t* collisions = nullptr;  ///< E: audit collisions + World contacts of the step.
  std::int32_t* comfort = nullptr;     ///< E: audit comfort violations of the step.
};

class VecStepEnv {
 public:
  static constexpr int kMaxEnvs = 65536;   ///< environments in one VecEnv (docs/reliability.md, "Limits").
  static constexpr int kMaxThreads = 256;  ///< as the CLI's --threads.
  /// threads = 0: every core; num_envs in 1..kMaxEnvs, threads in 0..kMaxThreads, else
  /// std::invalid_argument.
  VecStepEnv(std::shared_ptr<const Scene> scene, const EnvConfig& config, int num_envs, std::uint64_t seed,
             int threads);
  int num_envs() const { return static_cast<int>(envs_.size()); }
  int controlled() const { return static_cast<int>(envs_.front().config().controlled.size()); }
  int obs_size() const { return envs_.front().obs_size(); }
  const std::vector<int>& obs_shape() const { return envs_.front().obs_shape(); }
  int threads() const { return pool_.threads(); }
  const StepEnv& env(int e) const { return envs_.at(static_cast<std::size_t>(e)); }

  /// Restarts every environment (environment i at seed + i, then as above); writes E x c x D.
  void reset(std::uint64_t seed, float* obs);
  /// actions: E x c normalised velocities (row-major). Throws before stepping anything when
  /// an action is not finite.
  void step(std::span<const Vec2> actions, const VecStepBuffers& out);

 private:
  std::vector<StepEnv> envs_;
  std::vector<StepOutcome> outcomes_;
  std::vector<std::int64_t> episodes_done_;  ///< per environment: episodes it has finished
  std::uint64_t seed_ = 0;
  WorkerPool pool_;
  std::uint64_t episode_seed(std::size_t e) const;
};

}  // namespace cg::python
