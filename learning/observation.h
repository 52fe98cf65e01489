#pragma once
// The paper's three observation stages (Section 3) and our goal-relative variant.
//   stage 1  o_t = <t, x, y, x_g, y_g>                                (5 numbers)
//   stage 2  xi[t-n+1 : t] = the last n stage-1 tuples, oldest first,
//            zero-padded before the episode's first step              (n x 5)
//   stage 3  stage 2 + the other agents' current positions, nearest first,
//            zero-padded when fewer than `neighbours`                 (n x 5 + 2K)
//            (+ their velocities with neighbour_velocity, ours: CrowdNav's
//            observable state; 4 numbers per neighbour               (n x 5 + 4K))
//            (+ with neighbour_ttc, ours: the velocity relative to the observer
//            and 1 / (1 + t), t the time to contact at the current velocities:
//            3 more numbers per neighbour)
// Own speed (ours, any stage): the agent's preferred speed v_pref (m/s), one more state
// number. The actions' unit is speed_headroom x v_pref, so without it neither the policy
// nor the discriminator can tell which action keeps the speed the window shows.
// Goal-relative (ours): each tuple becomes <t, x_j - x_t, y_j - y_t, x_g - x_j, y_g - y_j>
// (past positions relative to the current one, goal as a vector) and neighbours are
// relative to the agent. Goal frame (ours, on top of goal-relative): every vector is
// rotated into the agent-centric frame whose x-axis points from the agent's current
// position to its goal (CrowdNav's `rotate`, as in CADRL/SARL), and the policy's actions
// are read in that frame too; the policy is then the same in every direction of travel.
// One function (observe) builds every observation, so the demo buffer and the rollouts see
// exactly the same windows, with the same agents left out as invisible.
//
// Layout of the flat vector (the column layout of nn::ObsSpec, state rows first):
//   [state ; window]  state  = current tuple o_t (stage 1, or when recurrent)
//                              + v_pref (m/s) with own_speed
//                              + K neighbours (stage 3): position (m), and velocity
//                                (m/s) with neighbour_velocity, then relative velocity
//                                (m/s) and 1 / (1 + t / 1 s) with neighbour_ttc: 2 to 7 per neighbour
//                     window = the n tuples, oldest first (stages 2 and 3)
// A recurrent model (MemoryGAIL, Eq. 3.2-3.4) reads the window with its LSTM and feeds
// cat(state, h) to its MLP; a feed-forward model (GAIL-PPO-Padding) sees the flattened
// window, with no duplicated current tuple.
#include <span>
#include <string>
#include <vector>

#include "sim/vec2.h"

namespace cg::learn {

struct ObsSpec {
  int stage = 1;                    ///< 1, 2 or 3 (see above).
  int window = 5;                   ///< n: tuples per window (stages 2 and 3; stage 1 uses 1).
  int neighbours = 4;               ///< K: other agents seen in stage 3.
  bool goal_relative = false;       ///< our variant (see above); false = the paper's absolute form.
  bool recurrent = false;           ///< the model reads the window with an LSTM (see layout).
  bool time = true;                 ///< keep t in each tuple (the paper's); false writes 0 there.
  bool goal_frame = false;          ///< rotate into the goal frame (see above); needs goal_relative.
  bool neighbour_velocity = false;  ///< stage 3 also sees each neighbour's velocity.
  bool neighbour_ttc = false;       ///< stage 3 also sees each neighbour's relative velocity and time to contact.
  /// The policy's top speed in units of the agent's preferred speed: an action of length 1
  /// walks at speed_headroom x v_pref, so the DemoBuffer divides the expert's velocity by
  /// speed_headroom x v_pref and the rollouts give the learned agent's World body that top
  /// speed. 1 (the default): the paper's unit disc of v_pref. Recorded people walk faster than
  /// their observed speed 37 % of the time (docs/learning.md, "Room to speed up").
  double speed_headroom = 1.0;
  bool own_speed = false;  ///< the state also holds the agent's v_pref, m/s (see above).
  /// The network's output is a correction to the straight line at v_pref (residual_reference):
  /// the action applied is clip(reference + output) in the unit disc, so an output of 0, where
  /// a fresh network's mean starts, walks exactly as the straight-line baseline does, and the
  /// demonstrations' actions are stored as (expert action - reference). False: the output is
  /// the action (the paper's).
  bool residual = false;
  /// With residual (and the goal frame): the correction only steers, its component along the
  /// goal direction (x) is dropped, so the walk keeps the reference's speed of v_pref; the
  /// demonstrations' corrections are stored as applied (world_action). False: both components.
  bool residual_steer = false;
  static constexpr double kMaxSpeedHeadroom = 4.0;  ///< the largest speed_headroom accepted.

  static constexpr int kTuple = 5;  ///< numbers per tuple.
  /// Tuples in the window part: `window` for stages 2/3, 0 for stage 1.
  int window_len() const { return stage == 1 ? 0 : window; }
  /// Numbers per neighbour in stage 3.
  int neighbour_dim() const { return 2 + (neighbour_velocity ? 2 : 0) + (neighbour_ttc ? 3 : 0); }
  /// Rows of the state part.
  int state_dim() const {
    return (stage == 1 || recurrent ? kTuple : 0) + (own_speed ? 1 : 0) +
           (stage == 3 ? neighbour_dim() * neighbours : 0);
  }
  /// Length of the flat observation vector.
  int dim() const { return state_dim() + window_len() * kTuple; }
  /// e.g. "stage=2 window=5 neighbours=4 goal_relative=0 recurrent=1 time=1 goal_frame=0
  /// neighbour_velocity=0" (and " neighbour_ttc=1" / " own_speed=1" / " residual=1" when set,
  /// " speed_headroom=H" when not 1).
  std::string describe() const;
};

/// The shortest text that reads back as x (std::to_chars), e.g. "1.5".
std::string shortest_text(double x);

/// One recorded sample of an agent's own history.
struct HistoryPoint {
  double t = 0;   ///< s
  Vec2 position;  ///< m
};

/// The x-axis of the agent's observation frame: the unit vector from `position` toward
/// `goal` in the goal frame, (1, 0) otherwise or when the agent stands on its goal.
Vec2 frame_axis(const ObsSpec& spec, Vec2 position, Vec2 goal);
/// World vector -> frame with x-axis `axis` (unit), and back.
inline Vec2 to_frame(Vec2 v, Vec2 axis) { return {v.x * axis.x + v.y * axis.y, -v.x * axis.y + v.y * axis.x}; }
inline Vec2 from_frame(Vec2 v, Vec2 axis) { return {v.x * axis.x - v.y * axis.y, v.x * axis.y + v.y * axis.x}; }

/// The straight-line reference of a residual policy (spec.residual), in the policy's frame
/// with x-axis `axis`: the action, in units of speed_headroom x v_pref, that walks straight
/// at `goal` at v_pref (m/s) and stops on it within one step of dt (s),
/// clip(goal - position, v_pref dt) / (speed_headroom v_pref dt) (StraightLineController's
/// rule, sim/eval/baselines.h). (0, 0) without spec.residual or with v_pref dt = 0.
Vec2 residual_reference(const ObsSpec& spec, Vec2 position, Vec2 goal, double v_pref, double dt, Vec2 axis);

/// The World's action (unit: the body's top speed, world frame) for the network's output
/// `output` (policy frame) given its `reference` (residual_reference): clip(reference +
/// output, 1) turned out of the frame with x-axis `axis`. `applied`, when given, receives the
/// output as the World applies it, clip(reference + output, 1) - reference: what the
/// discriminator compares with the demonstrations' actions.
Vec2 world_action(const ObsSpec& spec, Vec2 output, Vec2 reference, Vec2 axis, Vec2* applied = nullptr);

/// world_action for an agent at `position` walking to `goal` at v_pref (m/s), time step dt
/// (s): its frame_axis and residual_reference taken there. The one conversion from the
/// network's output to the World's action (rollouts, PolicyController, the Python env).
Vec2 world_action_at(const ObsSpec& spec, Vec2 output, Vec2 position, Vec2 goal, double v_pref, double dt,
                     Vec2* applied = nullptr);

/// The observation of the mirrored world, in place (obs: spec.dim() numbers): every y
/// component (relative and goal vectors, neighbour positions and velocities) changes sign,
/// t and the x components stay. In the goal frame this is the agent's left-right mirror,
/// under which ORCA and social force are (up to ties) symmetric; the matching action
/// mirror is (a_x, a_y) -> (a_x, -a_y). Used by the mirror-symmetry loss (trainer).
void mirror_observation(const ObsSpec& spec, std::span<float> obs);

/// Another agent as an observer may see it.
struct OtherAgent {
  Vec2 position;        ///< m
  Vec2 velocity;        ///< m/s
  bool visible = true;  ///< false: in no one's observation (CrowdNav's invisible robot).
  double radius = 0;    ///< m (read with neighbour_ttc).
};

/// The observer's own motion, read with spec.neighbour_ttc (with the others' radii it gives
/// each neighbour's relative velocity and time to contact) and spec.own_speed (v_pref).
struct OwnMotion {
  Vec2 velocity;                          ///< m/s, the observer's current velocity.
  double radius = 0;                      ///< m, the observer's.
  std::span<const double> others_radius;  ///< m, one per other agent (build_observation's order).
  double v_pref = 0;                      ///< m/s, the observer's preferred speed (own_speed).
};

/// s: the first time t >= 0 at which two discs whose centres are `rel_position` apart (m,
/// the other's minus this one's) and move apart at `rel_velocity` (m/s, the other's minus
/// this one's) touch, |rel_position + t rel_velocity| = `contact_distance` (m, the sum of
/// the radii). 0 when they overlap already; +infinity when, at these velocities, they never do.
double time_to_contact(Vec2 rel_position, Vec2 rel_velocity, double contact_distance);

/// The observation of an agent at its newest history point among `others` (every other
/// agent present, visible or not): the one function that decides who is seen, used for
/// the demonstrations' windows and the rollouts' observations alike. The visible ones go
/// to build_observation. `self`: the observer's velocity and radius (its others_radius is
/// filled here), read with spec.neighbour_ttc.
void observe(const ObsSpec& spec, std::span<const HistoryPoint> history, Vec2 goal, std::span<const OtherAgent> others,
             std::span<float> out, const OwnMotion& self);

/// Writes the observation of an agent at its newest history point into `out`
/// (size spec.dim()). `history` holds the agent's points so far, oldest first (only the
/// last `window` are used). `others` are the other agents' current positions (m);
/// only the K nearest are used, nearest first, ties broken by index. `others_velocity`
/// (m/s, same order as `others`) is read with spec.neighbour_velocity or neighbour_ttc, and
/// `self` with spec.neighbour_ttc.
void build_observation(const ObsSpec& spec, std::span<const HistoryPoint> history, Vec2 goal,
                       std::span<const Vec2> others, std::span<float> out, std::span<const Vec2> others_velocity = {},
                       const OwnMotion& self = {});

}  // namespace cg::learn
