#pragma once
// Losses with their gradients, and the diagonal Gaussian policy distribution.
// Every loss is a MEAN over the batch (columns) and returns its value; gradients are
// written (not accumulated) into the output arguments unless the name says "accumulate".
#include "learning/nn/core.h"

namespace cg::nn {

template <class S>
using VecRef = Eigen::Ref<const Vec<S>>;

// ------------------------------------------------------------------ diagonal Gaussian
// π(a|s) = N(a; μ(s), diag(σ²)), σ = exp(log_std) state-independent.
// mu, a: A x B (actions in the policy's units, e.g. velocity / v_pref), log_std: A.

/// logp(b) = -½ Σ_k ((a_kb - μ_kb)/σ_k)² - Σ_k log σ_k - ½ A log 2π   (nats), logp: 1 x B.
template <class S>
void gaussian_log_prob(const MatRef<S>& mu, const VecRef<S>& log_std, const MatRef<S>& a, Row<S>& logp);
/// Given dlogp = dL/dlogp (1 x B): dmu = dL/dμ (A x B, written), dlog_std += dL/dlog σ (A).
template <class S>
void gaussian_log_prob_backward(const MatRef<S>& mu, const VecRef<S>& log_std, const MatRef<S>& a,
                                const RowRef<S>& dlogp, Mat<S>& dmu, Eigen::Ref<Vec<S>> dlog_std);
/// Differential entropy per sample: Σ_k log σ_k + ½ A (1 + log 2π) (nats); d/dlog σ_k = 1.
template <class S>
S gaussian_entropy(const VecRef<S>& log_std);
/// a = μ + σ ⊙ ε, ε ~ N(0, I) drawn column by column from `rng`.
template <class S>
void gaussian_sample(const MatRef<S>& mu, const VecRef<S>& log_std, Rng& rng, Mat<S>& a);
/// kl(b) = KL(old ‖ new) = Σ_k [log σn_k - log σo_k + (σo_k² + (μo_kb - μn_kb)²) / (2 σn_k²) - ½], 1 x B.
template <class S>
void gaussian_kl(const MatRef<S>& mu_old, const VecRef<S>& log_std_old, const MatRef<S>& mu_new,
                 const VecRef<S>& log_std_new, Row<S>& kl);

// ------------------------------------------------------------------ losses

/// PPO clipped surrogate (Eq. 4.2 of the paper; Schulman et al. 2017 Eq. 7), to MINIMISE:
/// L = -mean_b min(r_b A_b, clip(r_b, 1-ε, 1+ε) A_b),  r_b = exp(logp_b - logp_old_b).
/// dlogp = dL/dlogp (1 x B); `clip_fraction` (if not null) gets the share of clipped samples.
template <class S>
S ppo_clip_loss(const RowRef<S>& logp, const RowRef<S>& logp_old, const RowRef<S>& adv, S clip_eps, Row<S>& dlogp,
                double* clip_fraction = nullptr);
/// TRPO surrogate to minimise: L = -mean_b r_b A_b; dlogp = dL/dlogp.
template <class S>
S surrogate_loss(const RowRef<S>& logp, const RowRef<S>& logp_old, const RowRef<S>& adv, Row<S>& dlogp);
/// Value loss ½ mean (V - R)²; with clip > 0 and v_old given, the clipped form of OpenAI
/// baselines: ½ mean max((V - R)², (V_old + clip(V - V_old, -clip, clip) - R)²). dv = dL/dV.
template <class S>
S value_loss(const RowRef<S>& v, const RowRef<S>& ret, const RowRef<S>* v_old, S clip, Row<S>& dv);
/// Binary cross-entropy on logits, numerically stable (Eq. 4.1 with expert label 1, policy 0):
/// L = mean_b [max(l,0) - l y + log(1 + e^{-|l|})]; dlogits = (σ(l) - y) / B.
template <class S>
S bce_logits_loss(const RowRef<S>& logits, const RowRef<S>& labels, Row<S>& dlogits);
/// Gaussian negative log-likelihood for behaviour cloning: L = -mean_b logp(b).
/// dmu written (A x B), dlog_std accumulated (A).
template <class S>
S gaussian_nll_loss(const MatRef<S>& mu, const VecRef<S>& log_std, const MatRef<S>& a, Mat<S>& dmu,
                    Eigen::Ref<Vec<S>> dlog_std);
/// Mean KL(old ‖ new) with gradients with respect to the NEW distribution:
/// dmu_new = (μn - μo) / σn² / B (written), dlog_std_new += mean_b [1 - (σo² + (μo - μn)²) / σn²].
template <class S>
S gaussian_kl_loss(const MatRef<S>& mu_old, const VecRef<S>& log_std_old, const MatRef<S>& mu_new,
                   const VecRef<S>& log_std_new, Mat<S>& dmu_new, Eigen::Ref<Vec<S>> dlog_std_new);

}  // namespace cg::nn
