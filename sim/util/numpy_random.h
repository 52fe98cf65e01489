#pragma once
// numpy's legacy RandomState, reproduced bit for bit: MT19937 seeded with init_genrand
// (std::mt19937's integer seeding is the same algorithm) and random_sample()'s 53-bit
// mapping of two 32-bit draws to a double in [0, 1). Every scene generator draws through
// this type, never through std::uniform_real_distribution, whose output the C++ standard
// leaves to the implementation; so (scene, seed) gives the same agents on every build.
#include <cstdint>
#include <random>

namespace cg {

class NumpyRandom {
 public:
  /// np.random.seed(seed) for a seed in 0 .. 2^32 - 1 (numpy's own limit).
  explicit NumpyRandom(std::uint32_t seed) : mt_(seed) {}
  /// Seeded from a std::seed_seq (used for 64-bit seeds and per-generator streams).
  explicit NumpyRandom(std::seed_seq& seq) : mt_(seq) {}

  /// np.random.random(): ((a >> 5) * 2^26 + (b >> 6)) / 2^53, uniform in [0, 1).
  double random_sample() {
    const std::uint32_t a = static_cast<std::uint32_t>(mt_()) >> 5;
    const std::uint32_t b = static_cast<std::uint32_t>(mt_()) >> 6;
    return (a * 67108864.0 + b) / 9007199254740992.0;
  }
  /// An integer uniform in [lo, hi] (requires lo <= hi), as lo + floor(u * (hi - lo + 1)).
  int uniform_int(int lo, int hi) {
    const double span = static_cast<double>(hi) - lo + 1.0;
    const int k = static_cast<int>(random_sample() * span);
    return lo + (k > hi - lo ? hi - lo : k);
  }
  /// The raw 32-bit MT19937 output (numpy's randint(2**32) draw).
  std::uint32_t next_u32() { return static_cast<std::uint32_t>(mt_()); }

 private:
  std::mt19937 mt_;
};

}  // namespace cg
