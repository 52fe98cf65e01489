// Adam and gradient clipping of learning/nn/optim.h.
#include "learning/nn/optim.h"

#include <cmath>

#include "sim/util/errors.h"

namespace cg::nn {

template <class S>
Adam<S>::Adam(Index size, const AdamConfig& cfg) : cfg_(cfg) {
  m_.setZero(size);
  v_.setZero(size);
}

template <class S>
void Adam<S>::step(Eigen::Ref<Vec<S>> params, const Eigen::Ref<const Vec<S>>& grads) {
  ++t_;
  const S b1 = static_cast<S>(cfg_.beta1), b2 = static_cast<S>(cfg_.beta2);
  // Bias corrections in double, as PyTorch computes them in Python floats.
  const double bc1 = 1.0 - std::pow(cfg_.beta1, static_cast<double>(t_));
  const double bc2 = 1.0 - std::pow(cfg_.beta2, static_cast<double>(t_));
  const S step_size = static_cast<S>(cfg_.lr / bc1);
  const S bc2_sqrt = static_cast<S>(std::sqrt(bc2));
  const S eps = static_cast<S>(cfg_.eps);
  m_.array() = b1 * m_.array() + (S(1) - b1) * grads.array();
  v_.array() = b2 * v_.array() + (S(1) - b2) * grads.array().square();
  params.array() -= step_size * m_.array() / (v_.array().sqrt() / bc2_sqrt + eps);
}

template <class S>
void Adam<S>::save(Checkpoint& ckpt, const std::string& prefix) const {
  ckpt.put(prefix + ".m", m_);
  ckpt.put(prefix + ".v", v_);
  ckpt.put(prefix + ".t", std::vector<double>{static_cast<double>(t_)});
}

template <class S>
void Adam<S>::load(const Checkpoint& ckpt, const std::string& prefix, const std::string& path) {
  Vec<S> m, v;
  Vec<double> t;
  read_array(ckpt, prefix + ".m", m_.size(), m, path);
  read_array(ckpt, prefix + ".v", v_.size(), v, path);
  read_array(ckpt, prefix + ".t", 1, t, path);
  if (t(0) < 0 || t(0) != std::floor(t(0)))
    throw InputError({path, 0, 0}, "array '" + prefix + ".t' must hold a step count >= 0");
  m_ = m;
  v_ = v;
  t_ = static_cast<long>(t(0));
}

template class Adam<float>;
template class Adam<double>;

}  // namespace cg::nn
