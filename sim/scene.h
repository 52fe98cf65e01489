#pragma once
// A scene: the constant description of a world and of how each episode's agents are
// placed (MuJoCo's mjModel to the World's mjData). Parsed from scenes/*.toml; never
// changes after loading. resolve_agents() gives the agents of one episode for a seed.
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "sim/experts/expert_params.h"
#include "sim/util/errors.h"
#include "sim/vec2.h"

namespace cg {

/// What happens to an agent that reaches its goal.
enum class OnGoal {
  Stop,      ///< it halts there (velocity 0) and stays as an obstacle.
  Continue,  ///< its controller keeps steering it to the goal (CrowdNav's humans).
  Remove,    ///< it leaves the world.
};

/// How the World moves the agents (scene key `physics`, docs/simulation.md).
enum class Physics {
  Box2D,      ///< rigid Box2D bodies, contacts resolved: bodies never pass through each other.
  Kinematic,  ///< CrowdNav's model: x += v * dt in double, bodies pass through each other.
};

/// When an episode ends (scene key `episode_end`).
enum class EpisodeEnd {
  AllAgents,      ///< every agent is done, or the time limit.
  CrowdNavRobot,  ///< the robot's episode ends it, by CrowdNav's rules (sim/world.h).
};

/// A static obstacle; every kind is stored as a vertex list (metres).
struct Obstacle {
  enum class Kind { Segment, Box, Polygon };
  Kind kind = Kind::Polygon;
  /// Segment: its 2 end points. Box and Polygon: a convex polygon, counter-clockwise.
  std::vector<Vec2> vertices;
  SourcePos where;  ///< where it was defined, for error messages.
};

/// Encodes obstacle k (index into Scene::obstacles) where an agent id is expected, as the
/// `b` of a contact or audit event: -1 - k.
constexpr int obstacle_code(int k) { return -1 - k; }

/// Axis-aligned world bounds (metres).
struct Bounds {
  double xmin = 0, ymin = 0, xmax = 0, ymax = 0;
  bool contains(Vec2 p) const { return p.x >= xmin && p.x <= xmax && p.y >= ymin && p.y <= ymax; }
};

/// One agent of one episode (Box2D's b2BodyDef: a definition with defaults).
struct AgentDef {
  int id = 0;                       ///< index in the episode, 0-based.
  Vec2 start;                       ///< m
  Vec2 goal;                        ///< m
  double radius = 0.3;              ///< m
  double v_pref = 1.0;              ///< m/s: preferred (and maximum commanded) speed.
  std::string controller = "orca";  ///< "orca", "social_force", "replay", "policy", "idle".
  bool visible = true;              ///< false: the other agents' controllers ignore it.
  double comfort_distance = 0.2;    ///< m: surface distance below which others are uncomfortable.
  int group = -1;                   ///< group id, -1 for none.
  OnGoal on_goal = OnGoal::Stop;
  std::string role = "human";  ///< "human", or "robot" for CrowdNav's robot.
  /// Lifetime (docs/simulation.md, "Agents who come and go"): the control step it enters the
  /// world at, at `start` (0: from the beginning). Before it, it has no body, no trajectory
  /// row, no audit entry, and no other agent senses it.
  int enter_step = 0;
  /// The control step of its last row: it leaves the world at the end of that step, as an
  /// agent removed at its goal does (-1: it stays to the end).
  int exit_step = -1;
};

/// A rule that places agents for each episode (circle_crossing, square_crossing,
/// group_crossing, crowdnav_circle_crossing, ...), with its parameters.
struct GeneratorDef {
  std::string kind;
  int num_agents = 5;                     ///< agents (or, for group_crossing, people in all groups).
  double circle_radius = 4.0;             ///< m: circle_crossing.
  double square_width = 10.0;             ///< m: square_crossing.
  int num_groups = 0;                     ///< group_crossing: 0 means derive from num_agents.
  int group_size_min = 2;                 ///< group_crossing.
  int group_size_max = 4;                 ///< group_crossing.
  double group_spacing = 0.8;             ///< m: group_crossing, distance between members' centres.
  double spawn_margin = 0.2;              ///< m: placed when farther than r_i + r_j + margin (CrowdNav's discomfort).
  Vec2 region_min, region_max;            ///< m: for region-based generators (corridor flows).
  Vec2 goal_min, goal_max;                ///< m
  bool include_robot = true;              ///< crowdnav_circle_crossing: keep the robot (agent 0) in the sim.
  bool robot_visible = false;             ///< crowdnav_circle_crossing: CrowdNav's robot is invisible.
  double robot_radius = 0.3;              ///< m: crowdnav_circle_crossing robot (CrowdNav's robot radius).
  double robot_v_pref = 1.0;              ///< m/s: crowdnav_circle_crossing robot.
  std::string robot_controller = "orca";  ///< crowdnav_circle_crossing robot's controller.
  /// Per-agent defaults for the agents this generator makes.
  AgentDef agent;
  SourcePos where;
};

struct Scene {
  std::string name;          ///< scene name (defaults to the file's stem).
  std::string path;          ///< file it was loaded from.
  double time_step = 0.25;   ///< s: control step (CrowdNav's).
  double time_limit = 25.0;  ///< s: episode length limit.
  int substeps = 4;          ///< Box2D steps per control step.
  Physics physics = Physics::Box2D;
  EpisodeEnd episode_end = EpisodeEnd::AllAgents;
  double comfort_distance = 0.2;  ///< m: default comfort distance (CrowdNav's discomfort_dist).
  std::optional<Bounds> bounds;
  std::vector<Obstacle> obstacles;
  std::vector<AgentDef> agents;          ///< listed explicitly, placed first.
  std::vector<GeneratorDef> generators;  ///< applied in order after the explicit agents.
  OrcaParams orca;
  SocialForceParams social_force;
};

/// Parses a scene file; throws InputError ("FILE:LINE:COLUMN: ...") on any problem.
Scene load_scene(const std::string& path);
/// Parses scene text; `path` is used in messages and for the default name.
Scene parse_scene(std::string_view text, const std::string& path);
/// The agents of the episode with seed `seed`: explicit agents, then each generator's.
/// Deterministic in (scene, seed). Throws InputError if placement is impossible.
std::vector<AgentDef> resolve_agents(const Scene& scene, std::uint64_t seed);

const char* to_string(OnGoal g);
const char* to_string(Physics p);
const char* to_string(EpisodeEnd e);

}  // namespace cg
