#pragma once
// Generalised advantage estimation (Schulman et al. 2016) over a batch of paths with honest
// episode ends: a pure function on flat arrays, the role of stable-baselines3's
// RolloutBuffer.compute_returns_and_advantage. Tests: tests/test_gae.cpp (hand-computed).
#include <cstddef>
#include <span>
#include <vector>

#include "learning/rollout.h"

namespace cg::learn {

/// One path of a batch: samples [begin, begin + length) of the per-sample arrays, in time
/// order, and how its episode ended.
struct PathSpan {
  std::ptrdiff_t begin = 0, length = 0;
  EndKind end = EndKind::Timeout;
};

/// The spans of one learned agent's `steps` decisions, its first at sample `begin`, cut after
/// each decision of `cuts` (0-based, increasing, < steps): a span ending at a cut ends in
/// EndKind::Collision (its return stops there, value 0), the span after it starts at the
/// next decision, and the last one (when a decision follows the last cut) ends in `end`.
/// Without cuts: one span [begin, begin + steps) ending in `end`.
void append_path_spans(std::ptrdiff_t begin, std::ptrdiff_t steps, std::span<const int> cuts, EndKind end,
                       std::vector<PathSpan>& out);

/// For every sample t of every path, with V_t = values[t]:
///   delta_t = r_t + gamma V_{t+1} - V_t,     A_t = delta_t + gamma lambda A_{t+1}   (Eq. 16),
///   returns_t = A_t + V_t (the value target),
/// where V after a path's last step is
///   Timeout:   final_values[p], V(s_T) of the observation after it (the episode was cut);
///   Goal:      absorbing_value (DAC's absorbing state, r_abs / (1 - gamma); 0 without it);
///   Collision: 0 (a terminal collision ends the return).
/// rewards, values, advantages, returns: one per sample (N); final_values: one per path.
void compute_returns_and_advantage(std::span<const PathSpan> paths, std::span<const float> rewards,
                                   std::span<const float> values, std::span<const float> final_values,
                                   float absorbing_value, float gamma, float lambda, std::span<float> advantages,
                                   std::span<float> returns);

}  // namespace cg::learn
