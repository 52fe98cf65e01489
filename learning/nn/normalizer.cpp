// RunningNorm of learning/nn/normalizer.h.
#include "learning/nn/normalizer.h"

#include <cmath>

#include "sim/util/errors.h"

namespace cg::nn {

RunningNorm::RunningNorm(Index dim, double clip, double eps)
    : clip_(clip), eps_(eps), mean_(Eigen::VectorXd::Zero(dim)), m2_(Eigen::VectorXd::Zero(dim)) {}

template <class S>
void RunningNorm::update(const MatRef<S>& X) {
  const Index n = X.cols();
  if (n == 0) return;
  const Eigen::MatrixXd x = X.template cast<double>();
  const Eigen::VectorXd batch_mean = x.rowwise().mean();
  const Eigen::VectorXd batch_m2 = (x.colwise() - batch_mean).rowwise().squaredNorm();
  // Chan et al. (1979): merge (count_, mean_, m2_) with the batch's (n, mean, M2).
  const double nb = static_cast<double>(n), total = count_ + nb;
  const Eigen::VectorXd delta = batch_mean - mean_;
  mean_ += delta * (nb / total);
  m2_ += batch_m2 + delta.cwiseProduct(delta) * (count_ * nb / total);
  count_ = total;
}

Eigen::VectorXd RunningNorm::var() const {
  if (count_ <= 0) return Eigen::VectorXd::Ones(mean_.size());
  return m2_ / count_;
}

template <class S>
void RunningNorm::normalize(const MatRef<S>& X, Mat<S>& Y) const {
  const Vec<S> mean = mean_.cast<S>();
  const Vec<S> inv_std = (var().array() + eps_).rsqrt().matrix().cast<S>();
  const S c = static_cast<S>(clip_);
  Y.resize(X.rows(), X.cols());
  Y.array() = ((X.colwise() - mean).array().colwise() * inv_std.array()).max(-c).min(c);
}

void RunningNorm::save(Checkpoint& ckpt, const std::string& prefix) const {
  ckpt.put(prefix + ".count", std::vector<double>{count_});
  ckpt.put(prefix + ".mean", std::vector<double>(mean_.data(), mean_.data() + mean_.size()));
  ckpt.put(prefix + ".m2", std::vector<double>(m2_.data(), m2_.data() + m2_.size()));
  ckpt.put(prefix + ".clip_eps", std::vector<double>{clip_, eps_});
}

void RunningNorm::load(const Checkpoint& ckpt, const std::string& prefix, const std::string& path) {
  Vec<double> count, mean, m2, ce;
  read_array(ckpt, prefix + ".count", 1, count, path);
  read_array(ckpt, prefix + ".mean", dim(), mean, path);
  read_array(ckpt, prefix + ".m2", dim(), m2, path);
  read_array(ckpt, prefix + ".clip_eps", 2, ce, path);
  if (count(0) < 0 || (m2.array() < 0).any() || ce(0) <= 0 || ce(1) < 0)
    throw InputError({path, 0, 0}, "normaliser '" + prefix + "' has a negative count, variance, clip or eps");
  count_ = count(0);
  mean_ = mean;
  m2_ = m2;
  clip_ = ce(0);
  eps_ = ce(1);
}

template void RunningNorm::update<float>(const MatRef<float>&);
template void RunningNorm::update<double>(const MatRef<double>&);
template void RunningNorm::normalize<float>(const MatRef<float>&, Mat<float>&) const;
template void RunningNorm::normalize<double>(const MatRef<double>&, Mat<double>&) const;

}  // namespace cg::nn
