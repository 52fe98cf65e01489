#pragma once
// Point-to-obstacle distances used to validate scene placements (explicit agents at parse
// time, generated agents at resolve time), and CrowdNav's point-to-segment distance of its
// end test (World) and discomfort reward (the Python module). Obstacles are vertex lists (sim/scene.h):
// a segment has 2 points, boxes and polygons are convex and counter-clockwise.
#include <algorithm>
#include <cmath>
#include <limits>

#include "sim/scene.h"
#include "sim/vec2.h"

namespace cg {

/// Distance (m) from p to the segment [a, b].
inline double point_segment_distance(Vec2 p, Vec2 a, Vec2 b) {
  const Vec2 ab = b - a;
  const double len2 = norm_sq(ab);
  const double t = len2 > 0.0 ? std::clamp(dot(p - a, ab) / len2, 0.0, 1.0) : 0.0;
  return norm(p - (a + ab * t));
}

/// CrowdNav's point_to_segment_dist (crowd_sim/envs/utils/utils.py), the same arithmetic:
/// distance (m) from (x3, y3) to the segment (x1, y1)-(x2, y2).
inline double point_to_segment_dist(double x1, double y1, double x2, double y2, double x3, double y3) {
  const double px = x2 - x1, py = y2 - y1;
  if (px == 0.0 && py == 0.0) return std::sqrt((x3 - x1) * (x3 - x1) + (y3 - y1) * (y3 - y1));
  const double u = std::clamp(((x3 - x1) * px + (y3 - y1) * py) / (px * px + py * py), 0.0, 1.0);
  const double x = x1 + u * px, y = y1 + u * py;
  return std::sqrt((x - x3) * (x - x3) + (y - y3) * (y - y3));
}

/// Signed distance (m) from p to the obstacle's surface: positive outside, negative
/// (minus the depth) inside a box or polygon, never negative for a segment.
inline double obstacle_signed_distance(const Obstacle& o, Vec2 p) {
  const auto& v = o.vertices;
  if (v.size() < 2) return std::numeric_limits<double>::infinity();
  if (v.size() == 2) return point_segment_distance(p, v[0], v[1]);
  double d = std::numeric_limits<double>::infinity();
  bool inside = true;  // convex CCW polygon: inside iff left of (or on) every edge
  for (std::size_t i = 0; i < v.size(); ++i) {
    const Vec2 a = v[i], b = v[(i + 1) % v.size()];
    d = std::min(d, point_segment_distance(p, a, b));
    if (det(b - a, p - a) < 0.0) inside = false;
  }
  return inside ? -d : d;
}

/// True when a disc of radius r (m) at p overlaps the obstacle (touching is allowed).
inline bool disc_hits_obstacle(const Obstacle& o, Vec2 p, double r) { return obstacle_signed_distance(o, p) < r; }

/// True when the whole disc of radius r (m) at p lies inside the bounds.
inline bool disc_in_bounds(const Bounds& b, Vec2 p, double r) {
  return p.x - r >= b.xmin && p.x + r <= b.xmax && p.y - r >= b.ymin && p.y + r <= b.ymax;
}

}  // namespace cg
