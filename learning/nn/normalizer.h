#pragma once
// Running mean/std normaliser per feature (Welford / Chan et al. parallel update), shared by
// the policy and the discriminator and updated on agent and expert data alike.
#include <string>

#include "learning/nn/checkpoint.h"
#include "learning/nn/core.h"

namespace cg::nn {

class RunningNorm {
 public:
  RunningNorm() = default;
  /// dim features; outputs clipped to [-clip, clip] (in standard deviations); eps added to
  /// the variance.
  explicit RunningNorm(Index dim, double clip = 10.0, double eps = 1e-8);
  Index dim() const { return mean_.size(); }
  /// Adds the columns of X (dim x B) to the statistics (exact in double, order-dependent
  /// only through rounding).
  template <class S>
  void update(const MatRef<S>& X);
  /// Y = clip((X - mean) / √(var + eps), ±clip), X, Y: dim x B. Before any update the
  /// statistics are mean 0, var 1.
  template <class S>
  void normalize(const MatRef<S>& X, Mat<S>& Y) const;
  double count() const { return count_; }
  const Eigen::VectorXd& mean() const { return mean_; }
  /// Population variance (M2 / count), 1 before any update.
  Eigen::VectorXd var() const;
  /// Stores/restores count, mean and M2 as "<prefix>.count|mean|m2" (and checks dim).
  void save(Checkpoint& ckpt, const std::string& prefix) const;
  void load(const Checkpoint& ckpt, const std::string& prefix, const std::string& path);

 private:
  double clip_ = 10.0, eps_ = 1e-8, count_ = 0.0;
  Eigen::VectorXd mean_, m2_;
};

}  // namespace cg::nn
