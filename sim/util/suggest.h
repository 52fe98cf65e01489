#pragma once
// "Did you mean ...?" for input errors: the closest allowed name by edit distance.
#include <cstddef>
#include <string_view>

namespace cg {

/// Levenshtein distance (insertions, deletions and substitutions of one character).
std::size_t edit_distance(std::string_view a, std::string_view b);

/// The candidate nearest to `word` (the first on ties); empty when there are none.
template <class Range>
std::string_view closest(std::string_view word, const Range& candidates) {
  std::string_view best;
  std::size_t best_d = static_cast<std::size_t>(-1);
  for (const auto& c : candidates) {
    const std::size_t d = edit_distance(word, c);
    if (d < best_d) best_d = d, best = c;
  }
  return best;
}

}  // namespace cg
