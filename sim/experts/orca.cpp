// ORCA (van den Berg et al. 2011), following the structure of RVO2's Agent.cc / KdTree.cc:
// obstacle half-planes first (Sec. 5 of the paper; legs, cut-off line and cut-off circles),
// then agent half-planes (Sec. 4, Eq. 3-5), then the linear programs: linear_program2 finds
// the velocity closest to the preferred one in the intersection of the half-planes and the
// max-speed disc (Eq. 6); when that is empty linear_program3 minimises the largest violation
// of the agent constraints while keeping the obstacle ones hard (Sec. 5.2, the 3-D LP).
// Agent neighbours come from a k-d tree built per call; obstacle neighbours from a uniform
// grid over obstacle edges (exact range query, see docs/experts.md for why not RVO2's BSP).
#include "sim/experts/orca.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>
#include <sstream>
#include <type_traits>
#include <utility>
#include <vector>

namespace cg {
namespace {

constexpr double kEpsilon = 1e-5;  // RVO_EPSILON: parallel-line test in the LPs.
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr int kMaxLeafSize = 10;  // RVO2's MAX_LEAF_SIZE.

template <class T>
T sqr(T x) {
  return x * x;
}

/// RVO2's Vector2 (OrcaParams::float_arithmetic): float coordinates, and division as a
/// multiplication by the reciprocal, as RVO2 divides. The LPs and agent half-planes below
/// are templates over this and Vec2 (double), so both run the same steps.
struct Vec2f {
  float x = 0.0f;
  float y = 0.0f;
  Vec2f operator+(Vec2f o) const { return {x + o.x, y + o.y}; }
  Vec2f operator-(Vec2f o) const { return {x - o.x, y - o.y}; }
  Vec2f operator-() const { return {-x, -y}; }
  Vec2f operator*(float s) const { return {x * s, y * s}; }
  Vec2f operator/(float s) const {
    const float inv = 1.0f / s;
    return {x * inv, y * inv};
  }
};
Vec2f operator*(float s, Vec2f v) { return {s * v.x, s * v.y}; }
float dot(Vec2f a, Vec2f b) { return a.x * b.x + a.y * b.y; }
float det(Vec2f a, Vec2f b) { return a.x * b.y - a.y * b.x; }
float norm_sq(Vec2f v) { return dot(v, v); }
float norm(Vec2f v) { return std::sqrt(dot(v, v)); }
Vec2f normalized(Vec2f v) { return v / norm(v); }
Vec2f to_float(Vec2 v) { return {static_cast<float>(v.x), static_cast<float>(v.y)}; }

/// The scalar of a vector type: double for Vec2, float for Vec2f.
template <class V>
using Scalar = decltype(V::x);

/// ORCA half-plane: velocities v with det(direction, v - point) <= 0, i.e. on the left of
/// the directed line through `point` along the unit vector `direction`.
template <class V>
struct LineT {
  V point;      ///< m/s
  V direction;  ///< unit
};
using Line = LineT<Vec2>;

/// One vertex of an obstacle polygon, as RVO2's Obstacle: the edge from this vertex to
/// `next` has the obstacle on its left (CCW polygons; a segment is seen from both sides).
struct ObstacleVertex {
  Vec2 point;     ///< m
  Vec2 unit_dir;  ///< unit vector from point to next's point
  int next = -1;
  int prev = -1;
  bool convex = true;
};

/// > 0 when c is left of the directed line a -> b (twice the signed triangle area, m^2).
double left_of(Vec2 a, Vec2 b, Vec2 c) { return det(a - c, b - a); }

/// Squared distance (m^2) from p to the segment [a, b].
double dist_sq_point_segment(Vec2 a, Vec2 b, Vec2 p) {
  const Vec2 ab = b - a;
  const double len_sq = norm_sq(ab);
  const double t = len_sq > 0.0 ? dot(p - a, ab) / len_sq : 0.0;
  if (t <= 0.0) return norm_sq(p - a);
  if (t >= 1.0) return norm_sq(p - b);
  return norm_sq(p - (a + t * ab));
}

// ---------------------------------------------------------------------------------------
// Linear programs (RVO2's linearProgram1/2/3).

/// Solves the 1-D LP on line `line_no` subject to lines [0, line_no) and the speed disc of
/// radius `radius`. directionOpt: maximise along opt_velocity (a unit vector) instead of
/// minimising the distance to it. Returns false when infeasible.
template <class V, class T = Scalar<V>>
bool linear_program1(const std::vector<LineT<V>>& lines, std::size_t line_no, std::type_identity_t<T> radius,
                     V opt_velocity, bool direction_opt, V& result) {
  const LineT<V>& line = lines[line_no];
  const T dot_product = dot(line.point, line.direction);
  const T discriminant = sqr(dot_product) + sqr(radius) - norm_sq(line.point);
  // Max speed circle fully invalidates line line_no.
  if (discriminant < T(0)) return false;
  const T sqrt_discriminant = std::sqrt(discriminant);
  T t_left = -dot_product - sqrt_discriminant;
  T t_right = -dot_product + sqrt_discriminant;

  for (std::size_t i = 0; i < line_no; ++i) {
    const T denominator = det(line.direction, lines[i].direction);
    const T numerator = det(lines[i].direction, line.point - lines[i].point);
    if (std::fabs(denominator) <= T(kEpsilon)) {
      // Lines line_no and i are (almost) parallel.
      if (numerator < T(0)) return false;
      continue;
    }
    const T t = numerator / denominator;
    if (denominator >= T(0)) {
      t_right = std::min(t_right, t);  // Line i bounds line line_no on the right.
    } else {
      t_left = std::max(t_left, t);  // Line i bounds line line_no on the left.
    }
    if (t_left > t_right) return false;
  }

  if (direction_opt) {
    // Optimise direction: take the extreme along opt_velocity.
    result = line.point + (dot(opt_velocity, line.direction) > T(0) ? t_right : t_left) * line.direction;
  } else {
    // Optimise closest point.
    const T t = dot(line.direction, opt_velocity - line.point);
    result = line.point + std::clamp(t, t_left, t_right) * line.direction;
  }
  return true;
}

/// Solves the 2-D LP (Eq. 6): the velocity within the disc of radius `radius` satisfying
/// every line that is closest to opt_velocity (or, with direction_opt, farthest along the
/// unit vector opt_velocity). Returns lines.size() on success, else the index of the line
/// where it failed (result then holds the best velocity for lines before it).
template <class V, class T = Scalar<V>>
std::size_t linear_program2(const std::vector<LineT<V>>& lines, std::type_identity_t<T> radius, V opt_velocity,
                            bool direction_opt, V& result) {
  if (direction_opt) {
    result = opt_velocity * radius;  // opt_velocity is a unit vector here.
  } else if (norm_sq(opt_velocity) > sqr(radius)) {
    result = normalized(opt_velocity) * radius;  // Closest point, outside the circle.
  } else {
    result = opt_velocity;  // Closest point, inside the circle.
  }
  for (std::size_t i = 0; i < lines.size(); ++i) {
    if (det(lines[i].direction, lines[i].point - result) > T(0)) {
      // The result violates constraint i: the new optimum lies on line i.
      const V temp = result;
      if (!linear_program1(lines, i, radius, opt_velocity, direction_opt, result)) {
        result = temp;
        return i;
      }
    }
  }
  return lines.size();
}

/// The 3-D LP fallback (Sec. 5.2): minimises the maximum penetration into the agent
/// half-planes [num_obst_lines, end) starting at begin_line, with the obstacle lines
/// [0, num_obst_lines) kept as hard constraints, by projecting each violated constraint's
/// neighbours onto it and solving a direction-optimising 2-D LP.
template <class V, class T = Scalar<V>>
void linear_program3(const std::vector<LineT<V>>& lines, std::size_t num_obst_lines, std::size_t begin_line,
                     std::type_identity_t<T> radius, V& result, std::vector<LineT<V>>& proj_lines) {
  T distance = T(0);
  for (std::size_t i = begin_line; i < lines.size(); ++i) {
    if (det(lines[i].direction, lines[i].point - result) <= distance) continue;
    // The result does not satisfy constraint i by more than the current distance.
    proj_lines.assign(lines.begin(), lines.begin() + static_cast<std::ptrdiff_t>(num_obst_lines));
    for (std::size_t j = num_obst_lines; j < i; ++j) {
      LineT<V> line;
      const T determinant = det(lines[i].direction, lines[j].direction);
      if (std::fabs(determinant) <= T(kEpsilon)) {
        // Lines i and j are parallel.
        if (dot(lines[i].direction, lines[j].direction) > T(0)) continue;  // Same direction.
        line.point = T(0.5) * (lines[i].point + lines[j].point);           // Opposite.
      } else {
        line.point = lines[i].point +
                     (det(lines[j].direction, lines[i].point - lines[j].point) / determinant) * lines[i].direction;
      }
      line.direction = normalized(lines[j].direction - lines[i].direction);
      proj_lines.push_back(line);
    }
    const V temp = result;
    const V outward{-lines[i].direction.y, lines[i].direction.x};
    if (linear_program2(proj_lines, radius, outward, true, result) < proj_lines.size()) {
      // In principle impossible (the result is feasible by construction); floating-point
      // error: keep the current result.
      result = temp;
    }
    distance = det(lines[i].direction, lines[i].point - result);
  }
}

// ---------------------------------------------------------------------------------------
// Neighbour search.

/// Keeps the `capacity` nearest candidates ordered by (distance^2, index); index breaks ties
/// so that the result does not depend on the traversal order.
struct NeighborList {
  std::vector<std::pair<double, int>> items;  ///< (m^2, agent index), ascending
  std::size_t capacity = 0;
  double range_sq = 0.0;  ///< m^2: shrinks to the worst kept distance once full

  void reset(std::size_t cap, double range2) {
    items.clear();
    capacity = cap;
    range_sq = range2;
  }
  bool full() const { return items.size() >= capacity; }
  void insert(double dist_sq, int index) {
    if (capacity == 0) return;
    const std::pair<double, int> item{dist_sq, index};
    if (full()) {
      if (!(item < items.back())) return;
      items.pop_back();
    } else if (!(dist_sq < range_sq)) {
      return;  // Outside neighbor_dist (strict, as RVO2).
    }
    // Insertion from the back: the list is at most max_neighbors long, and a candidate that
    // gets in is usually among the farthest kept.
    items.push_back(item);
    std::size_t k = items.size() - 1;
    for (; k > 0 && item < items[k - 1]; --k) items[k] = items[k - 1];
    items[k] = item;
    if (full()) range_sq = items.back().first;
  }
};

/// k-d tree over the visible agents (RVO2's agent tree): nodes split the longer side of
/// their bounding box at its middle until at most kMaxLeafSize agents remain.
class AgentTree {
 public:
  void build(std::span<const OrcaAgent> agents) {
    order_.clear();
    pos_.clear();
    nodes_.clear();
    cells_.clear();
    for (int i = 0; i < static_cast<int>(agents.size()); ++i) {
      if (agents[i].visible) {
        order_.push_back(i);
        pos_.push_back(agents[i].position);
      }
    }
    leaf_of_.resize(order_.size());
    if (!order_.empty()) build_node(0, static_cast<int>(order_.size()), -1, kWholePlane);
  }

  /// Visible agents in tree (spatial) order.
  const std::vector<int>& order() const { return order_; }

  /// Fills `list` with the nearest visible agents to agent `self` (excluded), which sits at
  /// p_self; `slot` is self's index in order(), or -1 when self is not in the tree (invisible).
  /// The list keeps the nearest by (distance^2, index) whatever the order the tree is walked
  /// in, so a visible agent's search starts at its own leaf and climbs: at 5,000 agents the
  /// descent from the root (about 9 levels) was most of a query's node visits, and the
  /// nearest neighbours are in the leaf and its siblings.
  void query(int self, int slot, Vec2 p_self, NeighborList& list) const {
    if (nodes_.empty() || list.capacity == 0) return;
    if (slot < 0) {
      query_node(0, self, p_self, list);
      return;
    }
    int id = leaf_of_[slot];
    query_node(id, self, p_self, list);
    // Climb until the search ball lies inside the cell of the subtree searched so far:
    // every agent outside that subtree is then farther than the list's range.
    while (id != 0 && !ball_inside_cell(cells_[id], p_self, list.range_sq)) {
      const Node& parent = nodes_[nodes_[id].parent];
      const int sibling = parent.left == id ? parent.right : parent.left;
      if (reachable(box_dist_sq(nodes_[sibling], p_self), list)) query_node(sibling, self, p_self, list);
      id = nodes_[id].parent;
    }
  }

 private:
  struct Node {
    int begin = 0, end = 0;  // range in order_
    int left = -1, right = -1;
    int parent = -1;
    double min_x = 0, max_x = 0, min_y = 0, max_y = 0;  // m: bounding box of the node's agents
  };
  /// The part of the plane a node owns (m), bounded by the split lines above it: its agents
  /// lie in [min_x, max_x] x [min_y, max_y] and every other agent outside it or on its
  /// boundary (a split sends coordinates < split left and the rest right, so an agent on a
  /// split line belongs to the right side; ball_inside_cell's strict test covers it).
  struct Cell {
    double min_x, max_x, min_y, max_y;
  };
  static constexpr Cell kWholePlane{-kInf, kInf, -kInf, kInf};
  /// A cell that excludes nothing: children split by count (agents on one coordinate)
  /// share their parent's region, so no agent is known to lie outside either.
  static constexpr Cell kNoCell{kInf, -kInf, kInf, -kInf};

  /// Whether every point outside `c` is farther than range_sq (m^2) from p, which lies in
  /// c. Strict: an agent at exactly the range could still enter a full list by its index.
  /// The rounded distances keep the order of the exact ones (subtraction, squaring and
  /// adding a non-negative term round monotonically), so an agent beyond the boundary gets
  /// a computed distance at least the computed boundary distance.
  static bool ball_inside_cell(const Cell& c, Vec2 p, double range_sq) {
    const double d = std::min({p.x - c.min_x, c.max_x - p.x, p.y - c.min_y, c.max_y - p.y});
    return d > 0.0 && sqr(d) > range_sq;
  }

  /// An agent inside a node's box at box distance d (m^2) could enter the list.
  /// <= when full: an equidistant agent with a smaller index can still get in.
  static bool reachable(double d, const NeighborList& list) {
    return d < list.range_sq || (list.full() && d == list.range_sq);
  }

  int build_node(int begin, int end, int parent, Cell cell) {
    const int id = static_cast<int>(nodes_.size());
    nodes_.push_back({});
    cells_.push_back(cell);
    Node node;
    node.begin = begin;
    node.end = end;
    node.parent = parent;
    const Vec2 p0 = pos_[begin];
    node.min_x = node.max_x = p0.x;
    node.min_y = node.max_y = p0.y;
    for (int i = begin + 1; i < end; ++i) {
      const Vec2 p = pos_[i];
      node.min_x = std::min(node.min_x, p.x);
      node.max_x = std::max(node.max_x, p.x);
      node.min_y = std::min(node.min_y, p.y);
      node.max_y = std::max(node.max_y, p.y);
    }
    if (end - begin > kMaxLeafSize) {
      const bool vertical = node.max_x - node.min_x > node.max_y - node.min_y;
      const double split = vertical ? 0.5 * (node.max_x + node.min_x) : 0.5 * (node.max_y + node.min_y);
      auto coord = [&](int k) { return vertical ? pos_[k].x : pos_[k].y; };
      int left = begin;
      int right = end;
      while (left < right) {
        while (left < right && coord(left) < split) ++left;
        while (right > left && coord(right - 1) >= split) --right;
        if (left < right) {
          std::swap(order_[left], order_[right - 1]);
          std::swap(pos_[left], pos_[right - 1]);
          ++left;
          --right;
        }
      }
      Cell left_cell = cell, right_cell = cell;
      (vertical ? left_cell.max_x : left_cell.max_y) = split;
      (vertical ? right_cell.min_x : right_cell.min_y) = split;
      // All agents at one coordinate: split by count so the recursion ends.
      if (left == begin || left == end) {
        left = begin + (end - begin) / 2;
        left_cell = right_cell = kNoCell;
      }
      node.left = build_node(begin, left, id, left_cell);
      node.right = build_node(left, end, id, right_cell);
    } else {
      for (int k = begin; k < end; ++k) leaf_of_[k] = id;
    }
    nodes_[id] = node;
    return id;
  }

  static double box_dist_sq(const Node& n, Vec2 p) {
    return sqr(std::max(0.0, n.min_x - p.x)) + sqr(std::max(0.0, p.x - n.max_x)) + sqr(std::max(0.0, n.min_y - p.y)) +
           sqr(std::max(0.0, p.y - n.max_y));
  }

  void query_node(int id, int self, Vec2 p, NeighborList& list) const {
    const Node& node = nodes_[id];
    if (node.left < 0) {
      for (int k = node.begin; k < node.end; ++k) {
        const double d2 = norm_sq(pos_[k] - p);
        if (d2 <= list.range_sq && order_[k] != self) list.insert(d2, order_[k]);
      }
      return;
    }
    const double d_left = box_dist_sq(nodes_[node.left], p);
    const double d_right = box_dist_sq(nodes_[node.right], p);
    const int first = d_left < d_right ? node.left : node.right;
    const int second = d_left < d_right ? node.right : node.left;
    if (reachable(std::min(d_left, d_right), list)) query_node(first, self, p, list);
    if (reachable(std::max(d_left, d_right), list)) query_node(second, self, p, list);
  }

  std::vector<int> order_;    // agent index, in tree order
  std::vector<Vec2> pos_;     // m: positions, in tree order (contiguous leaf scans)
  std::vector<Node> nodes_;   // nodes_[0] is the root
  std::vector<Cell> cells_;   // per node
  std::vector<int> leaf_of_;  // per position in order_: the leaf holding it
};

/// Uniform grid over obstacle edges: an edge is listed in every cell whose centre lies within
/// half a cell diagonal of it, so any point of the edge is in a listed cell and a query over
/// the cells covering [p - R, p + R] finds every edge within distance R of p exactly.
class EdgeGrid {
 public:
  void build(const std::vector<ObstacleVertex>& verts) {
    if (verts.empty()) return;
    Vec2 lo = verts[0].point, hi = verts[0].point;
    for (const auto& v : verts) {
      lo = {std::min(lo.x, v.point.x), std::min(lo.y, v.point.y)};
      hi = {std::max(hi.x, v.point.x), std::max(hi.y, v.point.y)};
    }
    const double extent = std::max(hi.x - lo.x, hi.y - lo.y);
    cell_ = std::max(kMinCell, extent / kMaxCellsPerSide);
    origin_ = lo;
    nx_ = std::max(1, static_cast<int>(std::floor((hi.x - lo.x) / cell_)) + 1);
    ny_ = std::max(1, static_cast<int>(std::floor((hi.y - lo.y) / cell_)) + 1);
    // Two passes (count, then fill) into a compressed cell -> edge list.
    const double half_diag_sq = 0.5 * cell_ * cell_ * (1.0 + 1e-9);
    std::vector<std::vector<int>> cells(static_cast<std::size_t>(nx_) * ny_);
    for (int e = 0; e < static_cast<int>(verts.size()); ++e) {
      const Vec2 a = verts[e].point, b = verts[verts[e].next].point;
      const int x0 = cell_x(std::min(a.x, b.x)), x1 = cell_x(std::max(a.x, b.x));
      const int y0 = cell_y(std::min(a.y, b.y)), y1 = cell_y(std::max(a.y, b.y));
      for (int cy = y0; cy <= y1; ++cy) {
        for (int cx = x0; cx <= x1; ++cx) {
          const Vec2 centre = origin_ + Vec2{(cx + 0.5) * cell_, (cy + 0.5) * cell_};
          if (dist_sq_point_segment(a, b, centre) <= half_diag_sq) cells[cy * nx_ + cx].push_back(e);
        }
      }
    }
    offsets_.assign(cells.size() + 1, 0);
    for (std::size_t c = 0; c < cells.size(); ++c) offsets_[c + 1] = offsets_[c] + static_cast<int>(cells[c].size());
    edges_.clear();
    edges_.reserve(offsets_.back());
    for (const auto& c : cells) edges_.insert(edges_.end(), c.begin(), c.end());
  }

  /// Calls f(edge) for each edge listed in a cell overlapping [p - r, p + r] (m); an edge
  /// may be reported more than once.
  template <class F>
  void for_each_candidate(Vec2 p, double r, F&& f) const {
    if (offsets_.empty()) return;
    const int x0 = cell_x(p.x - r), x1 = cell_x(p.x + r);
    const int y0 = cell_y(p.y - r), y1 = cell_y(p.y + r);
    for (int cy = y0; cy <= y1; ++cy) {
      for (int cx = x0; cx <= x1; ++cx) {
        const int c = cy * nx_ + cx;
        for (int k = offsets_[c]; k < offsets_[c + 1]; ++k) f(edges_[k]);
      }
    }
  }

 private:
  static constexpr double kMinCell = 2.0;  // m
  static constexpr double kMaxCellsPerSide = 128.0;

  int cell_x(double x) const { return std::clamp(static_cast<int>(std::floor((x - origin_.x) / cell_)), 0, nx_ - 1); }
  int cell_y(double y) const { return std::clamp(static_cast<int>(std::floor((y - origin_.y) / cell_)), 0, ny_ - 1); }

  Vec2 origin_;
  double cell_ = kMinCell;
  int nx_ = 0, ny_ = 0;
  std::vector<int> offsets_;  // (nx*ny + 1): edges of cell c are edges_[offsets_[c], offsets_[c+1])
  std::vector<int> edges_;
};

/// Per-call scratch, reused across the agents of one compute() call.
struct Scratch {
  std::vector<Line> lines;
  std::vector<Line> proj_lines;
  std::vector<LineT<Vec2f>> lines_f;               // float_arithmetic
  std::vector<LineT<Vec2f>> proj_lines_f;          // float_arithmetic
  std::vector<std::pair<float, int>> neighbors_f;  // float_arithmetic: (m^2, agent index)
  NeighborList neighbors;
  std::vector<std::pair<double, int>> obstacle_neighbors;  // (m^2, vertex index)
  std::vector<unsigned> seen;                              // per edge: last query stamp
};

std::string fmt_double(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

}  // namespace

struct OrcaSolver::Impl {
  OrcaParams params;
  std::vector<ObstacleVertex> vertices;
  EdgeGrid grid;

  void add_obstacle(const Obstacle& ob);
  void obstacle_lines(const OrcaAgent& agent, double radius, Scratch& s, unsigned stamp) const;
  void agent_lines(std::span<const OrcaAgent> agents, int self, double time_step, Scratch& s) const;
  /// params.float_arithmetic: agent `self`'s new velocity (m/s) as RVO2 computes it in float,
  /// with the first `num_obst_lines` of s.lines (obstacles, double) rounded to float.
  Vec2 solve_float(std::span<const OrcaAgent> agents, int self, double time_step, std::size_t num_obst_lines,
                   Scratch& s) const;
};

void OrcaSolver::Impl::add_obstacle(const Obstacle& ob) {
  std::vector<Vec2> pts = ob.vertices;
  const bool segment = ob.kind == Obstacle::Kind::Segment;
  if (segment ? pts.size() != 2 : pts.size() < 3) {
    throw InputError(ob.where, std::string("obstacle has ") + std::to_string(pts.size()) +
                                   " vertices; a segment has exactly 2, a box or polygon at least 3");
  }
  for (const Vec2& p : pts) {
    if (!is_finite(p))
      throw InputError(ob.where, "obstacle vertex is not finite; coordinates must be finite numbers (m)");
  }
  if (!segment) {
    double area2 = 0.0;  // twice the signed area, m^2 (> 0 for CCW)
    for (std::size_t i = 0; i < pts.size(); ++i) area2 += det(pts[i], pts[(i + 1) % pts.size()]);
    if (!(std::fabs(area2) > 0.0)) throw InputError(ob.where, "polygon has zero area; vertices must enclose a region");
    if (area2 < 0.0) std::reverse(pts.begin(), pts.end());
  }
  const int n = static_cast<int>(pts.size());
  const int base = static_cast<int>(vertices.size());
  for (int i = 0; i < n; ++i) {
    const Vec2 p = pts[i], q = pts[(i + 1) % n];
    if (norm_sq(q - p) == 0.0) {
      throw InputError(ob.where, "obstacle has two equal consecutive vertices (" + fmt_double(p.x) + ", " +
                                     fmt_double(p.y) + "); edges must have positive length");
    }
  }
  for (int i = 0; i < n; ++i) {
    ObstacleVertex v;
    v.point = pts[i];
    v.next = base + (i + 1) % n;
    v.prev = base + (i + n - 1) % n;
    v.unit_dir = normalized(pts[(i + 1) % n] - pts[i]);
    // RVO2: 2-vertex obstacles are convex; otherwise convex when the turn is not to the right.
    v.convex = n == 2 || left_of(pts[(i + n - 1) % n], pts[i], pts[(i + 1) % n]) >= 0.0;
    vertices.push_back(v);
  }
}

// Obstacle half-planes (paper Sec. 5, RVO2 Agent::computeNewVelocity first half). `radius`
// already includes the margin.
void OrcaSolver::Impl::obstacle_lines(const OrcaAgent& agent, double radius, Scratch& s, unsigned stamp) const {
  const double range = params.time_horizon_obst * agent.max_speed + radius;
  const double range_sq = sqr(range);
  const Vec2 pos = agent.position;
  const Vec2 vel = agent.velocity;

  // Neighbours: edges with the agent on their outer (right) side within range, nearest first.
  s.obstacle_neighbors.clear();
  grid.for_each_candidate(pos, range, [&](int e) {
    if (s.seen[e] == stamp) return;
    s.seen[e] = stamp;
    const Vec2 a = vertices[e].point, b = vertices[vertices[e].next].point;
    if (left_of(a, b, pos) >= 0.0) return;
    const double d2 = dist_sq_point_segment(a, b, pos);
    if (d2 < range_sq) s.obstacle_neighbors.emplace_back(d2, e);
  });
  std::sort(s.obstacle_neighbors.begin(), s.obstacle_neighbors.end());

  const double inv_th = 1.0 / params.time_horizon_obst;
  const double radius_sq = sqr(radius);
  for (const auto& [unused_d2, e] : s.obstacle_neighbors) {
    const ObstacleVertex* ob1 = &vertices[e];
    const ObstacleVertex* ob2 = &vertices[ob1->next];
    const Vec2 rel1 = ob1->point - pos;
    const Vec2 rel2 = ob2->point - pos;

    // Already covered by a previous obstacle line (both cut-off centres are outside it)?
    bool covered = false;
    for (const Line& l : s.lines) {
      if (det(inv_th * rel1 - l.point, l.direction) - inv_th * radius >= -kEpsilon &&
          det(inv_th * rel2 - l.point, l.direction) - inv_th * radius >= -kEpsilon) {
        covered = true;
        break;
      }
    }
    if (covered) continue;

    // Not yet covered: check for collision.
    const double dist_sq1 = norm_sq(rel1);
    const double dist_sq2 = norm_sq(rel2);
    const Vec2 obstacle_vec = ob2->point - ob1->point;
    const double t_seg = dot(-rel1, obstacle_vec) / norm_sq(obstacle_vec);
    const double dist_sq_line = norm_sq(-rel1 - t_seg * obstacle_vec);

    Line line;
    if (t_seg < 0.0 && dist_sq1 <= radius_sq) {
      // Collision with the left vertex; ignored if non-convex.
      if (ob1->convex) s.lines.push_back({{0, 0}, normalized(Vec2{-rel1.y, rel1.x})});
      continue;
    }
    if (t_seg > 1.0 && dist_sq2 <= radius_sq) {
      // Collision with the right vertex; ignored if non-convex or if the neighbouring edge
      // will take care of it.
      if (ob2->convex && det(rel2, ob2->unit_dir) >= 0.0)
        s.lines.push_back({{0, 0}, normalized(Vec2{-rel2.y, rel2.x})});
      continue;
    }
    if (t_seg >= 0.0 && t_seg < 1.0 && dist_sq_line <= radius_sq) {
      // Collision with the edge itself.
      s.lines.push_back({{0, 0}, -ob1->unit_dir});
      continue;
    }

    // No collision: compute the legs. Viewed obliquely, both legs can come from one vertex;
    // at a non-convex vertex the leg extends the cut-off line.
    auto left_leg_of = [&](Vec2 rel, double dist_sq) {
      const double leg = std::sqrt(dist_sq - radius_sq);
      return Vec2{rel.x * leg - rel.y * radius, rel.x * radius + rel.y * leg} / dist_sq;
    };
    auto right_leg_of = [&](Vec2 rel, double dist_sq) {
      const double leg = std::sqrt(dist_sq - radius_sq);
      return Vec2{rel.x * leg + rel.y * radius, -rel.x * radius + rel.y * leg} / dist_sq;
    };
    Vec2 left_leg, right_leg;
    if (t_seg < 0.0 && dist_sq_line <= radius_sq) {
      // Obliquely viewed: the left vertex defines the velocity obstacle.
      if (!ob1->convex) continue;
      ob2 = ob1;
      left_leg = left_leg_of(rel1, dist_sq1);
      right_leg = right_leg_of(rel1, dist_sq1);
    } else if (t_seg > 1.0 && dist_sq_line <= radius_sq) {
      // Obliquely viewed: the right vertex defines the velocity obstacle.
      if (!ob2->convex) continue;
      ob1 = ob2;
      left_leg = left_leg_of(rel2, dist_sq2);
      right_leg = right_leg_of(rel2, dist_sq2);
    } else {
      // The usual situation.
      left_leg = ob1->convex ? left_leg_of(rel1, dist_sq1) : -ob1->unit_dir;
      right_leg = ob2->convex ? right_leg_of(rel2, dist_sq2) : ob1->unit_dir;
    }

    // A leg can never point into the neighbouring edge at a convex vertex: take that edge's
    // cut-off line instead ("foreign" leg; a velocity projected on it adds no constraint).
    const ObstacleVertex& left_neighbor = vertices[ob1->prev];
    bool left_foreign = false, right_foreign = false;
    if (ob1->convex && det(left_leg, -left_neighbor.unit_dir) >= 0.0) {
      left_leg = -left_neighbor.unit_dir;  // Left leg points into the obstacle.
      left_foreign = true;
    }
    if (ob2->convex && det(right_leg, ob2->unit_dir) <= 0.0) {
      right_leg = ob2->unit_dir;  // Right leg points into the obstacle.
      right_foreign = true;
    }

    // Cut-off centres and the projection of the current velocity on the velocity obstacle.
    const Vec2 left_cutoff = inv_th * (ob1->point - pos);
    const Vec2 right_cutoff = inv_th * (ob2->point - pos);
    const Vec2 cutoff_vec = right_cutoff - left_cutoff;
    const bool same_vertex = ob1 == ob2;
    const double t = same_vertex ? 0.5 : dot(vel - left_cutoff, cutoff_vec) / norm_sq(cutoff_vec);
    const double t_left = dot(vel - left_cutoff, left_leg);
    const double t_right = dot(vel - right_cutoff, right_leg);

    if ((t < 0.0 && t_left < 0.0) || (same_vertex && t_left < 0.0 && t_right < 0.0)) {
      // Project on the left cut-off circle.
      const Vec2 unit_w = normalized(vel - left_cutoff);
      line.direction = {unit_w.y, -unit_w.x};
      line.point = left_cutoff + radius * inv_th * unit_w;
      s.lines.push_back(line);
      continue;
    }
    if (t > 1.0 && t_right < 0.0) {
      // Project on the right cut-off circle.
      const Vec2 unit_w = normalized(vel - right_cutoff);
      line.direction = {unit_w.y, -unit_w.x};
      line.point = right_cutoff + radius * inv_th * unit_w;
      s.lines.push_back(line);
      continue;
    }

    // Project on the left leg, the right leg or the cut-off line, whichever is closest.
    const double d_cutoff = (t < 0.0 || t > 1.0 || same_vertex) ? kInf : norm_sq(vel - (left_cutoff + t * cutoff_vec));
    const double d_left = t_left < 0.0 ? kInf : norm_sq(vel - (left_cutoff + t_left * left_leg));
    const double d_right = t_right < 0.0 ? kInf : norm_sq(vel - (right_cutoff + t_right * right_leg));
    if (d_cutoff <= d_left && d_cutoff <= d_right) {
      // Project on the cut-off line.
      line.direction = -ob1->unit_dir;
      line.point = left_cutoff + radius * inv_th * Vec2{-line.direction.y, line.direction.x};
    } else if (d_left <= d_right) {
      // Project on the left leg.
      if (left_foreign) continue;
      line.direction = left_leg;
      line.point = left_cutoff + radius * inv_th * Vec2{-line.direction.y, line.direction.x};
    } else {
      // Project on the right leg.
      if (right_foreign) continue;
      line.direction = -right_leg;
      line.point = right_cutoff + radius * inv_th * Vec2{-line.direction.y, line.direction.x};
    }
    s.lines.push_back(line);
  }
}

// Agent half-planes (paper Sec. 4: u is the smallest change of the relative velocity that
// leaves the truncated velocity obstacle VO^tau, Eq. 3-4; each agent takes half, Eq. 5).
// A neighbour that will not move (stopped_as_obstacle) has velocity 0 and leaves all of u
// to the agent, as a static obstacle does.

/// The half-plane agent `a` gets from neighbour `b`: rel_pos = p_b - p_a (m), rel_vel =
/// v_a - v_b (m/s), dist_sq = |rel_pos|^2, combined_radius (m), inv_th = 1 / time_horizon,
/// inv_dt = 1 / time_step (1/s). Sets the line's direction and u, the smallest change of
/// the relative velocity that leaves VO^tau; the caller puts the line at v_a + u / 2.
/// a_first: a's index is below b's (only for coincident centres).
template <class V, class T = Scalar<V>>
void agent_half_plane(V rel_pos, V rel_vel, std::type_identity_t<T> dist_sq, std::type_identity_t<T> combined_radius,
                      std::type_identity_t<T> inv_th, std::type_identity_t<T> inv_dt, bool a_first, V& direction,
                      V& u) {
  const T combined_radius_sq = sqr(combined_radius);
  if (dist_sq > combined_radius_sq) {
    // No collision. w: from the cut-off centre to the relative velocity.
    const V w = rel_vel - inv_th * rel_pos;
    const T w_length_sq = norm_sq(w);
    const T dot1 = dot(w, rel_pos);
    if (dot1 < T(0) && sqr(dot1) > combined_radius_sq * w_length_sq) {
      // Project on the cut-off circle.
      const T w_length = std::sqrt(w_length_sq);
      const V unit_w = w / w_length;
      direction = V{unit_w.y, -unit_w.x};
      u = (combined_radius * inv_th - w_length) * unit_w;
    } else {
      // Project on the legs.
      const T leg = std::sqrt(dist_sq - combined_radius_sq);
      if (det(rel_pos, w) > T(0)) {
        // Project on the left leg.
        direction =
            V{rel_pos.x * leg - rel_pos.y * combined_radius, rel_pos.x * combined_radius + rel_pos.y * leg} / dist_sq;
      } else {
        // Project on the right leg.
        direction = -(V{rel_pos.x * leg + rel_pos.y * combined_radius, -rel_pos.x * combined_radius + rel_pos.y * leg} /
                      dist_sq);
      }
      u = dot(rel_vel, direction) * direction - rel_vel;
    }
    return;
  }
  // Collision: project on the cut-off circle of time time_step,
  // u = (combinedRadius * invTimeStep) * w_hat - w.
  const V w = rel_vel - inv_dt * rel_pos;
  const T w_length = norm(w);
  V unit_w;
  if (w_length > T(0)) {
    unit_w = w / w_length;
  } else if (norm_sq(rel_pos) > T(0)) {
    unit_w = -normalized(rel_pos);  // Degenerate w: push straight apart.
  } else {
    unit_w = V{a_first ? T(-1) : T(1), T(0)};  // Coincident centres: opposite pushes.
  }
  direction = V{unit_w.y, -unit_w.x};
  u = (combined_radius * inv_dt - w_length) * unit_w;
}

void OrcaSolver::Impl::agent_lines(std::span<const OrcaAgent> agents, int self, double time_step, Scratch& s) const {
  const OrcaAgent& a = agents[self];
  const double radius = a.radius + params.radius_margin;
  const double inv_th = 1.0 / params.time_horizon;
  const double inv_dt = 1.0 / time_step;
  for (const auto& [dist_sq, j] : s.neighbors.items) {
    const OrcaAgent& b = agents[j];
    const bool b_static = b.stopped && params.stopped_as_obstacle;
    Line line;
    Vec2 u;
    agent_half_plane(b.position - a.position, b_static ? a.velocity : a.velocity - b.velocity, dist_sq,
                     radius + b.radius + params.radius_margin, inv_th, inv_dt, self < j, line.direction, u);
    line.point = a.velocity + (b_static ? 1.0 : 0.5) * u;
    s.lines.push_back(line);
  }
}

Vec2 OrcaSolver::Impl::solve_float(std::span<const OrcaAgent> agents, int self, double time_step,
                                   std::size_t num_obst_lines, Scratch& s) const {
  // As RVO2 sees the agents: every input rounded to float, then float arithmetic only.
  const OrcaAgent& a = agents[self];
  const Vec2f pos = to_float(a.position), vel = to_float(a.velocity);
  const float radius = static_cast<float>(a.radius + params.radius_margin);
  const float inv_th = 1.0f / static_cast<float>(params.time_horizon);
  const float inv_dt = 1.0f / static_cast<float>(time_step);
  s.lines_f.clear();
  for (std::size_t k = 0; k < num_obst_lines; ++k)
    s.lines_f.push_back({to_float(s.lines[k].point), to_float(s.lines[k].direction)});
  // RVO2's neighbour order: float distance, ties in agent order.
  s.neighbors_f.clear();
  for (const auto& [unused_dist_sq, j] : s.neighbors.items)
    s.neighbors_f.emplace_back(norm_sq(pos - to_float(agents[j].position)), j);
  std::sort(s.neighbors_f.begin(), s.neighbors_f.end());
  for (const auto& [unused_dist_sq, j] : s.neighbors_f) {
    const OrcaAgent& b = agents[j];
    const Vec2f rel_pos = to_float(b.position) - pos;
    const bool b_static = b.stopped && params.stopped_as_obstacle;
    LineT<Vec2f> line;
    Vec2f u;
    agent_half_plane(rel_pos, b_static ? vel : vel - to_float(b.velocity), norm_sq(rel_pos),
                     radius + static_cast<float>(b.radius + params.radius_margin), inv_th, inv_dt, self < j,
                     line.direction, u);
    line.point = vel + (b_static ? 1.0f : 0.5f) * u;
    s.lines_f.push_back(line);
  }
  const float max_speed = static_cast<float>(a.max_speed);
  Vec2f v;
  const std::size_t fail = linear_program2(s.lines_f, max_speed, to_float(a.pref_velocity), false, v);
  if (fail < s.lines_f.size()) linear_program3(s.lines_f, num_obst_lines, fail, max_speed, v, s.proj_lines_f);
  return {v.x, v.y};
}

OrcaSolver::OrcaSolver(const OrcaParams& params, std::span<const Obstacle> obstacles)
    : impl_(std::make_unique<Impl>()) {
  auto check = [](bool ok, const char* name, double value, const char* allowed) {
    if (!ok) throw InputError({}, std::string("orca.") + name + " = " + fmt_double(value) + " is invalid; " + allowed);
  };
  const OrcaParams& p = params;
  check(std::isfinite(p.neighbor_dist) && p.neighbor_dist >= 0.0, "neighbor_dist", p.neighbor_dist, "a finite m >= 0");
  check(p.max_neighbors >= 0, "max_neighbors", p.max_neighbors, "an integer >= 0");
  check(std::isfinite(p.time_horizon) && p.time_horizon > 0.0, "time_horizon", p.time_horizon, "a finite s > 0");
  check(std::isfinite(p.time_horizon_obst) && p.time_horizon_obst > 0.0, "time_horizon_obst", p.time_horizon_obst,
        "a finite s > 0");
  check(std::isfinite(p.radius_margin) && p.radius_margin >= 0.0, "radius_margin", p.radius_margin, "a finite m >= 0");
  impl_->params = params;
  for (const Obstacle& ob : obstacles) impl_->add_obstacle(ob);
  impl_->grid.build(impl_->vertices);
}

OrcaSolver::~OrcaSolver() = default;
OrcaSolver::OrcaSolver(OrcaSolver&&) noexcept = default;
OrcaSolver& OrcaSolver::operator=(OrcaSolver&&) noexcept = default;

const OrcaParams& OrcaSolver::params() const { return impl_->params; }

void OrcaSolver::compute(std::span<const OrcaAgent> agents, std::span<const int> ids, double time_step,
                         std::span<Vec2> out) const {
  assert(out.size() == ids.size());
  assert(time_step > 0.0);
  const Impl& m = *impl_;
  // The tree and the buffers are rebuilt from scratch at every call, in storage kept by
  // this thread (compute is const and a solver may be shared): no allocation per step once
  // the buffers have grown to the crowd's size.
  struct Workspace {
    AgentTree tree;
    Scratch s;
    std::vector<int> rank;
    std::vector<std::pair<int, int>> visit;  // (rank, k)
  };
  thread_local Workspace ws;
  AgentTree& tree = ws.tree;
  Scratch& s = ws.s;
  tree.build(agents);
  s.seen.assign(m.vertices.size(), 0u);
  const double neighbor_dist_sq = sqr(m.params.neighbor_dist);

  // Visit the agents in the tree's spatial order (neighbouring queries touch the same
  // memory); every agent's result is independent of the visiting order.
  std::vector<int>& rank = ws.rank;
  rank.assign(agents.size(), static_cast<int>(agents.size()));
  for (std::size_t r = 0; r < tree.order().size(); ++r) rank[tree.order()[r]] = static_cast<int>(r);
  std::vector<std::pair<int, int>>& visit = ws.visit;
  visit.resize(ids.size());
  for (std::size_t k = 0; k < ids.size(); ++k) {
    assert(ids[k] >= 0 && static_cast<std::size_t>(ids[k]) < agents.size());
    visit[k] = {rank[ids[k]], static_cast<int>(k)};
  }
  std::sort(visit.begin(), visit.end());

  for (const auto& [unused_rank, k] : visit) {
    const int id = ids[k];
    const OrcaAgent& a = agents[id];
    assert(is_finite(a.position) && is_finite(a.velocity) && is_finite(a.pref_velocity));
    const double radius = a.radius + m.params.radius_margin;

    s.lines.clear();
    if (!m.vertices.empty()) m.obstacle_lines(a, radius, s, static_cast<unsigned>(k + 1));
    const std::size_t num_obst_lines = s.lines.size();

    s.neighbors.reset(static_cast<std::size_t>(m.params.max_neighbors), neighbor_dist_sq);
    tree.query(id, rank[id] < static_cast<int>(tree.order().size()) ? rank[id] : -1, a.position, s.neighbors);
    if (m.params.float_arithmetic) {
      out[k] = m.solve_float(agents, id, time_step, num_obst_lines, s);
      continue;
    }
    m.agent_lines(agents, id, time_step, s);

    Vec2 v;
    const std::size_t fail = linear_program2(s.lines, a.max_speed, a.pref_velocity, false, v);
    if (fail < s.lines.size()) linear_program3(s.lines, num_obst_lines, fail, a.max_speed, v, s.proj_lines);
    out[k] = v;
  }
}

}  // namespace cg
