#pragma once
// The Sequential DemoBuffer (Section 3 of the paper): every expert trajectory of a
// trajectory file turned into exactly the observations the policy sees (same ObsSpec,
// same zero padding and invisible agents left out, built by the same observe), each paired with the expert's
// action a_t = (p_{t+1} - p_t) / (dt * v_pref * spec.speed_headroom), the normalised
// velocity it took (clipped to the unit disc).
// A trajectory is cut at the first step within its radius of the goal.
#include <cstdint>
#include <functional>
#include <random>
#include <vector>

#include <Eigen/Core>

#include "learning/observation.h"
#include "sim/scene.h"
#include "sim/trajectory.h"

namespace cg::learn {

/// What a demonstration file does not hold about an agent (the scene does: demo_agent_defs).
struct DemoAgentInfo {
  double v_pref = 1.0;  ///< m/s, preferred speed: the unit of the expert's actions.
  bool visible = true;  ///< false: in no other agent's observation (as in the rollouts).
};
using DemoAgentLookup = std::function<DemoAgentInfo(int episode, int agent)>;

/// true when `demos` is a recording of people `scene` does not define (an imported ETH/UCY
/// file in scenes/eth_ucy_open.toml): no episode lines up with the scene's agents
/// (demo_agent_defs, sim/eval/baselines.h).
bool recorded_people(const Scene& scene, const TrajectorySet& demos);

/// Each demonstrated agent's v_pref and visibility: the scene's for its own agents
/// (demo_agent_defs). Recorded people get the goal protocol's v_pref instead
/// (recorded_v_pref, sim/eval/goal_protocol.h: their speed over their first 3.2 s), the
/// unit the policy's actions have when it walks them; with the scene's one 1.3 m/s a slow
/// walker's actions were small, and the policy, scaled by its own observed speed, walked at
/// 0.64 x the real speed (docs/evaluation.md, section 6).
DemoAgentLookup demo_agent_lookup(const Scene& scene, const TrajectorySet& demos);

class SequentialDemoBuffer {
 public:
  /// `info(episode, agent)` gives each agent's preferred speed and visibility.
  /// Trajectories with fewer than 2 points add no sample.
  SequentialDemoBuffer(const TrajectorySet& demos, const ObsSpec& spec, const DemoAgentLookup& info);

  int size() const { return static_cast<int>(actions_.cols()); }
  const ObsSpec& spec() const { return spec_; }
  /// All observations, spec.dim() x size().
  const Eigen::MatrixXf& observations() const { return obs_; }
  /// All expert actions, 2 x size() (normalised velocities).
  const Eigen::MatrixXf& actions() const { return actions_; }
  /// 1 where the sample is the last action of a trajectory that ended at its goal.
  const std::vector<std::uint8_t>& reaches_goal() const { return reaches_goal_; }
  /// Number of trajectories that end within their radius of the goal.
  int goal_endings() const { return goal_endings_; }

  /// Appends the left-right mirror of every sample (mirror_observation, action
  /// (a_x, -a_y)): the demonstrations of the mirrored world, which ORCA and social force
  /// would walk the same way up to ties. Needs the goal frame, where the mirror is the
  /// agent's own left and right. Doubles size() and goal_endings().
  void add_mirrored();

  /// Draws `batch` samples uniformly with replacement into obs (dim x batch) and act
  /// (2 x batch), resizing them.
  void sample(std::mt19937_64& rng, int batch, Eigen::MatrixXf& obs, Eigen::MatrixXf& act) const;

 private:
  ObsSpec spec_;
  Eigen::MatrixXf obs_;
  Eigen::MatrixXf actions_;
  std::vector<std::uint8_t> reaches_goal_;
  int goal_endings_ = 0;
};

/// The other agents of `episode` present at `step` (recorded_lifetime, sim/trajectory.h: from
/// its first row to its last, or to the end when its rows reach the recording's end
/// `end_step`, TrajectorySet::end_step), excluding `self`: position (one that stays past its
/// rows holds its last), velocity (m/s; 0 past its last point) and visibility from `info`.
std::vector<OtherAgent> others_at(const std::vector<const AgentTrajectory*>& episode, int end_step, int self, int step,
                                  const DemoAgentLookup& info);

}  // namespace cg::learn
