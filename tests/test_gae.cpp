// GAE on hand-computed paths, one per episode ending (learning/gail/gae.h).
#include <doctest/doctest.h>

#include <vector>

#include "learning/gail/gae.h"

using cg::learn::EndKind;
using cg::learn::PathSpan;

TEST_CASE("GAE: timeout bootstraps V(s_T), goal enters the absorbing state, collision ends at 0") {
  // gamma = lambda = 0.5 (gamma * lambda = 0.25): every number below is exact in float.
  // Samples 0-1: a path cut by the time limit; 2: one that reached its goal; 3-4: one that
  // ended in a terminal collision.
  const std::vector<PathSpan> paths = {{0, 2, EndKind::Timeout}, {2, 1, EndKind::Goal}, {3, 2, EndKind::Collision}};
  const std::vector<float> rewards = {1, 2, 1, -1, 0};
  const std::vector<float> values = {0.5f, 1, 2, 1, 2};
  // V(s_T) of the observation after each path's last step; only the timeout's is used.
  const std::vector<float> final_values = {4, 100, 100};
  const float absorbing_value = 6;
  std::vector<float> adv(5, -9), ret(5, -9);
  cg::learn::compute_returns_and_advantage(paths, rewards, values, final_values, absorbing_value, 0.5f, 0.5f, adv, ret);
  // Timeout: delta_1 = 2 + 0.5 * 4 - 1 = 3, A_1 = 3; delta_0 = 1 + 0.5 * 1 - 0.5 = 1, A_0 = 1 + 0.25 * 3.
  CHECK(adv[1] == 3.0f);
  CHECK(ret[1] == 4.0f);
  CHECK(adv[0] == 1.75f);
  CHECK(ret[0] == 2.25f);
  // Goal: delta = 1 + 0.5 * 6 - 2 = 2.
  CHECK(adv[2] == 2.0f);
  CHECK(ret[2] == 4.0f);
  // Collision: delta_4 = 0 + 0 - 2 = -2; delta_3 = -1 + 0.5 * 2 - 1 = -1, A_3 = -1 + 0.25 * -2.
  CHECK(adv[4] == -2.0f);
  CHECK(ret[4] == 0.0f);
  CHECK(adv[3] == -1.5f);
  CHECK(ret[3] == -0.5f);
}

TEST_CASE("GAE: lambda = 1 gives the discounted return minus V, lambda = 0 the one-step TD error") {
  const std::vector<PathSpan> paths = {{0, 3, EndKind::Collision}};
  const std::vector<float> rewards = {1, 1, 1}, values = {0.25f, 0.5f, 0.75f}, final_values = {0};
  std::vector<float> adv(3), ret(3);
  cg::learn::compute_returns_and_advantage(paths, rewards, values, final_values, 0, 0.5f, 1.0f, adv, ret);
  // Returns 1 + 0.5 + 0.25, 1 + 0.5, 1: Monte Carlo when lambda = 1.
  CHECK(ret[0] == 1.75f);
  CHECK(ret[1] == 1.5f);
  CHECK(ret[2] == 1.0f);
  CHECK(adv[0] == 1.5f);
  cg::learn::compute_returns_and_advantage(paths, rewards, values, final_values, 0, 0.5f, 0.0f, adv, ret);
  // delta_t alone: 1 + 0.5 * 0.5 - 0.25, 1 + 0.5 * 0.75 - 0.5, 1 + 0 - 0.75.
  CHECK(adv[0] == 1.0f);
  CHECK(adv[1] == 0.875f);
  CHECK(adv[2] == 0.25f);
}

TEST_CASE("GAE: a contact that cuts the return and not the walk (collision_continues)") {
  // Five decisions from sample 10, contacts at decisions 1 and 2, then the time limit.
  std::vector<PathSpan> spans;
  const std::vector<int> cuts = {1, 2};
  cg::learn::append_path_spans(10, 5, cuts, EndKind::Timeout, spans);
  REQUIRE(spans.size() == 3);
  CHECK((spans[0].begin == 10 && spans[0].length == 2 && spans[0].end == EndKind::Collision));
  CHECK((spans[1].begin == 12 && spans[1].length == 1 && spans[1].end == EndKind::Collision));
  CHECK((spans[2].begin == 13 && spans[2].length == 2 && spans[2].end == EndKind::Timeout));
  // A contact at the last decision: the walk's last span ends there, at 0.
  spans.clear();
  const std::vector<int> last = {4};
  cg::learn::append_path_spans(0, 5, last, EndKind::Timeout, spans);
  REQUIRE(spans.size() == 1);
  CHECK((spans[0].begin == 0 && spans[0].length == 5 && spans[0].end == EndKind::Collision));
  spans.clear();
  cg::learn::append_path_spans(3, 4, {}, EndKind::Goal, spans);
  REQUIRE(spans.size() == 1);
  CHECK((spans[0].begin == 3 && spans[0].length == 4 && spans[0].end == EndKind::Goal));

  // GAE over the first walk (samples renumbered from 0), lambda = 1 and gamma = 0.5: Monte
  // Carlo returns that stop at each contact; the last span bootstraps V(s_T) = 4. Uncut, the
  // return of decision 0 would be 1 + 0.5 + 0.25 + 0.125 (1 + 0.5 * 4) = 2.125.
  std::vector<PathSpan> walk;
  cg::learn::append_path_spans(0, 5, cuts, EndKind::Timeout, walk);
  const std::vector<float> rewards(5, 1.0f), values = {0.5f, 0.5f, 0.5f, 0.5f, 0.5f};
  const std::vector<float> final_values = {100, 100, 4};  // one per span; only the timeout's is read
  std::vector<float> adv(5, -9), ret(5, -9);
  cg::learn::compute_returns_and_advantage(walk, rewards, values, final_values, 0, 0.5f, 1.0f, adv, ret);
  CHECK(ret[0] == 1.5f);  // 1 + 0.5 * 1: decision 1's contact ends it
  CHECK(ret[1] == 1.0f);  // the contact step itself: its reward, nothing after
  CHECK(ret[2] == 1.0f);  // still in contact
  CHECK(ret[4] == 3.0f);  // separated: 1 + 0.5 * 4
  CHECK(ret[3] == 2.5f);  // 1 + 0.5 * 3
  CHECK(adv[3] == 2.0f);
}
