// Losses and the diagonal Gaussian of learning/nn/losses.h.
#include "learning/nn/losses.h"

#include <algorithm>
#include <cassert>
#include <cmath>

namespace cg::nn {

namespace {
constexpr double kLog2Pi = 1.83787706640934548356;  // log(2π)
}  // namespace

template <class S>
void gaussian_log_prob(const MatRef<S>& mu, const VecRef<S>& log_std, const MatRef<S>& a, Row<S>& logp) {
  // Action dimension outer, batch inner: σ_k is computed once and nothing is allocated.
  const Index A = mu.rows(), B = mu.cols();
  const S constant = -log_std.sum() - S(0.5 * kLog2Pi * static_cast<double>(A));
  logp.setZero(B);
  for (Index k = 0; k < A; ++k) {
    const S inv_std = std::exp(-log_std(k));
    for (Index b = 0; b < B; ++b) {
      const S z = (a(k, b) - mu(k, b)) * inv_std;
      logp(b) += z * z;
    }
  }
  for (Index b = 0; b < B; ++b) logp(b) = S(-0.5) * logp(b) + constant;
}

template <class S>
void gaussian_log_prob_backward(const MatRef<S>& mu, const VecRef<S>& log_std, const MatRef<S>& a,
                                const RowRef<S>& dlogp, Mat<S>& dmu, Eigen::Ref<Vec<S>> dlog_std) {
  // d logp/dμ_k = (a_k - μ_k)/σ_k²;  d logp/dlog σ_k = ((a_k - μ_k)/σ_k)² - 1.
  const Index A = mu.rows(), B = mu.cols();
  dmu.resize(A, B);
  for (Index k = 0; k < A; ++k) {
    const S inv_var = std::exp(S(-2) * log_std(k));
    S dls = 0;
    for (Index b = 0; b < B; ++b) {
      const S diff = a(k, b) - mu(k, b);
      dmu(k, b) = dlogp(b) * diff * inv_var;
      dls += dlogp(b) * (diff * diff * inv_var - S(1));
    }
    dlog_std(k) += dls;
  }
}

template <class S>
S gaussian_entropy(const VecRef<S>& log_std) {
  return log_std.sum() + S(0.5 * static_cast<double>(log_std.size()) * (1.0 + kLog2Pi));
}

template <class S>
void gaussian_sample(const MatRef<S>& mu, const VecRef<S>& log_std, Rng& rng, Mat<S>& a) {
  const Vec<S> std = log_std.array().exp();
  a.resize(mu.rows(), mu.cols());
  for (Index b = 0; b < mu.cols(); ++b)
    for (Index k = 0; k < mu.rows(); ++k) a(k, b) = mu(k, b) + std(k) * static_cast<S>(rng.normal());
}

template <class S>
void gaussian_kl(const MatRef<S>& mu_old, const VecRef<S>& log_std_old, const MatRef<S>& mu_new,
                 const VecRef<S>& log_std_new, Row<S>& kl) {
  const Index A = mu_old.rows();
  const Vec<S> var_old = (S(2) * log_std_old.array()).exp();
  const Vec<S> inv2var_new = S(0.5) * (S(-2) * log_std_new.array()).exp();
  const S constant = (log_std_new - log_std_old).sum() - S(0.5) * static_cast<S>(A);
  kl.resize(mu_old.cols());
  for (Index b = 0; b < mu_old.cols(); ++b) {
    S s = constant;
    for (Index k = 0; k < A; ++k) {
      const S d = mu_old(k, b) - mu_new(k, b);
      s += (var_old(k) + d * d) * inv2var_new(k);
    }
    kl(b) = s;
  }
}

template <class S>
S ppo_clip_loss(const RowRef<S>& logp, const RowRef<S>& logp_old, const RowRef<S>& adv, S clip_eps, Row<S>& dlogp,
                double* clip_fraction) {
  const Index B = logp.size();
  const S inv_b = S(1) / static_cast<S>(B);
  dlogp.resize(B);
  S total = 0;
  Index clipped = 0;
  for (Index b = 0; b < B; ++b) {
    const S r = std::exp(logp(b) - logp_old(b));
    const S rc = std::clamp(r, S(1) - clip_eps, S(1) + clip_eps);
    const S unclipped_obj = r * adv(b), clipped_obj = rc * adv(b);
    // min(rA, clip(r)A): the clipped branch has zero gradient in r.
    if (unclipped_obj <= clipped_obj) {
      total += unclipped_obj;
      dlogp(b) = -inv_b * unclipped_obj;  // d(rA)/dlogp = rA
    } else {
      total += clipped_obj;
      dlogp(b) = 0;
    }
    if (r < S(1) - clip_eps || r > S(1) + clip_eps) ++clipped;
  }
  if (clip_fraction) *clip_fraction = static_cast<double>(clipped) / static_cast<double>(B);
  return -total * inv_b;
}

template <class S>
S surrogate_loss(const RowRef<S>& logp, const RowRef<S>& logp_old, const RowRef<S>& adv, Row<S>& dlogp) {
  const Index B = logp.size();
  const S inv_b = S(1) / static_cast<S>(B);
  dlogp.resize(B);
  S total = 0;
  for (Index b = 0; b < B; ++b) {
    const S ra = std::exp(logp(b) - logp_old(b)) * adv(b);
    total += ra;
    dlogp(b) = -inv_b * ra;
  }
  return -total * inv_b;
}

template <class S>
S value_loss(const RowRef<S>& v, const RowRef<S>& ret, const RowRef<S>* v_old, S clip, Row<S>& dv) {
  const Index B = v.size();
  const S inv_b = S(1) / static_cast<S>(B);
  const bool clipped = v_old != nullptr && clip > S(0);
  dv.resize(B);
  S total = 0;
  for (Index b = 0; b < B; ++b) {
    const S e = v(b) - ret(b);
    if (!clipped) {
      total += e * e;
      dv(b) = inv_b * e;
      continue;
    }
    const S delta = v(b) - (*v_old)(b);
    const S vc = (*v_old)(b) + std::clamp(delta, -clip, clip);
    const S ec = vc - ret(b);
    if (e * e >= ec * ec) {
      total += e * e;
      dv(b) = inv_b * e;
    } else {
      total += ec * ec;
      dv(b) = (delta > -clip && delta < clip) ? inv_b * ec : S(0);
    }
  }
  return S(0.5) * total * inv_b;
}

template <class S>
S bce_logits_loss(const RowRef<S>& logits, const RowRef<S>& labels, Row<S>& dlogits) {
  const Index B = logits.size();
  const S inv_b = S(1) / static_cast<S>(B);
  dlogits.resize(B);
  S total = 0;
  for (Index b = 0; b < B; ++b) {
    const S l = logits(b), y = labels(b);
    total += std::max(l, S(0)) - l * y + std::log1p(std::exp(-std::abs(l)));
    const S sigma = l >= 0 ? S(1) / (S(1) + std::exp(-l)) : std::exp(l) / (S(1) + std::exp(l));
    dlogits(b) = inv_b * (sigma - y);
  }
  return total * inv_b;
}

template <class S>
S gaussian_nll_loss(const MatRef<S>& mu, const VecRef<S>& log_std, const MatRef<S>& a, Mat<S>& dmu,
                    Eigen::Ref<Vec<S>> dlog_std) {
  Row<S> logp;
  gaussian_log_prob<S>(mu, log_std, a, logp);
  const Index B = mu.cols();
  const Row<S> dlogp = Row<S>::Constant(B, S(-1) / static_cast<S>(B));
  gaussian_log_prob_backward<S>(mu, log_std, a, dlogp, dmu, dlog_std);
  return -logp.sum() / static_cast<S>(B);
}

template <class S>
S gaussian_kl_loss(const MatRef<S>& mu_old, const VecRef<S>& log_std_old, const MatRef<S>& mu_new,
                   const VecRef<S>& log_std_new, Mat<S>& dmu_new, Eigen::Ref<Vec<S>> dlog_std_new) {
  Row<S> kl;
  gaussian_kl<S>(mu_old, log_std_old, mu_new, log_std_new, kl);
  const Index A = mu_old.rows(), B = mu_old.cols();
  const S inv_b = S(1) / static_cast<S>(B);
  const Vec<S> var_old = (S(2) * log_std_old.array()).exp();
  const Vec<S> inv_var_new = (S(-2) * log_std_new.array()).exp();
  dmu_new.resize(A, B);
  for (Index b = 0; b < B; ++b) {
    for (Index k = 0; k < A; ++k) {
      const S d = mu_new(k, b) - mu_old(k, b);
      dmu_new(k, b) = inv_b * d * inv_var_new(k);
      dlog_std_new(k) += inv_b * (S(1) - (var_old(k) + d * d) * inv_var_new(k));
    }
  }
  return kl.sum() * inv_b;
}

#define CG_NN_INSTANTIATE(S)                                                                                          \
  template void gaussian_log_prob<S>(const MatRef<S>&, const VecRef<S>&, const MatRef<S>&, Row<S>&);                  \
  template void gaussian_log_prob_backward<S>(const MatRef<S>&, const VecRef<S>&, const MatRef<S>&, const RowRef<S>&, \
                                              Mat<S>&, Eigen::Ref<Vec<S>>);                                           \
  template S gaussian_entropy<S>(const VecRef<S>&);                                                                   \
  template void gaussian_sample<S>(const MatRef<S>&, const VecRef<S>&, Rng&, Mat<S>&);                                \
  template void gaussian_kl<S>(const MatRef<S>&, const VecRef<S>&, const MatRef<S>&, const VecRef<S>&, Row<S>&);      \
  template S ppo_clip_loss<S>(const RowRef<S>&, const RowRef<S>&, const RowRef<S>&, S, Row<S>&, double*);             \
  template S surrogate_loss<S>(const RowRef<S>&, const RowRef<S>&, const RowRef<S>&, Row<S>&);                        \
  template S value_loss<S>(const RowRef<S>&, const RowRef<S>&, const RowRef<S>*, S, Row<S>&);                         \
  template S bce_logits_loss<S>(const RowRef<S>&, const RowRef<S>&, Row<S>&);                                         \
  template S gaussian_nll_loss<S>(const MatRef<S>&, const VecRef<S>&, const MatRef<S>&, Mat<S>&, Eigen::Ref<Vec<S>>); \
  template S gaussian_kl_loss<S>(const MatRef<S>&, const VecRef<S>&, const MatRef<S>&, const VecRef<S>&, Mat<S>&,     \
                                 Eigen::Ref<Vec<S>>);
CG_NN_INSTANTIATE(float)
CG_NN_INSTANTIATE(double)
#undef CG_NN_INSTANTIATE

}  // namespace cg::nn
