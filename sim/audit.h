#pragma once
// Collision and comfort audit on FCL (docs/audit.md). For every control step it finds each
// pair closer than its comfort distance, agent-agent and agent-obstacle, with FCL's
// DynamicAABBTreeCollisionManager as broad phase and fcl::distance on candidate pairs.
//   collision:          surface distance d < 0 at the step   (d = -penetration depth),
//                       or (swept, the default) the discs, moving linearly from the
//                       previous step's positions, overlap at some moment in between
//   comfort violation:  0 <= d < comfort distance of the pair, at the step
// A pair's comfort distance is the larger of the two agents' (CrowdNav's discomfort_dist,
// 0.2 m, by default; pair_comfort_distance); an agent-obstacle pair uses the agent's. A pair counts once per step.
// Usable inside a simulation loop: FCL objects persist between steps, a 6-agent step costs
// a few microseconds and the cost grows as n log n.
#include <limits>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "sim/scene.h"
#include "sim/trajectory.h"
#include "sim/vec2.h"

namespace cg {

/// CrowdNav's discomfort distance (m), the default comfort distance.
inline constexpr double kDefaultComfortDistance = 0.2;

/// One collision or comfort violation of one pair at one step.
struct AuditEvent {
  int episode = 0;
  int step = 0;
  /// s: the step's time; for a collision found between samples (swept), the moment of
  /// first contact after the previous step.
  double t = 0.0;
  int a = 0;  ///< agent id; the smaller id of an agent-agent pair.
  int b = 0;  ///< agent id (> a), or obstacle_code(k) < 0 for obstacle k.
              ///< JSON writes an obstacle as the string "obstacle:K".
  /// m: surface distance, negative = penetration depth; for a collision between samples,
  /// the minimum over the motion since the previous step.
  double distance = 0.0;

  bool with_obstacle() const { return b < 0; }
  int obstacle_index() const { return -1 - b; }  ///< valid when with_obstacle().
  bool operator==(const AuditEvent&) const = default;
};

/// m: the comfort distance of a pair of agents whose own are `a` and `b` (m): the larger.
/// The one definition the audit and the learner's comfort penalty share.
inline double pair_comfort_distance(double a, double b) { return a > b ? a : b; }

/// m: the comfort distance event `e` was measured against, given every agent's (indexed by
/// id): pair_comfort_distance of an agent pair, the agent's own for an obstacle.
double event_comfort_distance(const AuditEvent& e, std::span<const double> comfort);

/// How deep comfort violation `e` reaches into its comfort distance c: (c - d) / c, in
/// (0, 1] for a violation (1 at contact), the same for both agents of the pair; 0 when c = 0.
double comfort_violation_depth(const AuditEvent& e, std::span<const double> comfort);

/// Per-episode tallies.
struct EpisodeAudit {
  int episode = 0;
  int steps = 0;            ///< steps audited.
  int violation_steps = 0;  ///< steps with >= 1 comfort violation.
  int collision_steps = 0;  ///< steps with >= 1 collision.
  /// m: minimum agent-agent surface distance over all steps (obstacles excluded; negative
  /// when agents overlapped, at a step or between samples); +infinity when no step had two
  /// active agents.
  double min_separation = std::numeric_limits<double>::infinity();
};

struct AuditSummary {
  int collision_count = 0;              ///< collision events (pair-steps).
  double collision_episode_rate = 0.0;  ///< episodes with >= 1 collision / episodes.
  int comfort_violation_count = 0;      ///< comfort-violation events (pair-steps).
  /// steps with >= 1 comfort violation / steps audited: CrowdNav's "frequency of being
  /// in danger", counted over every agent rather than only the robot.
  double comfort_violation_step_rate = 0.0;
  /// m: minimum over episodes of EpisodeAudit::min_separation (+infinity if none).
  double min_separation = std::numeric_limits<double>::infinity();
};

struct AuditReport {
  int agents = 0;                      ///< largest number of agents in one step.
  std::vector<EpisodeAudit> episodes;  ///< in the order first audited.
  std::vector<AuditEvent> collisions;  ///< in audit order: episode, step, then pair.
  std::vector<AuditEvent> comfort_violations;

  int num_episodes() const { return static_cast<int>(episodes.size()); }
  /// Steps audited, summed over episodes.
  int num_steps() const;
  AuditSummary summary() const;
  /// {"episodes","agents","steps","collisions":[{"episode","step","t","a","b","distance"}],
  ///  "comfort_violations":[...],"summary":{...}}; +infinity min_separation is null.
  nlohmann::json to_json() const;
  /// A few lines for people.
  std::string to_text() const;
  /// Writes to_json() atomically (cg::AtomicFile).
  void write_json(const std::string& path) const;
};

/// Persistent FCL state for auditing steps of one world (or of a trajectory file).
class ComfortAudit {
 public:
  /// Obstacles (metres): segments become zero-radius capsules, rectangles fcl::Boxd,
  /// other convex polygons fcl::Convexd prisms; all are static.
  explicit ComfortAudit(std::span<const Obstacle> obstacles = {});
  ~ComfortAudit();
  ComfortAudit(ComfortAudit&&) noexcept;
  ComfortAudit& operator=(ComfortAudit&&) noexcept;

  /// When set, every agent's comfort distance (m) is replaced by `d` (the --comfort flag).
  void set_comfort_override(std::optional<double> d);
  /// true (default): collisions also between samples, on the linear motion from the
  /// previous check_step of the same episode; false: at the samples only (--sampled).
  void set_swept(bool swept);

  /// Audits one step of `n = pos.size()` agents. radius (m) and comfort (m) have n entries
  /// (comfort may be empty: kDefaultComfortDistance, or the override); active may be empty
  /// (all active) or have n entries (0 = removed, ignored). ids may be empty (agent i is
  /// id i) or give each agent's id. Events are appended to `report`; the step is counted in
  /// the episode `episode` (a new EpisodeAudit when it differs from the last one). Swept:
  /// agent index i must be the same agent as in the previous call of the same episode;
  /// a pair present in both calls and apart at both is checked over the motion between.
  /// Throws std::invalid_argument on mismatched sizes or non-finite inputs.
  void check_step(int episode, int step, double t, std::span<const Vec2> pos, std::span<const double> radius,
                  std::span<const double> comfort, std::span<const char> active, AuditReport& report,
                  std::span<const int> ids = {});

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Audits every step of every episode in `set`. A step's agents are those with a row at
/// that step. Comfort distance `comfort` (m) for every agent. `swept`: ComfortAudit::set_swept.
AuditReport audit_trajectories(const TrajectorySet& set, std::span<const Obstacle> obstacles = {},
                               double comfort = kDefaultComfortDistance, bool swept = true);

/// A contact between two samples: the fraction s in (0, 1] of the interval at which the
/// surfaces first touch, and the minimum surface distance (m, < 0) over the interval.
struct SweptContact {
  double s = 0.0;
  double distance = 0.0;
};
/// Two discs moving linearly over one interval, a from a0 to a1 and b from b0 to b1 (m),
/// radii ra and rb (m): the exact closest approach. nullopt unless the discs are apart (or
/// touching) at s = 0 and overlap (surface distance < 0) at some s in (0, 1]; touching
/// without overlap (a tangent pass) is not a contact.
std::optional<SweptContact> swept_disc_contact(Vec2 a0, Vec2 a1, double ra, Vec2 b0, Vec2 b1, double rb);
/// A disc of radius r (m) moving linearly from p0 to p1 against a static obstacle (segment,
/// or convex counter-clockwise polygon), same contract: the signed distance along the motion
/// is convex, minimised by golden-section search to 1e-12 of the interval.
std::optional<SweptContact> swept_obstacle_contact(Vec2 p0, Vec2 p1, double r, const Obstacle& obstacle);

}  // namespace cg
