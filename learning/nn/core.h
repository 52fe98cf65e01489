#pragma once
// Shared vocabulary of the neural-network core: matrix types, the flat parameter layout
// and the deterministic random number generator.
//
// Conventions used by every file in learning/nn:
//  - A batch is a column-major matrix `features x B`: one column per sample.
//  - Every model keeps ALL its parameters in one flat vector `params()` and their
//    gradients in a second vector `grads()` of the same length. Layers hold views
//    (pointer + offset) into both; Adam, clipping, checkpoints and TRPO's conjugate
//    gradient act on the flat vectors.
//  - Backward passes ACCUMULATE into the gradient vector (call zero_grad() first).
//  - The scalar is a template parameter: float for training and inference (speed),
//    double for gradient checks (precision). Both are instantiated in the .cpp files.
#include <Eigen/Core>
#include <cstdint>
#include <random>

namespace cg::nn {

using Index = Eigen::Index;
template <class S>
using Mat = Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>;  // column-major
template <class S>
using Vec = Eigen::Matrix<S, Eigen::Dynamic, 1>;
template <class S>
using Row = Eigen::Matrix<S, 1, Eigen::Dynamic>;
template <class S>
using MatMap = Eigen::Map<Mat<S>>;
template <class S>
using CMatMap = Eigen::Map<const Mat<S>>;
template <class S>
using VecMap = Eigen::Map<Vec<S>>;
template <class S>
using CVecMap = Eigen::Map<const Vec<S>>;
/// Read-only view of a batch (any column-major block, e.g. obs.middleRows(...)).
template <class S>
using MatRef = Eigen::Ref<const Mat<S>>;
template <class S>
using RowRef = Eigen::Ref<const Row<S>>;

/// Hands out consecutive slices of a model's flat parameter vector while the model is
/// being built; `size` is the total once every layer has taken its slice.
struct ParamLayout {
  Index size = 0;
  Index take(Index n) {
    const Index offset = size;
    size += n;
    return offset;
  }
};

/// Deterministic RNG: std::mt19937_64 (fully specified by the standard) with our own
/// uniform and Box-Muller normal samplers, so a seed gives the same numbers with every
/// standard library (std::normal_distribution's output is implementation-defined).
class Rng {
 public:
  explicit Rng(std::uint64_t seed = 0) : engine_(seed) {}
  /// Uniform in [0, 1) with 53 random bits.
  double uniform() { return static_cast<double>(engine_() >> 11) * 0x1.0p-53; }
  /// Standard normal N(0, 1) (Box-Muller, both outputs used).
  double normal();
  std::mt19937_64& engine() { return engine_; }

 private:
  std::mt19937_64 engine_;
  double spare_ = 0.0;
  bool has_spare_ = false;
};

}  // namespace cg::nn
