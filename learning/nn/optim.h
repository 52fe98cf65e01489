#pragma once
// Optimisation on a model's flat parameter vector: Adam (Kingma & Ba 2015, with PyTorch's
// defaults and update order) and global gradient-norm clipping.
#include <cmath>
#include <string>

#include "learning/nn/checkpoint.h"
#include "learning/nn/core.h"

namespace cg::nn {

struct AdamConfig {
  double lr = 3e-4;      ///< step size
  double beta1 = 0.9;    ///< first-moment decay
  double beta2 = 0.999;  ///< second-moment decay
  double eps = 1e-8;     ///< added to √v̂
};

/// Adam exactly as torch.optim.Adam (no weight decay, no amsgrad):
///   m ← β1 m + (1-β1) g,  v ← β2 v + (1-β2) g²,
///   θ ← θ - (lr / (1-β1^t)) · m / (√v / √(1-β2^t) + ε).
template <class S>
class Adam {
 public:
  Adam() = default;
  Adam(Index size, const AdamConfig& cfg = {});
  void step(Eigen::Ref<Vec<S>> params, const Eigen::Ref<const Vec<S>>& grads);
  AdamConfig& config() { return cfg_; }
  long steps() const { return t_; }
  const Vec<S>& m() const { return m_; }
  const Vec<S>& v() const { return v_; }
  /// Stores/restores m, v and t as arrays "<prefix>.m", "<prefix>.v", "<prefix>.t".
  void save(Checkpoint& ckpt, const std::string& prefix) const;
  void load(const Checkpoint& ckpt, const std::string& prefix, const std::string& path);

 private:
  AdamConfig cfg_;
  Vec<S> m_, v_;
  long t_ = 0;
};

/// Scales `grads` so that ‖grads‖₂ ≤ max_norm (as torch.nn.utils.clip_grad_norm_: factor
/// max_norm / (‖g‖ + 1e-6) when below 1). Returns the norm before clipping.
/// Defined here, not instantiated in optim.cpp: clang 14 mangles the Eigen::Ref default
/// stride argument differently across translation units (an undefined reference at link).
template <class S>
double clip_grad_norm(Eigen::Ref<Vec<S>> grads, double max_norm) {
  const double norm = std::sqrt(grads.template cast<double>().squaredNorm());
  const double coef = max_norm / (norm + 1e-6);
  if (coef < 1.0) grads *= static_cast<S>(coef);
  return norm;
}

}  // namespace cg::nn
