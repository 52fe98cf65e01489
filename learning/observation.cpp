#include "learning/observation.h"

#include <algorithm>
#include <cassert>
#include <charconv>
#include <cmath>
#include <limits>
#include <numeric>

namespace cg::learn {

std::string shortest_text(double x) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, x);
  return std::string(buf, r.ptr);
}

std::string ObsSpec::describe() const {
  return "stage=" + std::to_string(stage) + " window=" + std::to_string(window) +
         " neighbours=" + std::to_string(neighbours) + " goal_relative=" + std::to_string(goal_relative ? 1 : 0) +
         " recurrent=" + std::to_string(recurrent ? 1 : 0) + " time=" + std::to_string(time ? 1 : 0) +
         " goal_frame=" + std::to_string(goal_frame ? 1 : 0) +
         " neighbour_velocity=" + std::to_string(neighbour_velocity ? 1 : 0) + (neighbour_ttc ? " neighbour_ttc=1" : "") + (own_speed ? " own_speed=1" : "") +
         (residual ? " residual=1" : "") + (residual_steer ? " residual_steer=1" : "") +
         (speed_headroom != 1.0 ? " speed_headroom=" + shortest_text(speed_headroom) : "");
}

Vec2 residual_reference(const ObsSpec& spec, Vec2 position, Vec2 goal, double v_pref, double dt, Vec2 axis) {
  const double reach = v_pref * dt;  // m walked in one step at v_pref
  if (!spec.residual || !(reach > 0.0)) return {};
  return to_frame(clip_length(goal - position, reach) / (reach * spec.speed_headroom), axis);
}

Vec2 world_action(const ObsSpec& spec, Vec2 output, Vec2 reference, Vec2 axis, Vec2* applied) {
  // Steering only: the goal frame's x is the direction of the reference.
  const Vec2 correction = spec.residual_steer ? Vec2{0.0, output.y} : output;
  const Vec2 total = clip_length(spec.residual ? reference + correction : output, 1.0);
  if (applied) *applied = spec.residual ? total - reference : total;
  return from_frame(total, axis);
}

Vec2 world_action_at(const ObsSpec& spec, Vec2 output, Vec2 position, Vec2 goal, double v_pref, double dt,
                     Vec2* applied) {
  const Vec2 axis = frame_axis(spec, position, goal);
  return world_action(spec, output, residual_reference(spec, position, goal, v_pref, dt, axis), axis, applied);
}

double time_to_contact(Vec2 rel_position, Vec2 rel_velocity, double contact_distance) {
  // |p + t v|^2 = R^2:  (v.v) t^2 + 2 (p.v) t + (p.p - R^2) = 0, the smaller root.
  const double c = norm_sq(rel_position) - contact_distance * contact_distance;
  if (c <= 0) return 0.0;  // overlapping now
  const double b = dot(rel_position, rel_velocity), a = norm_sq(rel_velocity);
  const double disc = b * b - a * c;
  if (b >= 0 || a <= 0 || disc < 0) return std::numeric_limits<double>::infinity();  // apart, or passing wide
  return (-b - std::sqrt(disc)) / a;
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

/// Relative velocity (m/s, in the frame) and closeness 1 / (1 + t), t the time to contact
/// in s (1 when touching, 0 when they never would): 3 numbers at `out`. Positions and
/// velocities are the other's minus the observer's, in world coordinates.
void write_contact(Vec2 rel_position, Vec2 rel_velocity, double contact_distance, Vec2 axis, float* out) {
  const Vec2 v = to_frame(rel_velocity, axis);
  const double t = time_to_contact(rel_position, rel_velocity, contact_distance);
  out[0] = static_cast<float>(v.x);
  out[1] = static_cast<float>(v.y);
  out[2] = std::isinf(t) ? 0.0f : static_cast<float>(1.0 / (1.0 + t));
}

}  // namespace

void build_observation(const ObsSpec& spec, std::span<const HistoryPoint> history, Vec2 goal,
                       std::span<const Vec2> others, std::span<float> out, std::span<const Vec2> others_velocity,
                       const OwnMotion& self) {
  assert(static_cast<int>(out.size()) == spec.dim());
  assert(!(spec.neighbour_velocity || spec.neighbour_ttc) || others_velocity.size() == others.size());
  assert(!spec.neighbour_ttc || self.others_radius.size() == others.size());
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
  if (spec.own_speed) *state++ = static_cast<float>(self.v_pref);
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
      float* extra = state + per * j + 2;
      if (spec.neighbour_velocity) {
        const Vec2 v = to_frame(others_velocity[i], axis);
        *extra++ = static_cast<float>(v.x);
        *extra++ = static_cast<float>(v.y);
      }
      if (spec.neighbour_ttc) write_contact(others[i] - now.position, others_velocity[i] - self.velocity,
                                            self.radius + self.others_radius[i], axis, extra);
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
             std::span<float> out, const OwnMotion& self) {
  thread_local std::vector<Vec2> position, velocity;
  thread_local std::vector<double> radius;
  position.clear();
  velocity.clear();
  radius.clear();
  for (const OtherAgent& a : others) {
    if (!a.visible) continue;
    position.push_back(a.position);
    velocity.push_back(a.velocity);
    radius.push_back(a.radius);
  }
  OwnMotion me = self;
  me.others_radius = radius;
  build_observation(spec, history, goal, position, out, velocity, me);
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
  if (spec.own_speed) ++p;  // a speed: the mirror keeps it
  if (spec.stage == 3) {
    const int per = spec.neighbour_dim();  // (x, y[, vx, vy][, rvx, rvy, closeness]): every odd column is a y
    for (int j = 0; j < spec.neighbours; ++j)
      for (int c = 1; c < per; c += 2) p[per * j + c] = -p[per * j + c];
    p += per * spec.neighbours;
  }
  for (int s = 0; s < spec.window_len(); ++s) flip_tuple(p + s * ObsSpec::kTuple);
}

}  // namespace cg::learn
