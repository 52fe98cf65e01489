#pragma once
// A work queue over [0, n) on a few threads, for jobs whose results are written by index
// (rollouts, evaluation windows): results then do not depend on the thread count.
#include <algorithm>
#include <atomic>
#include <cstddef>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

namespace cg {

/// Runs body(state, i) for every i in [0, n) on min(threads, n) threads (on the calling
/// thread when that is 1). Each thread first builds its own `state` with make_state()
/// (e.g. a copy of a network with scratch buffers). Items are handed out in increasing
/// order. The first exception thrown by any item is rethrown once every thread has stopped.
template <class MakeState, class Body>
void parallel_for(std::size_t n, int threads, MakeState make_state, Body body) {
  std::atomic<std::size_t> next{0};
  std::exception_ptr error;
  std::mutex error_mutex;
  auto worker = [&] {
    auto state = make_state();
    while (true) {
      const std::size_t i = next.fetch_add(1);
      if (i >= n) break;
      try {
        body(state, i);
      } catch (...) {
        std::lock_guard<std::mutex> lock(error_mutex);
        if (!error) error = std::current_exception();
      }
    }
  };
  const int t = n == 0 ? 1 : static_cast<int>(std::min<std::size_t>(static_cast<std::size_t>(std::max(1, threads)), n));
  if (t == 1) {
    worker();
  } else {
    std::vector<std::thread> pool;
    for (int k = 0; k < t; ++k) pool.emplace_back(worker);
    for (auto& th : pool) th.join();
  }
  if (error) std::rethrow_exception(error);
}

}  // namespace cg
