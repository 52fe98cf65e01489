#include "learning/gail/gae.h"

#include <cassert>

namespace cg::learn {

void append_path_spans(std::ptrdiff_t begin, std::ptrdiff_t steps, std::span<const int> cuts, EndKind end,
                       std::vector<PathSpan>& out) {
  std::ptrdiff_t first = 0;
  for (const int cut : cuts) {
    assert(cut >= first && cut < steps);
    out.push_back({begin + first, cut + 1 - first, EndKind::Collision});
    first = cut + 1;
  }
  if (first < steps) out.push_back({begin + first, steps - first, end});
}

void compute_returns_and_advantage(std::span<const PathSpan> paths, std::span<const float> rewards,
                                   std::span<const float> values, std::span<const float> final_values,
                                   float absorbing_value, float gamma, float lambda, std::span<float> advantages,
                                   std::span<float> returns) {
  assert(final_values.size() == paths.size());
  assert(rewards.size() == values.size() && advantages.size() == values.size() && returns.size() == values.size());
  for (std::size_t p = 0; p < paths.size(); ++p) {
    const PathSpan& path = paths[p];
    float next = path.end == EndKind::Timeout ? final_values[p] : path.end == EndKind::Goal ? absorbing_value : 0.0f;
    float gae = 0.0f;
    for (std::ptrdiff_t t = path.length - 1; t >= 0; --t) {
      const auto k = static_cast<std::size_t>(path.begin + t);
      const float delta = rewards[k] + gamma * next - values[k];
      gae = delta + gamma * lambda * gae;
      advantages[k] = gae;
      returns[k] = gae + values[k];
      next = values[k];
    }
  }
}

}  // namespace cg::learn
