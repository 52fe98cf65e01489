#include "render/figure.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <numbers>
#include <set>
#include <string_view>

#include "sim/util/atomic_file.h"
#include "sim/util/csv.h"
#include "sim/util/errors.h"

namespace cg::render {

WorldToPixel WorldToPixel::fit(const Bounds& world, double left, double top, double width, double height) {
  const double ww = std::max(world.xmax - world.xmin, 1e-9), wh = std::max(world.ymax - world.ymin, 1e-9);
  WorldToPixel m;
  m.scale = std::min(width / ww, height / wh);
  // Centre the world box in the pixel rectangle.
  const double cx = (world.xmin + world.xmax) / 2, cy = (world.ymin + world.ymax) / 2;
  m.offset = {left + width / 2 - m.scale * cx, top + height / 2 + m.scale * cy};
  return m;
}

std::pair<int, int> WorldToPixel::pixel(Vec2 w) const {
  const Vec2 p = (*this)(w);
  return {static_cast<int>(std::floor(p.x)), static_cast<int>(std::floor(p.y))};
}

namespace palette {
Color series(int k) {
  static constexpr Color tab10[] = {{31, 119, 180}, {255, 127, 14},  {44, 160, 44},   {214, 39, 40},  {148, 103, 189},
                                    {140, 86, 75},  {227, 119, 194}, {127, 127, 127}, {188, 189, 34}, {23, 190, 207}};
  return tab10[((k % 10) + 10) % 10];
}
}  // namespace palette

namespace {

using namespace palette;

constexpr double kInf = std::numeric_limits<double>::infinity();

struct Rect {
  double left = 0, top = 0, width = 0, height = 0;
  double right() const { return left + width; }
  double bottom() const { return top + height; }
};

/// Text sizes (pixels) for a figure whose smaller side is `side` pixels.
struct Fonts {
  double base, title, tick;
  explicit Fonts(double side) {
    base = std::clamp(side / 55.0, 10.0, 18.0);
    title = std::round(base * 1.25);
    tick = std::round(base * 0.85);
    base = std::round(base);
  }
};

void grow(Bounds& b, Vec2 p, double r = 0) {
  b.xmin = std::min(b.xmin, p.x - r);
  b.xmax = std::max(b.xmax, p.x + r);
  b.ymin = std::min(b.ymin, p.y - r);
  b.ymax = std::max(b.ymax, p.y + r);
}
Bounds empty_bounds() { return {kInf, kInf, -kInf, -kInf}; }
Bounds finish_bounds(Bounds b, double margin) {
  if (!(b.xmin <= b.xmax)) b = {-1, -1, 1, 1};
  return {b.xmin - margin, b.ymin - margin, b.xmax + margin, b.ymax + margin};
}
void grow_scene(Bounds& b, const Scene* scene) {
  if (!scene) return;
  if (scene->bounds) {
    grow(b, {scene->bounds->xmin, scene->bounds->ymin});
    grow(b, {scene->bounds->xmax, scene->bounds->ymax});
  }
  for (const Obstacle& o : scene->obstacles)
    for (const Vec2& v : o.vertices) grow(b, v);
}

/// Tick spacing (a 1, 2 or 5 times a power of ten) giving at most `max_ticks` ticks over `range`.
double nice_step(double range, int max_ticks) {
  const double raw = range / std::max(1, max_ticks);
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (m * p >= raw) return m * p;
  return 10 * p;
}
std::string format_number(double v, double step) {
  const int decimals = std::max(0, static_cast<int>(-std::floor(std::log10(step) + 1e-9)));
  if (std::abs(v) < step * 1e-6) v = 0;  // no "-0"
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  std::string s = buf;
  if (!s.empty() && s[0] == '-') s = "\u2212" + s.substr(1);  // typographic minus
  return s;
}
std::string format_time(double t) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "t = %.2f s", std::abs(t) < 5e-3 ? 0.0 : t);
  return buf;
}
std::string format_value(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, std::abs(v) >= 1000 ? "%.0f" : "%.3g", v);
  std::string s = buf;
  if (!s.empty() && s[0] == '-') s = "\u2212" + s.substr(1);
  return s;
}

/// Frame around `plot`, ticks in metres on the bottom and left edges, labels "x (m)", "y (m)".
void draw_axes(Canvas& c, const WorldToPixel& view, const Rect& plot, const Fonts& f, bool labels = true) {
  const Vec2 w0 = view.to_world({plot.left, plot.bottom()}), w1 = view.to_world({plot.right(), plot.top});
  const double tick_len = std::round(f.base * 0.35);
  const int max_ticks = std::max(2, static_cast<int>(std::min(plot.width, plot.height) / (f.tick * 4.5)));
  const double step = nice_step(std::max(w1.x - w0.x, w1.y - w0.y), max_ticks);
  for (double x = std::ceil(w0.x / step) * step; x <= w1.x + 1e-9; x += step) {
    const double px = std::round(view({x, 0}).x) + 0.5;
    c.line({px, plot.bottom()}, {px, plot.bottom() + tick_len}, 1.0, kAxis);
    c.text({px, plot.bottom() + tick_len + 2}, format_number(x, step), f.tick, kText, Align::Center, Align::Start);
  }
  for (double y = std::ceil(w0.y / step) * step; y <= w1.y + 1e-9; y += step) {
    const double py = std::round(view({0, y}).y) + 0.5;
    c.line({plot.left - tick_len, py}, {plot.left, py}, 1.0, kAxis);
    c.text({plot.left - tick_len - 3, py}, format_number(y, step), f.tick, kText, Align::End, Align::Center);
  }
  const Vec2 box[] = {
      {plot.left, plot.top}, {plot.right(), plot.top}, {plot.right(), plot.bottom()}, {plot.left, plot.bottom()}};
  c.outline(box, 1.0, kAxis);
  if (labels) {
    c.text({plot.left + plot.width / 2, plot.bottom() + tick_len + f.tick * 2.4}, "x (m)", f.base, kText, Align::Center,
           Align::Start);
    c.text({plot.left - tick_len - f.tick * 3.2, plot.top + plot.height / 2}, "y (m)", f.base, kText, Align::Center,
           Align::End, true);
  }
}

void draw_obstacles(Canvas& c, const Scene* scene, const WorldToPixel& view) {
  if (!scene) return;
  std::vector<Vec2> px;
  for (const Obstacle& o : scene->obstacles) {
    px.clear();
    for (const Vec2& v : o.vertices) px.push_back(view(v));
    if (o.kind == Obstacle::Kind::Segment || px.size() == 2) {
      if (px.size() >= 2) c.line(px[0], px[1], std::max(3.0, 0.06 * view.scale), kObstacle);
    } else {
      c.fill_convex(px, kObstacle);
    }
  }
}

/// Equilateral triangle pointing up, its centroid at p, side `side` pixels.
void draw_goal(Canvas& c, Vec2 p, double side, Color color = kGoal) {
  const double h = side / std::sqrt(3.0);
  c.fill_triangle({p.x, p.y - h}, {p.x - side / 2, p.y + h / 2}, {p.x + side / 2, p.y + h / 2}, color);
}
double goal_side(const WorldToPixel& view) { return std::clamp(0.45 * view.scale, 9.0, 22.0); }

/// The path of `a` from its start up to time t (s), in pixels.
void path_until(const AgentTrajectory& a, double t, const WorldToPixel& view, std::vector<Vec2>& out) {
  out.clear();
  for (std::size_t i = 0; i < a.points.size(); ++i) {
    const TrajectoryPoint& p = a.points[i];
    if (p.t <= t) {
      out.push_back(view(p.position));
    } else {
      if (i > 0) {
        const TrajectoryPoint& q = a.points[i - 1];
        const double s = (t - q.t) / (p.t - q.t);
        out.push_back(view(q.position + (p.position - q.position) * s));
      }
      break;
    }
  }
}

/// Groups in one colour each; when any agent is grouped, the ungrouped ones are dark grey
/// (so a group's colour never also names a single agent); otherwise one colour per agent.
Color identity_color(int id, int group, bool grouped) {
  if (!grouped) return series(id);
  return group >= 0 ? series(group) : Color{90, 90, 90};
}
bool any_grouped(const Layer& l) {
  return std::any_of(l.agents.begin(), l.agents.end(), [](const AgentTrajectory* a) { return a->group >= 0; });
}

const AgentTrajectory* find_agent(const Layer& layer, int id) {
  for (const AgentTrajectory* a : layer.agents)
    if (a->agent == id) return a;
  return nullptr;
}
std::optional<Vec2> position_at_step(const AgentTrajectory& a, int step) {
  const auto it = std::lower_bound(a.points.begin(), a.points.end(), step,
                                   [](const TrajectoryPoint& p, int s) { return p.step < s; });
  if (it == a.points.end() || it->step != step) return std::nullopt;
  return it->position;
}

/// Rings around the agents of audit events: those of `step`, or for step < 0 (static
/// figures) each run of consecutive event steps of an agent once, at its first step, so a
/// long violation is one ring rather than a smear.
void draw_audit(Canvas& c, const Layer& layer, const WorldToPixel& view, int step, double width) {
  if (!layer.audit || layer.agents.empty()) return;
  const int episode = layer.agents.front()->episode;
  const auto mark = [&](const std::vector<AuditEvent>& events, Color color) {
    std::set<std::pair<int, int>> seen;  // (agent, step) with an event of this kind
    for (const AuditEvent& e : events) {
      if (e.episode != episode) continue;
      for (int id : {e.a, e.b})
        if (id >= 0) seen.insert({id, e.step});
    }
    for (const auto& [id, s] : seen) {
      if (step >= 0 ? s != step : seen.count({id, s - 1}) > 0) continue;
      const AgentTrajectory* a = find_agent(layer, id);
      if (!a) continue;
      if (const auto p = position_at_step(*a, s)) c.ring(view(*p), a->radius * view.scale + width, width, color);
    }
  };
  mark(layer.audit->comfort_violations, kComfort);
  mark(layer.audit->collisions, kCollision);
}

bool has_events(const Layer& layer, bool collisions) {
  if (!layer.audit || layer.agents.empty()) return false;
  const int episode = layer.agents.front()->episode;
  const auto& ev = collisions ? layer.audit->collisions : layer.audit->comfort_violations;
  return std::any_of(ev.begin(), ev.end(), [&](const AuditEvent& e) { return e.episode == episode; });
}

// A legend: a row (or rows) of symbol + label entries, centred horizontally.
struct LegendEntry {
  enum class Symbol { Solid, Dashed, Disc, Triangle, Ring, Swatch } symbol;
  Color color;
  std::string label;
};

/// Draws the entries centred in [left, left+width] starting at row top `top`; returns the height used.
double draw_legend(Canvas& c, const std::vector<LegendEntry>& entries, double left, double width, double top,
                   const Fonts& f) {
  const double sym = f.base * 2.0, pad = f.base * 0.5, gap = f.base * 1.4, row_h = f.base * 1.6;
  std::vector<std::vector<std::size_t>> rows(1);
  std::vector<double> row_w(1, 0);
  for (std::size_t i = 0; i < entries.size(); ++i) {
    const double w = sym + pad + c.text_width(entries[i].label, f.base);
    if (!rows.back().empty() && row_w.back() + gap + w > width) {
      rows.emplace_back();
      row_w.push_back(0);
    }
    row_w.back() += (rows.back().empty() ? 0 : gap) + w;
    rows.back().push_back(i);
  }
  for (std::size_t r = 0; r < rows.size(); ++r) {
    double x = std::round(left + (width - row_w[r]) / 2);
    const double cy = std::round(top + row_h * (r + 0.5));
    for (std::size_t i : rows[r]) {
      const LegendEntry& e = entries[i];
      const Vec2 mid{x + sym / 2, cy};
      switch (e.symbol) {
        case LegendEntry::Symbol::Solid: c.line({x, cy}, {x + sym, cy}, 2.0, e.color); break;
        case LegendEntry::Symbol::Dashed: {
          const Vec2 pts[] = {{x, cy}, {x + sym, cy}};
          c.polyline(pts, 2.0, e.color, sym / 4.5, sym / 9);
          break;
        }
        case LegendEntry::Symbol::Disc: c.fill_circle(mid, f.base * 0.45, e.color); break;
        case LegendEntry::Symbol::Triangle: draw_goal(c, mid, f.base * 0.95, e.color); break;
        case LegendEntry::Symbol::Ring: c.ring(mid, f.base * 0.42, 2.0, e.color); break;
        case LegendEntry::Symbol::Swatch:
          c.fill_rect({x + sym * 0.2, cy - f.base * 0.45}, {x + sym * 0.8, cy + f.base * 0.45}, e.color);
          break;
      }
      c.text({x + sym + pad, cy}, e.label, f.base, kText, Align::Start, Align::Center);
      x += sym + pad + c.text_width(e.label, f.base) + gap;
    }
  }
  return row_h * static_cast<double>(rows.size());
}

/// Legend rows needed (an estimate before drawing, for layout).
int legend_rows(Canvas& c, const std::vector<LegendEntry>& entries, double width, const Fonts& f) {
  const double sym = f.base * 2.0, pad = f.base * 0.5, gap = f.base * 1.4;
  int rows = 1;
  double w = 0;
  for (const LegendEntry& e : entries) {
    const double ew = sym + pad + c.text_width(e.label, f.base);
    if (w > 0 && w + gap + ew > width) {
      ++rows;
      w = 0;
    }
    w += (w > 0 ? gap : 0) + ew;
  }
  return rows;
}

std::vector<LegendEntry> trajectory_legend(const std::vector<const Layer*>& layers) {
  std::vector<LegendEntry> e;
  bool collisions = false, comfort = false;
  for (const Layer* l : layers) {
    e.push_back({l->dashed ? LegendEntry::Symbol::Dashed : LegendEntry::Symbol::Solid, kAxis, l->label});
    collisions = collisions || has_events(*l, true);
    comfort = comfort || has_events(*l, false);
  }
  e.push_back({LegendEntry::Symbol::Disc, kStart, "start"});
  e.push_back({LegendEntry::Symbol::Triangle, kGoal, "goal"});
  if (collisions) e.push_back({LegendEntry::Symbol::Ring, kCollision, "collision"});
  if (comfort) e.push_back({LegendEntry::Symbol::Ring, kComfort, "comfort violation"});
  return e;
}

/// Plot rectangle of a single-plot figure: room for the title above and the tick labels,
/// axis labels and `legend_rows` legend rows below and left.
Rect plot_rect(double left, double top, double width, double height, const Fonts& f, bool title, int legend_rows) {
  const double m_left = f.tick * 4.6 + f.base * 1.2, m_right = f.base * 1.0;
  const double m_top = title ? f.title * 2.2 : f.base * 1.0;
  const double m_bottom = f.tick * 2.2 + f.base * 2.2 + f.base * 1.6 * legend_rows + f.base * 0.6;
  return {left + m_left, top + m_top, std::max(10.0, width - m_left - m_right),
          std::max(10.0, height - m_top - m_bottom)};
}

void draw_starts_goals(Canvas& c, const Layer& layer, const WorldToPixel& view) {
  for (const AgentTrajectory* a : layer.agents)
    if (!a->points.empty()) c.fill_circle(view(a->points.front().position), a->radius * view.scale, kStart);
}
void draw_goals(Canvas& c, const Layer& layer, const WorldToPixel& view) {
  const double side = goal_side(view);
  for (const AgentTrajectory* a : layer.agents) draw_goal(c, view(a->goal), side);
}

void draw_paths(Canvas& c, const Layer& layer, const WorldToPixel& view, double t, double width,
                std::optional<Color> color = std::nullopt) {
  std::vector<Vec2> pts;
  const bool grouped = any_grouped(layer);
  for (const AgentTrajectory* a : layer.agents) {
    path_until(*a, t, view, pts);
    const Color col = color ? *color : identity_color(a->agent, a->group, grouped);
    if (layer.dashed) {
      c.polyline(pts, width, col, width * 3.5, width * 2.5);
    } else {
      c.polyline(pts, width, col);
    }
  }
}

}  // namespace

Bounds extent(const Scene* scene, const std::vector<Layer>& layers, double margin) {
  Bounds b = empty_bounds();
  grow_scene(b, scene);
  for (const Layer& l : layers)
    for (const AgentTrajectory* a : l.agents) {
      grow(b, a->goal, a->radius);
      for (const TrajectoryPoint& p : a->points) grow(b, p.position, a->radius);
    }
  return finish_bounds(b, margin);
}

std::optional<Vec2> position_at(const AgentTrajectory& a, double t, double episode_end) {
  if (a.points.empty()) return std::nullopt;
  const double dt = a.points.size() > 1 ? a.points[1].t - a.points[0].t : 0.0;  // s between rows
  if (t < a.points.front().t - dt / 2 - 1e-9) return std::nullopt;  // it has not entered yet
  if (t <= a.points.front().t) return a.points.front().position;
  const TrajectoryPoint& last = a.points.back();
  if (t >= last.t) {
    if (last.t < episode_end - dt / 2 - 1e-9 && t > last.t + dt / 2) return std::nullopt;  // it left the world
    return last.position;
  }
  const auto it = std::upper_bound(a.points.begin(), a.points.end(), t,
                                   [](double tt, const TrajectoryPoint& p) { return tt < p.t; });
  const TrajectoryPoint& q = *(it - 1);
  const TrajectoryPoint& p = *it;
  const double s = (t - q.t) / (p.t - q.t);
  return q.position + (p.position - q.position) * s;
}

double episode_duration(const std::vector<Layer>& layers) {
  double t = 0;
  for (const Layer& l : layers)
    for (const AgentTrajectory* a : l.agents)
      if (!a->points.empty()) t = std::max(t, a->points.back().t);
  return t;
}

void draw_scene_preview(Canvas& c, const Scene& scene, const std::vector<AgentDef>& agents, std::uint64_t seed,
                        const FigureOptions& o, Image& out) {
  c.resize(o.width, o.height);
  c.clear(kBackground);
  const Fonts f(std::min(o.width, o.height));
  Bounds b = empty_bounds();
  grow_scene(b, &scene);
  for (const AgentDef& a : agents) {
    grow(b, a.start, a.radius + a.comfort_distance);
    grow(b, a.goal, a.radius);
  }
  const std::string title =
      o.title.empty() ? scene.name + ", seed " + std::to_string(seed) + ", " + std::to_string(agents.size()) + " agents"
                      : o.title;
  std::vector<LegendEntry> legend = {{LegendEntry::Symbol::Disc, series(0), "agent at start (radius to scale)"},
                                     {LegendEntry::Symbol::Ring, {150, 150, 150}, "comfort distance"},
                                     {LegendEntry::Symbol::Triangle, kGoal, "goal"}};
  if (!scene.obstacles.empty()) legend.push_back({LegendEntry::Symbol::Swatch, kObstacle, "obstacle"});
  const int lrows = legend_rows(c, legend, o.width * 0.9, f);
  const Rect plot = plot_rect(0, 0, o.width, o.height, f, true, lrows);
  const WorldToPixel view = WorldToPixel::fit(finish_bounds(b, 0.5), plot.left, plot.top, plot.width, plot.height);
  if (scene.bounds) {
    const Bounds& s = *scene.bounds;
    const Vec2 box[] = {view({s.xmin, s.ymin}), view({s.xmax, s.ymin}), view({s.xmax, s.ymax}), view({s.xmin, s.ymax})};
    c.outline(box, 1.0, {200, 200, 200});
  }
  // Faint arrows start -> goal, under everything else.
  const Color arrow{190, 190, 190};
  for (const AgentDef& a : agents) {
    const Vec2 s = view(a.start), g = view(a.goal);
    const Vec2 d = g - s;
    const double len = norm(d);
    if (len < 1e-6) continue;
    const Vec2 u = d / len, n{-u.y, u.x};
    const double head = std::clamp(0.25 * view.scale, 6.0, 14.0);
    const Vec2 tip = g - u * (goal_side(view) * 0.6);
    if (norm(tip - s) > head) {
      c.line(s, tip - u * head * 0.8, 1.5, arrow);
      c.fill_triangle(tip, tip - u * head + n * (head * 0.45), tip - u * head - n * (head * 0.45), arrow);
    }
  }
  draw_obstacles(c, &scene, view);
  for (const AgentDef& a : agents) draw_goal(c, view(a.goal), goal_side(view));
  const bool grouped = std::any_of(agents.begin(), agents.end(), [](const AgentDef& a) { return a.group >= 0; });
  for (const AgentDef& a : agents) {
    const Color col = identity_color(a.id, a.group, grouped);
    const Vec2 p = view(a.start);
    c.ring(p, (a.radius + a.comfort_distance) * view.scale, 1.0, {150, 150, 150});
    c.fill_circle(p, a.radius * view.scale, col);
    if (a.role == "robot") c.ring(p, a.radius * view.scale, 2.0, kText);
  }
  draw_axes(c, view, plot, f);
  c.text({o.width / 2.0, f.title * 0.9}, title, f.title, kText, Align::Center, Align::Start);
  draw_legend(c, legend, o.width * 0.05, o.width * 0.9, o.height - f.base * 1.6 * lrows - f.base * 0.5, f);
  c.finish(out);
}

void draw_panels(Canvas& c, const Scene* scene, const Layer& expert, const std::vector<Layer>& rollouts,
                 const FigureOptions& o, Image& out) {
  c.resize(o.width, o.height);
  c.clear(kBackground);
  const int n = std::max<int>(1, static_cast<int>(rollouts.size()));
  const double panel_w = static_cast<double>(o.width) / n;
  const Fonts f(std::min(panel_w, static_cast<double>(o.height)));
  std::vector<Layer> all = rollouts;
  all.push_back(expert);
  const Bounds world = extent(scene, all);
  std::vector<const Layer*> legend_layers = {&expert};
  for (const Layer& r : rollouts) legend_layers.push_back(&r);
  std::vector<LegendEntry> legend = trajectory_legend(legend_layers);
  if (rollouts.size() > 1) {  // one dashed entry for all methods: panel titles name them
    legend.erase(legend.begin() + 2, legend.begin() + 1 + static_cast<std::ptrdiff_t>(rollouts.size()));
    legend[1].label = "method (panel title)";
  }
  const int lrows = legend_rows(c, legend, o.width * 0.95, f);
  const double top = o.title.empty() ? 0 : f.title * 2.0;
  for (int k = 0; k < n; ++k) {
    const double left = panel_w * k;
    Rect plot = plot_rect(left, top, panel_w, o.height - top, f, true, lrows);
    const WorldToPixel view = WorldToPixel::fit(world, plot.left, plot.top, plot.width, plot.height);
    draw_obstacles(c, scene, view);
    draw_starts_goals(c, expert, view);
    const double lw = std::clamp(view.scale * 0.035, 1.5, 3.0);
    draw_paths(c, expert, view, kInf, lw);
    if (k < static_cast<int>(rollouts.size())) {
      draw_paths(c, rollouts[k], view, kInf, lw);
      draw_audit(c, rollouts[k], view, -1, 1.5);
    }
    draw_goals(c, expert, view);
    draw_axes(c, view, plot, f);
    const std::string name = k < static_cast<int>(rollouts.size()) ? rollouts[k].label : expert.label;
    c.text({plot.left + plot.width / 2, top + f.title * 0.7}, name, f.title, kText, Align::Center, Align::Start);
  }
  if (!o.title.empty()) c.text({o.width / 2.0, f.title * 0.6}, o.title, f.title, kText, Align::Center, Align::Start);
  draw_legend(c, legend, o.width * 0.025, o.width * 0.95, o.height - f.base * 1.6 * lrows - f.base * 0.5, f);
  c.finish(out);
}

void draw_strip(Canvas& c, const Scene* scene, const std::vector<Layer>& rows, int frames, int cell, Image& out) {
  const int nrows = std::max<int>(1, static_cast<int>(rows.size()));
  c.resize(frames * cell, nrows * cell);
  c.clear(kBackground);
  const Fonts f(cell);
  const Bounds world = extent(scene, rows);
  const double duration = episode_duration(rows);
  std::vector<Vec2> pts;
  for (int r = 0; r < static_cast<int>(rows.size()); ++r) {
    const Layer& layer = rows[r];
    for (int k = 0; k < frames; ++k) {
      const double t = frames > 1 ? duration * k / (frames - 1) : duration;
      const Rect cellr{static_cast<double>(k * cell), static_cast<double>(r * cell), static_cast<double>(cell),
                       static_cast<double>(cell)};
      const Rect plot{cellr.left + 6, cellr.top + f.title * 2.0, cellr.width - 12, cellr.height - f.title * 2.0 - 6};
      const WorldToPixel view = WorldToPixel::fit(world, plot.left, plot.top, plot.width, plot.height);
      const Vec2 box[] = {
          {plot.left, plot.top}, {plot.right(), plot.top}, {plot.right(), plot.bottom()}, {plot.left, plot.bottom()}};
      c.outline(box, 1.0, {170, 170, 170});
      draw_obstacles(c, scene, view);
      draw_paths(c, layer, view, t, std::clamp(view.scale * 0.03, 1.0, 2.5), Color{240, 150, 150});
      draw_goals(c, layer, view);
      for (const AgentTrajectory* a : layer.agents) {
        if (const auto p = position_at(*a, t, duration)) c.fill_circle(view(*p), a->radius * view.scale, kStripAgent);
      }
      c.text({cellr.left + cellr.width / 2, cellr.top + f.title * 0.6}, format_time(t), f.title, kText, Align::Center,
             Align::Start);
      if (k == 0 && !layer.label.empty()) {
        c.text({plot.left + 6, plot.top + 6}, layer.label, f.title, kText, Align::Start, Align::Start);
      }
    }
  }
  c.finish(out);
}

WorldToPixel frame_view(const Bounds& world, const FigureOptions& o) {
  const Fonts f(std::min(o.width, o.height));
  // Frames reserve two legend rows so the mapping does not depend on the legend's content.
  const Rect plot = plot_rect(0, 0, o.width, o.height, f, !o.title.empty(), 2);
  return WorldToPixel::fit(world, plot.left, plot.top, plot.width, plot.height);
}

namespace {

// Queues one episode frame on the canvas (draw_episode_frame without the finish).
void queue_episode_frame(Canvas& c, const Scene* scene, const std::vector<Layer>& layers, double t,
                         const WorldToPixel& view, const FigureOptions& o) {
  c.resize(o.width, o.height);
  c.clear(kBackground);
  const Fonts f(std::min(o.width, o.height));
  const Rect plot = plot_rect(0, 0, o.width, o.height, f, !o.title.empty(), 2);
  const double duration = episode_duration(layers);
  draw_obstacles(c, scene, view);
  if (!layers.empty()) draw_starts_goals(c, layers.front(), view);
  const double lw = std::clamp(view.scale * 0.03, 1.5, 3.0);
  for (std::size_t i = layers.size(); i-- > 0;) draw_paths(c, layers[i], view, t, lw);
  if (!layers.empty()) draw_goals(c, layers.front(), view);
  for (std::size_t i = layers.size(); i-- > 0;) {
    const bool grouped = any_grouped(layers[i]);
    for (const AgentTrajectory* a : layers[i].agents) {
      const auto p = position_at(*a, t, duration);
      if (!p) continue;
      const Color col = identity_color(a->agent, a->group, grouped);
      if (i == 0) {
        c.fill_circle(view(*p), a->radius * view.scale, col);
        if (o.comfort_rings) c.ring(view(*p), (a->radius + o.comfort_distance) * view.scale, 1.0, {150, 150, 150});
      } else {
        c.ring(view(*p), a->radius * view.scale, 2.0, col);
      }
    }
  }
  // Audit events of the control step nearest to t.
  if (!layers.empty() && !layers.front().agents.empty()) {
    const AgentTrajectory& a0 = *layers.front().agents.front();
    const double dt = a0.points.size() > 1 ? a0.points[1].t - a0.points[0].t : 0.0;
    const int step = dt > 0 ? static_cast<int>(std::lround(t / dt)) : 0;
    for (const Layer& l : layers) draw_audit(c, l, view, step, 3.0);
  }
  // Nothing overhangs the plot area: extent() holds every point and goal grown by its radius
  // plus a margin wider than the rings, so no clipping pass is needed (it would cost a
  // quarter of the frame's fill).
  draw_axes(c, view, plot, f);
  c.text({plot.left + f.base * 0.6, plot.top + f.base * 0.6}, format_time(t), f.base, kText, Align::Start,
         Align::Start);
  if (!o.title.empty()) c.text({o.width / 2.0, f.title * 0.7}, o.title, f.title, kText, Align::Center, Align::Start);
  std::vector<const Layer*> ls;
  for (const Layer& l : layers) ls.push_back(&l);
  const std::vector<LegendEntry> legend = trajectory_legend(ls);
  draw_legend(c, legend, o.width * 0.025, o.width * 0.95, o.height - f.base * 1.6 * 2 - f.base * 0.5, f);
}

}  // namespace

void draw_episode_frame(Canvas& c, const Scene* scene, const std::vector<Layer>& layers, double t,
                        const WorldToPixel& view, const FigureOptions& o, Image& out) {
  queue_episode_frame(c, scene, layers, t, view, o);
  c.finish(out);
}

void draw_episode_frames(Canvas& c, const Scene* scene, const std::vector<Layer>& layers, int count,
                         const std::function<double(int)>& time_s, const WorldToPixel& view, const FigureOptions& o,
                         Image& image, const std::function<void(int, Image&)>& sink) {
  // Frame k is queued before frame k - 1 is read back; the GL calls of frame k come after
  // that read, since llvmpipe's readback waits for every frame it was given.
  try {
    for (int k = 0; k < count; ++k) {
      queue_episode_frame(c, scene, layers, time_s(k), view, o);
      if (k > 0) {
        c.collect(image);
        sink(k - 1, image);
      }
      c.finish_async();
    }
    if (count > 0) {
      c.collect(image);
      sink(count - 1, image);
    }
  } catch (...) {  // a failing sink leaves the canvas usable
    if (c.pending()) c.collect(image);
    throw;
  }
}

// ---- charts ----------------------------------------------------------------------------

std::vector<ChartBar> read_chart_csv(const std::string& path) {
  const std::string text = read_file(path);
  CsvReader csv(text, path);
  std::vector<ChartBar> bars;
  int idx[4] = {-1, -1, -1, -1};
  static constexpr std::string_view kNames[4] = {"method", "metric", "mean", "std"};
  if (!csv.next())
    throw InputError({path, 1, 1}, "empty file; a chart CSV starts with the header method,metric,mean,std");
  for (std::size_t i = 0; i < csv.fields().size(); ++i)
    for (int k = 0; k < 4; ++k)
      if (csv.fields()[i].text == kNames[k]) idx[k] = static_cast<int>(i);
  for (int k = 0; k < 4; ++k)
    if (idx[k] < 0)
      csv.fail(1, "header has no column '" + std::string(kNames[k]) +
                      "'; a chart CSV needs the columns method,metric,mean,std");
  while (csv.next()) {
    const std::vector<CsvField>& fields = csv.fields();
    ChartBar bar;
    for (int k = 0; k < 4; ++k) {
      if (idx[k] >= static_cast<int>(fields.size()))
        csv.fail(csv.end_column(), "row has " + std::to_string(fields.size()) + " fields, the header names column '" +
                                       std::string(kNames[k]) + "' at position " + std::to_string(idx[k] + 1));
      const std::string_view v = fields[idx[k]].text;
      const int col = fields[idx[k]].column;
      if (k < 2) {
        if (v.empty()) csv.fail(col, "empty " + std::string(kNames[k]) + "; a name is required");
        (k == 0 ? bar.method : bar.metric) = std::string(v);
      } else {
        const std::string s(v);
        char* stop = nullptr;
        const double d = s.empty() ? NAN : std::strtod(s.c_str(), &stop);
        if (s.empty() || stop != s.c_str() + s.size() || !std::isfinite(d) || (k == 3 && d < 0)) {
          csv.fail(col, "'" + s + "' is not a valid " + std::string(kNames[k]) +
                            (k == 3 ? "; a finite number >= 0 is allowed" : "; a finite number is allowed"));
        }
        (k == 2 ? bar.mean : bar.std) = d;
      }
    }
    bars.push_back(std::move(bar));
  }
  if (bars.empty()) throw InputError({path, csv.end_line(), 1}, "no data rows after the header");
  return bars;
}

void draw_chart(Canvas& c, const std::vector<ChartBar>& bars, const FigureOptions& o, Image& out) {
  c.resize(o.width, o.height);
  c.clear(kBackground);
  std::vector<std::string> metrics, methods;
  for (const ChartBar& b : bars) {
    if (std::find(metrics.begin(), metrics.end(), b.metric) == metrics.end()) metrics.push_back(b.metric);
    if (std::find(methods.begin(), methods.end(), b.method) == methods.end()) methods.push_back(b.method);
  }
  const int ng = static_cast<int>(metrics.size());
  const double group_w = static_cast<double>(o.width) / std::max(1, ng);
  const Fonts f(std::min(std::max(group_w * 1.3, 300.0), static_cast<double>(o.height)));
  std::vector<LegendEntry> legend;
  for (std::size_t m = 0; m < methods.size(); ++m)
    legend.push_back({LegendEntry::Symbol::Swatch, series(static_cast<int>(m)), methods[m]});
  const int lrows = legend_rows(c, legend, o.width * 0.95, f);
  const double top = o.title.empty() ? f.base : f.title * 2.4;
  const double bottom = o.height - f.base * 1.6 * lrows - f.base * 1.2;
  for (int g = 0; g < ng; ++g) {
    double lo = 0, hi = 0;
    for (const ChartBar& b : bars)
      if (b.metric == metrics[g]) {
        lo = std::min(lo, b.mean - b.std);
        hi = std::max(hi, b.mean + b.std);
      }
    if (hi - lo <= 0) hi = lo + 1;
    const double step = nice_step(hi - lo, 6);
    lo = std::floor(lo / step + 1e-9) * step;
    hi = std::ceil(hi * 1.12 / step - 1e-9) * step;  // headroom above the bars for the printed means
    const Rect plot{group_w * g + f.tick * 4.6 + f.base * 0.6, top + f.title * 1.6,
                    group_w - f.tick * 4.6 - f.base * 1.6, bottom - top - f.title * 1.6 - f.base * 1.0};
    const auto ypx = [&](double v) { return plot.bottom() - (v - lo) / (hi - lo) * plot.height; };
    for (double v = lo; v <= hi + step * 1e-6; v += step) {
      const double py = std::round(ypx(v)) + 0.5;
      c.line({plot.left, py}, {plot.right(), py}, 1.0, {232, 232, 232});
      c.line({plot.left - 4, py}, {plot.left, py}, 1.0, kAxis);
      c.text({plot.left - 7, py}, format_number(v, step), f.tick, kText, Align::End, Align::Center);
    }
    const int nm = static_cast<int>(methods.size());
    const double slot = plot.width / (nm + 0.6);
    const double bar_w = slot * 0.8;
    for (const ChartBar& b : bars) {
      if (b.metric != metrics[g]) continue;
      const int m = static_cast<int>(std::find(methods.begin(), methods.end(), b.method) - methods.begin());
      const double cx = plot.left + slot * (m + 0.8);
      const double y0 = ypx(0), y1 = ypx(b.mean);
      c.fill_rect({cx - bar_w / 2, std::min(y0, y1)}, {cx + bar_w / 2, std::max(y0, y1)}, series(m));
      const double e0 = ypx(b.mean - b.std), e1 = ypx(b.mean + b.std);
      if (b.std > 0) {
        c.line({cx, e0}, {cx, e1}, 1.5, kText);
        c.line({cx - bar_w * 0.2, e0}, {cx + bar_w * 0.2, e0}, 1.5, kText);
        c.line({cx - bar_w * 0.2, e1}, {cx + bar_w * 0.2, e1}, 1.5, kText);
      }
      const double label_y = b.mean >= 0 ? std::min(e1, y1) - 4 : std::max(e0, y1) + 4 + f.tick;
      c.text({cx, label_y}, format_value(b.mean), f.tick, kText, Align::Center, Align::End);
    }
    c.line({plot.left, std::round(ypx(0)) + 0.5}, {plot.right(), std::round(ypx(0)) + 0.5}, 1.0, kAxis);
    c.line({plot.left + 0.5, plot.top}, {plot.left + 0.5, plot.bottom()}, 1.0, kAxis);
    c.text({plot.left + plot.width / 2, top + f.title * 0.3}, metrics[g], f.title, kText, Align::Center, Align::Start);
  }
  if (!o.title.empty()) c.text({o.width / 2.0, f.title * 0.6}, o.title, f.title, kText, Align::Center, Align::Start);
  draw_legend(c, legend, o.width * 0.025, o.width * 0.95, o.height - f.base * 1.6 * lrows - f.base * 0.6, f);
  c.finish(out);
}

}  // namespace cg::render
