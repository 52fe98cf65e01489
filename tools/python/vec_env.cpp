#include "tools/python/vec_env.h"

#include <algorithm>
#include <limits>
#include <stdexcept>
#include <string>

namespace cg::python {

WorkerPool::WorkerPool(int threads) {
  for (int k = 1; k < threads; ++k) workers_.emplace_back([this, k] { work(k); });
}

WorkerPool::~WorkerPool() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  start_.notify_all();
  for (auto& w : workers_) w.join();
}

void WorkerPool::run_share(int t) {
  const auto T = static_cast<std::size_t>(threads());
  for (std::size_t i = static_cast<std::size_t>(t); i < n_; i += T) {
    try {
      (*job_)(i);
    } catch (...) {
      errors_[i] = std::current_exception();  // slot i is this thread's alone
    }
  }
}

void WorkerPool::work(int t) {
  std::uint64_t seen = 0;
  while (true) {
    {
      std::unique_lock<std::mutex> lock(mutex_);
      start_.wait(lock, [&] { return stop_ || generation_ != seen; });
      if (stop_) return;
      seen = generation_;
    }
    run_share(t);
    std::lock_guard<std::mutex> lock(mutex_);
    if (--pending_ == 0) done_.notify_one();
  }
}

void WorkerPool::run(std::size_t n, const std::function<void(std::size_t)>& job) {
  errors_.assign(n, nullptr);
  n_ = n;
  job_ = &job;
  if (!workers_.empty()) {
    std::lock_guard<std::mutex> lock(mutex_);
    pending_ = static_cast<int>(workers_.size());
    ++generation_;
  }
  start_.notify_all();
  run_share(0);
  if (!workers_.empty()) {
    std::unique_lock<std::mutex> lock(mutex_);
    done_.wait(lock, [&] { return pending_ == 0; });
  }
  for (auto& e : errors_)
    if (e) std::rethrow_exception(e);
}

namespace {

/// Checks num_envs and threads (VecStepEnv's limits); the pool's thread count.
int pool_threads(int threads, int num_envs) {
  if (num_envs < 1 || num_envs > VecStepEnv::kMaxEnvs)
    throw std::invalid_argument("num_envs " + std::to_string(num_envs) + " is not allowed; expected 1.." +
                                std::to_string(VecStepEnv::kMaxEnvs));
  if (threads < 0 || threads > VecStepEnv::kMaxThreads)
    throw std::invalid_argument("threads " + std::to_string(threads) + " is not allowed; expected 0 (every core).." +
                                std::to_string(VecStepEnv::kMaxThreads));
  const int cores = std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  return std::min(threads > 0 ? threads : cores, num_envs);
}

}  // namespace

VecStepEnv::VecStepEnv(std::shared_ptr<const Scene> scene, const EnvConfig& config, int num_envs, std::uint64_t seed,
                       int threads)
    : pool_(pool_threads(threads, num_envs)) {
  for (int e = 0; e < num_envs; ++e) envs_.emplace_back(scene, config);
  outcomes_.resize(static_cast<std::size_t>(num_envs));
  reset(seed, nullptr);
}

std::uint64_t VecStepEnv::episode_seed(std::size_t e) const {
  return seed_ + e + static_cast<std::uint64_t>(episodes_done_[e]) * envs_.size();
}

void VecStepEnv::reset(std::uint64_t seed, float* obs) {
  seed_ = seed;
  episodes_done_.assign(envs_.size(), 0);
  const auto D = static_cast<std::size_t>(controlled()) * (envs_.front().started() ? obs_size() : 0);
  pool_.run(envs_.size(), [&](std::size_t e) {
    envs_[e].reset(episode_seed(e));
    if (obs != nullptr) envs_[e].observe(std::span<float>(obs + e * D, D));
  });
  for (const StepEnv& env : envs_)
    if (env.obs_shape() != envs_.front().obs_shape())
      throw std::invalid_argument("the environments' episodes give observations of different shapes (their agent "
                                  "counts differ); one VecEnv needs one shape");
}

void VecStepEnv::step(std::span<const Vec2> actions, const VecStepBuffers& out) {
  const auto c = static_cast<std::size_t>(controlled());
  const auto D = c * static_cast<std::size_t>(obs_size());
  if (actions.size() != envs_.size() * c)
    throw std::invalid_argument(std::to_string(actions.size()) + " actions for " + std::to_string(envs_.size()) +
                                " environments of " + std::to_string(c) + " controlled agents");
  for (const Vec2& a : actions)
    if (!is_finite(a)) throw std::invalid_argument("an action is not finite (NaN or infinity); actions are in [-1, 1]");
  pool_.run(envs_.size(), [&](std::size_t e) {
    StepEnv& env = envs_[e];
    StepOutcome& o = outcomes_[e];
    out.episode[e] = static_cast<std::int64_t>(env.seed());
    env.step(actions.subspan(e * c, c), o);
    for (std::size_t k = 0; k < c; ++k) out.rewards[e * c + k] = o.rewards[k];
    out.terminated[e] = o.terminated;
    out.truncated[e] = o.truncated;
    out.collisions[e] = static_cast<std::int32_t>(o.collisions.size() + o.contacts.size());
    out.comfort[e] = static_cast<std::int32_t>(o.comfort.size());
    if (o.terminated || o.truncated) {
      env.observe(std::span<float>(out.final_obs + e * D, D));
      ++episodes_done_[e];
      env.reset(episode_seed(e));
    }
    env.observe(std::span<float>(out.obs + e * D, D));
  });
}

}  // namespace cg::python
