#pragma once
// The project's figures, in the style of the CrowdGAIL paper's: white background, agents
// as filled circles with their real radius, obstacles grey, starts as light-blue discs,
// goals as green triangles, expert paths solid and learned-agent paths dashed, collisions
// (red) and comfort violations (orange) from the FCL audit, axes in metres, a legend, a
// title and time labels. Every function draws on a caller's Canvas (one OSMesa context
// reused for many figures or frames) and is deterministic.
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "render/canvas.h"
#include "render/image.h"
#include "sim/audit.h"
#include "sim/scene.h"
#include "sim/trajectory.h"
#include "sim/vec2.h"

namespace cg::render {

/// World metres (x right, y up) to canvas pixels (x right, y down), equal aspect.
struct WorldToPixel {
  double scale = 1.0;  ///< pixels per metre
  Vec2 offset;         ///< pixel position of the world origin (0, 0)

  /// Fits `world` into the pixel rectangle [left, left+width] x [top, top+height],
  /// centred, the same scale on both axes.
  static WorldToPixel fit(const Bounds& world, double left, double top, double width, double height);
  /// Pixel position of world point w: (offset.x + scale * w.x, offset.y - scale * w.y).
  Vec2 operator()(Vec2 w) const { return {offset.x + scale * w.x, offset.y - scale * w.y}; }
  /// World point at pixel p (inverse of operator()).
  Vec2 to_world(Vec2 p) const { return {(p.x - offset.x) / scale, (offset.y - p.y) / scale}; }
  /// The integer pixel (column, row) containing world point w.
  std::pair<int, int> pixel(Vec2 w) const;
};

/// Colours of the figure style.
namespace palette {
inline constexpr Color kBackground{255, 255, 255};
inline constexpr Color kObstacle{128, 128, 128};
inline constexpr Color kStart{158, 202, 225};     ///< light blue
inline constexpr Color kGoal{44, 160, 44};        ///< green
inline constexpr Color kStripAgent{214, 39, 40};  ///< Figure 6's red agents
inline constexpr Color kCollision{228, 26, 28};   ///< red
inline constexpr Color kComfort{255, 127, 0};     ///< orange
inline constexpr Color kText{0, 0, 0};
inline constexpr Color kAxis{60, 60, 60};
/// Colour of agent (or group) k: matplotlib's tab10 cycle.
Color series(int k);
}  // namespace palette

/// One set of trajectories of an episode, drawn as one method.
struct Layer {
  std::string label;                           ///< legend text ("expert", "CrowdGAIL").
  std::vector<const AgentTrajectory*> agents;  ///< by agent id (pointers stay the caller's).
  bool dashed = false;                         ///< learned agents dashed, experts solid.
  const AuditReport* audit = nullptr;          ///< events of this layer, optional.
};

/// Smallest axis-aligned box holding the scene's obstacles and bounds, the layers'
/// points, goals and radii, plus `margin` metres on every side.
Bounds extent(const Scene* scene, const std::vector<Layer>& layers, double margin = 0.5);

/// Agent position (m) at time t (s), linearly interpolated between control steps; nothing
/// before it entered (more than half a step before its first point); the last point after the
/// end, or nothing once the agent left the world (its trajectory ends more than half a step
/// before `episode_end`).
std::optional<Vec2> position_at(const AgentTrajectory& agent, double t, double episode_end);

/// Time (s) of the last point of any trajectory of the layers.
double episode_duration(const std::vector<Layer>& layers);

struct FigureOptions {
  int width = 800;                                    ///< pixels
  int height = 800;                                   ///< pixels
  std::string title;                                  ///< empty: no title line
  bool comfort_rings = false;                         ///< draw each agent's comfort distance as a faint ring
  double comfort_distance = kDefaultComfortDistance;  ///< m, for the rings
};

/// `render scene`: the agents of one episode before it runs: obstacles, each agent at its
/// start with its real radius (group colour), a faint arrow to its goal triangle, comfort
/// rings (always on here), axes and the title ("NAME, seed S" by default).
void draw_scene_preview(Canvas& canvas, const Scene& scene, const std::vector<AgentDef>& agents, std::uint64_t seed,
                        const FigureOptions& options, Image& out);

/// Figure 5: one panel per rollout layer, side by side, each with the expert layer (solid)
/// and that method (dashed), starts and goals, audit highlights, and one shared legend.
/// options.width/height are the whole figure's size.
void draw_panels(Canvas& canvas, const Scene* scene, const Layer& expert, const std::vector<Layer>& rollouts,
                 const FigureOptions& options, Image& out);

/// Figure 6: `frames` snapshots along time, one row per layer: red agent circles at the
/// frame time, their paths so far, green goals, the time above each frame, the layer's
/// label at the left of its row. Each frame is cell x cell pixels (the strip is
/// frames*cell x rows*cell).
void draw_strip(Canvas& canvas, const Scene* scene, const std::vector<Layer>& rows, int frames, int cell, Image& out);

/// One frame of an episode at time t (s): layer 0's agents as filled circles, later layers'
/// as outlines (ghosts); each layer's path up to t (dashed or solid by layer), starts,
/// goals, audit highlights of the step at t, axes, legend and the time label. `world` and
/// `view` are computed once per episode by the caller (extent() and WorldToPixel::fit via
/// frame_view()) so every frame of a video shares one mapping.
void draw_episode_frame(Canvas& canvas, const Scene* scene, const std::vector<Layer>& layers, double t,
                        const WorldToPixel& view, const FigureOptions& options, Image& out);
/// Frames 0 .. count-1 of an episode, frame k at time time_s(k) (s), each drawn as
/// draw_episode_frame draws it into `image` and handed to sink(k, image), in order. Frame k+1
/// is queued (tessellated on the CPU) while llvmpipe's threads rasterise frame k
/// (Canvas::finish_async), instead of after it. The sink may swap `image`'s buffer for
/// another (AsyncPngWriter::submit does).
void draw_episode_frames(Canvas& canvas, const Scene* scene, const std::vector<Layer>& layers, int count,
                         const std::function<double(int)>& time_s, const WorldToPixel& view,
                         const FigureOptions& options, Image& image, const std::function<void(int, Image&)>& sink);
/// The mapping draw_episode_frame uses for a canvas of options' size: the plot area
/// inside the axes, title and legend margins.
WorldToPixel frame_view(const Bounds& world, const FigureOptions& options);

/// One bar of a chart: a method's mean and standard deviation on a metric.
struct ChartBar {
  std::string method;
  std::string metric;
  double mean = 0;
  double std = 0;
};
/// Reads "method,metric,mean,std" CSV (header first, any column order, extra columns
/// ignored); throws InputError at FILE:LINE:COLUMN on missing columns or bad numbers.
std::vector<ChartBar> read_chart_csv(const std::string& path);
/// Figures 3 and 4: one group (its own y axis) per metric in order of first appearance,
/// one bar per method in a fixed colour, error bars of +-std, the mean printed above
/// each bar, a legend of methods and the title.
void draw_chart(Canvas& canvas, const std::vector<ChartBar>& bars, const FigureOptions& options, Image& out);

}  // namespace cg::render
