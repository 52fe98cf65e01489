#include "learning/observation.h"

#include <algorithm>
#include <cassert>
#include <numeric>

namespace cg::learn {

std::string ObsSpec::describe() const {
  return "stage=" + std::to_string(stage) + " window=" + std::to_string(window) +
         " neighbours=" + std::to_string(neighbours) + " goal_relative=" + std::to_string(goal_relative ? 1 : 0) +
         " recurrent=" + std::to_string(recurrent ? 1 : 0) + " time=" + std::to_string(time ? 1 : 0) +
         " goal_frame=" + std::to_string(goal_frame ? 1 : 0) +
         " neighbour_velocity=" + std::to_string(neighbour_velocity ? 1 : 0);
}

Vec2 frame_axis(const ObsSpec& spec, Vec2 position, Vec2 goal) {
  if (!spec.goal_frame) return {1.0, 0.0};
  const Vec2 d = goal - position;
  const double len = norm(d);
  return len > 1e-9 ? d / len : Vec2{1.0, 0.0};
}

namespace {

/// Stage-1 tuple of history point p, seen from the current point `now`.
/// `axis` is the frame's x-axis (frame_axis of `now`).
void write_tuple(const ObsSpec& spec, const HistoryPoint& p, const HistoryPoint& now, Vec2 goal, Vec2 axis,
                 float* tuple) {
  tuple[0] = spec.time ? static_cast<float>(p.t) : 0.0f;
  if (spec.goal_relative) {
    const Vec2 back = to_frame(p.position - now.position, axis);
    const Vec2 to_goal = to_frame(goal - p.position, axis);
    tuple[1] = static_cast<float>(back.x);
    tuple[2] = static_cast<float>(back.y);
    tuple[3] = static_cast<float>(to_goal.x);
    tuple[4] = static_cast<float>(to_goal.y);
  } else {
    tuple[1] = static_cast<float>(p.position.x);
    tuple[2] = static_cast<float>(p.position.y);
    tuple[3] = static_cast<float>(goal.x);
    tuple[4] = static_cast<float>(goal.y);
  }
}

}  // namespace

void build_observation(const ObsSpec& spec, std::span<const HistoryPoint> history, Vec2 goal,
                       std::span<const Vec2> others, std::span<float> out, std::span<const Vec2> others_velocity) {
  assert(static_cast<int>(out.size()) == spec.dim());
  assert(!spec.neighbour_velocity || others_velocity.size() == others.size());
  assert(!history.empty());
  const HistoryPoint& now = history.back();
  const Vec2 axis = frame_axis(spec, now.position, goal);
  std::fill(out.begin(), out.end(), 0.0f);
  float* state = out.data();
  // State part: the current tuple, then (stage 3) the K nearest others, nearest first.
  if (spec.stage == 1 || spec.recurrent) {
    write_tuple(spec, now, now, goal, axis, state);
    state += ObsSpec::kTuple;
  }
  if (spec.stage == 3 && spec.neighbours > 0) {
    std::vector<int> order(others.size());
    std::iota(order.begin(), order.end(), 0);
    std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
      return norm_sq(others[static_cast<size_t>(a)] - now.position) <
             norm_sq(others[static_cast<size_t>(b)] - now.position);
    });
    const int k = std::min<int>(spec.neighbours, static_cast<int>(order.size()));
    const int per = spec.neighbour_dim();
    for (int j = 0; j < k; ++j) {
      const auto i = static_cast<size_t>(order[static_cast<size_t>(j)]);
      Vec2 p = others[i];
      if (spec.goal_relative) p = to_frame(p - now.position, axis);
      state[per * j] = static_cast<float>(p.x);
      state[per * j + 1] = static_cast<float>(p.y);
      if (spec.neighbour_velocity) {
        const Vec2 v = to_frame(others_velocity[i], axis);
        state[per * j + 2] = static_cast<float>(v.x);
        state[per * j + 3] = static_cast<float>(v.y);
      }
    }
  }
  // Window part: slot s (0 = oldest) holds history point (size - n + s); slots before the
  // episode's first point stay zero (the paper's zero padding).
  const int n = spec.window_len();
  float* window = out.data() + spec.state_dim();
  const int first = static_cast<int>(history.size()) - n;
  for (int s = 0; s < n; ++s) {
    const int h = first + s;
    if (h < 0) continue;
    write_tuple(spec, history[static_cast<size_t>(h)], now, goal, axis, window + s * ObsSpec::kTuple);
  }
}

void observe(const ObsSpec& spec, std::span<const HistoryPoint> history, Vec2 goal, std::span<const OtherAgent> others,
             std::span<float> out) {
  thread_local std::vector<Vec2> position, velocity;
  position.clear();
  velocity.clear();
  for (const OtherAgent& a : others) {
    if (!a.visible) continue;
    position.push_back(a.position);
    velocity.push_back(a.velocity);
  }
  build_observation(spec, history, goal, position, out, velocity);
}

void mirror_observation(const ObsSpec& spec, std::span<float> obs) {
  assert(static_cast<int>(obs.size()) == spec.dim());
  float* p = obs.data();
  auto flip_tuple = [](float* tuple) {  // <t, x, y, x_g, y_g>: y and y_g
    tuple[2] = -tuple[2];
    tuple[4] = -tuple[4];
  };
  if (spec.stage == 1 || spec.recurrent) {
    flip_tuple(p);
    p += ObsSpec::kTuple;
  }
  if (spec.stage == 3) {
    const int per = spec.neighbour_dim();  // (x, y[, vx, vy])
    for (int j = 0; j < spec.neighbours; ++j)
      for (int c = 1; c < per; c += 2) p[per * j + c] = -p[per * j + c];
    p += per * spec.neighbours;
  }
  for (int s = 0; s < spec.window_len(); ++s) flip_tuple(p + s * ObsSpec::kTuple);
}

}  // namespace cg::learn
