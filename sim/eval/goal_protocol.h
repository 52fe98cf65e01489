#pragma once
// The goal protocol (docs/evaluation.md, "The goal protocol"): goal-conditioned simulation of
// real pedestrians of a held-out ETH/UCY scene among the real others.
//
// For each pedestrian of the test recording with at least obs_len + min_future annotated
// steps: its first obs_len steps (3.2 s) are observed (replayed: they equal the truth and fill
// a policy's history window); from its last observed position x_{obs_len-1} a method walks it to
// its TRUE LAST POSITION (the goal: privileged information, labelled so in every output) while
// everyone else is replayed from the recording, each present from its first to its last
// annotated step. The preferred speed comes from the observed steps only. The rollout ends at
// the goal (the pedestrian leaves) or when the time since its first observed point reaches
// time_factor x its real track's duration.
//
// Steps and ids are the importer's (crowdgail import eth-ucy DIR/<scene>/test: one episode per
// file, agents by ascending pedestrian id, step = (frame - file's first frame) / 10).
#include <cmath>
#include <limits>
#include <span>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "sim/eval/eth_ucy.h"
#include "sim/eval/metrics.h"
#include "sim/experts/expert_params.h"
#include "sim/scene.h"
#include "sim/trajectory.h"

namespace cg {

struct GoalProtocolOptions {
  int obs_len = 8;           ///< observed steps (3.2 s at 0.4 s).
  int min_future = 12;       ///< evaluated when the track has >= obs_len + min_future points.
  double time_factor = 1.5;  ///< the rollout lasts at most this x the real track's duration.
  PredictionSpeed speed;     ///< the observed speed is clamped to [min, max] m/s.
  double speed_scale = 1.0;  ///< v_pref = clamp(speed_scale x observed mean speed) (calibrated).
};

/// One evaluated pedestrian. `local` is the world of its rollout, in steps counted from the
/// start of simulation (local step 0 = file step start_step): agent 0 is the pedestrian (its
/// real track from x_{obs_len-1} on, goal its last position), agents 1.. every other
/// pedestrian with a row in [start_step, start_step + max_steps], cut to that span.
/// local.end_steps[0] is where that window's recording ends: max_steps, or the file's last
/// step if it comes first (so a neighbour whose rows stop before it leaves there).
struct GoalCase {
  int episode = 0;                     ///< the imported file's episode id.
  int agent = 0;                       ///< the pedestrian's agent id in it.
  int first_step = 0;                  ///< file step of its first (observed) point.
  int start_step = 0;                  ///< file step of x_{obs_len-1}: simulation starts there.
  int max_steps = 0;                   ///< simulated steps at most.
  double radius = 0.3;                 ///< m, every pedestrian's body.
  double v_pref = 0.0;                 ///< m/s: from the observed steps only.
  Vec2 goal;                           ///< m: the true last position (PRIVILEGED).
  std::vector<Vec2> observed;          ///< m: x_0 .. x_{obs_len-1}.
  AgentTrajectory truth;               ///< the real track, file ids and steps.
  TrajectorySet local;                 ///< see above.
  int future_steps() const { return static_cast<int>(truth.points.size()) - static_cast<int>(observed.size()); }
};

/// The cases of one imported recording (every episode of `file_set`), in (episode, agent) order.
/// Throws std::invalid_argument when a track is not contiguous in steps.
std::vector<GoalCase> goal_cases(const TrajectorySet& file_set, const GoalProtocolOptions& options);

/// The preferred speed (m/s) a recorded pedestrian walks at in this protocol, from the start of
/// its track only: the mean speed over its first min(obs_len, rows) points, times speed_scale,
/// clamped to [speed.min, speed.max] (a case's v_pref); speed.min for a track of one row. The
/// learner gives recorded demonstrations this v_pref (their actions' unit), as a case has.
double recorded_v_pref(const AgentTrajectory& track, const GoalProtocolOptions& options = {});

/// One episode per pedestrian of `recording`, for rollouts among the real people (training):
/// episode k (k-th trajectory in file order) holds agent 0 = that pedestrian, its rows rebased
/// so that its first row is step 0 (goal its last position), and agents 1.. every other
/// pedestrian of its episode with a row in [first, first + max_steps], cut to that span, each
/// present exactly while annotated (set.end_steps[k]: the window's end, or the file's if it
/// comes first, as GoalCase::local). `origin[k]` is the index of its trajectory in `recording`.
struct PedestrianEpisodes {
  TrajectorySet set;
  std::vector<std::size_t> origin;
};
PedestrianEpisodes pedestrian_episodes(const TrajectorySet& recording, int max_steps);

/// The scene each case is simulated in: open ground at the annotation rate (0.4 s), 8 Box2D
/// substeps, comfort distance 0.2 m, the given expert parameters (ORCA's preferred velocity
/// at each agent's v_pref, OrcaParams::pref_speed_is_v_pref, not CrowdNav's 1 m/s).
Scene goal_scene(const OrcaParams& orca = {}, const SocialForceParams& social_force = {});

/// A rule's rollout of one case (local steps, agent 0 only): "straight_line" (to the goal at
/// v_pref), "constant_velocity" (the last observed displacement per step, never stopping),
/// "orca", "social_force" (with `scene`'s parameters). Throws std::invalid_argument for others.
AgentTrajectory run_goal_rule(const Scene& scene, const GoalCase& c, const std::string& rule);

/// The cases of a split folder (its *.txt, imported as `crowdgail import eth-ucy` does, every
/// pedestrian with `radius`). Throws InputError for a bad or empty folder.
std::vector<GoalCase> load_goal_cases(const std::string& split_dir, const GoalProtocolOptions& options,
                                      double radius = 0.3);
/// m/s: clamp(scale x mean observed speed) -- the case's v_pref under another speed scale.
double goal_v_pref(const GoalCase& c, double scale, const PredictionSpeed& speed);

/// Per-pedestrian scores over the simulated part (local steps 1..): the rollout against the real
/// track and the real track against the same others.
struct GoalMetrics {
  int episode = 0, agent = 0;
  double ade = 0.0;  ///< m: mean over the real future steps of |sim_k - real_k| (sim holds its last).
  double fde = 0.0;  ///< m: at the real track's last step.
  bool arrived = false;                                               ///< reached the goal (within its radius).
  double arrival_time_error = std::numeric_limits<double>::quiet_NaN();  ///< s: sim - real arrival, arrivals only.
  double speed_mean = 0.0, speed_std = 0.0;            ///< m/s, the rollout's step speeds.
  double real_speed_mean = 0.0, real_speed_std = 0.0;  ///< m/s, the real track's.
  double path_length_ratio = std::numeric_limits<double>::quiet_NaN();  ///< sim / real path length.
  /// m: minimum surface distance to any present other over the simulated steps (+inf: alone).
  double closest_approach = std::numeric_limits<double>::infinity();
  double real_closest_approach = std::numeric_limits<double>::infinity();  ///< the real person's.
  bool contact = false;       ///< closest_approach < 0: touched a real person.
  bool real_contact = false;  ///< the real person touched another one (the floor).
};

/// Scores a rollout `sim` (local steps from 0, as run_goal_rule returns) of case `c`.
GoalMetrics score_goal_case(const GoalCase& c, const AgentTrajectory& sim);

/// The rollout in the importer's ids: the observed rows (the truth) and then the simulated ones,
/// velocities by finite differences.
AgentTrajectory goal_rollout_rows(const GoalCase& c, const AgentTrajectory& sim, double dt);

/// Runs `rule` on every case and scores it, cases on up to `threads` threads (results do not
/// depend on it); the rollouts (local steps) go to `rollouts` when given.
std::vector<GoalMetrics> evaluate_goal_rule(const Scene& scene, std::span<const GoalCase> cases,
                                            const std::string& rule, int threads,
                                            std::vector<AgentTrajectory>* rollouts = nullptr);

/// 1-Wasserstein distance between two empirical distributions (finite values only): the
/// integral of |F_a - F_b|. NaN when either has no finite value.
double wasserstein1(std::vector<double> a, std::vector<double> b);

/// One scene's summary: mean +- population std per metric, rates, and the W1 distance of the
/// closest-approach distribution to the real people's.
struct GoalSceneSummary {
  std::string scene;
  int pedestrians = 0;
  MeanStd ade, fde, arrival_time_error, speed_mean, real_speed_mean, speed_std, real_speed_std, path_length_ratio,
      closest_approach, real_closest_approach;
  double arrival_rate = 0.0, contact_rate = 0.0, real_contact_rate = 0.0;
  double closest_approach_w1 = std::numeric_limits<double>::quiet_NaN();  ///< m
};
GoalSceneSummary summarize_goal(std::span<const GoalMetrics> items, const std::string& scene);

/// {"scene","pedestrians","ade":{"mean","std","n"},...,"contact_rate","real_contact_rate",...}.
nlohmann::ordered_json goal_summary_json(const GoalSceneSummary& s);

/// Calibrated rule parameters (crowdgail calibrate --out P.toml, read by eval --params):
///   baseline = "orca" | "social_force"
///   speed_scale = 1.0
///   [orca]          time_horizon, neighbor_dist, radius_margin
///   [social_force]  agent_strength (A), agent_range (B), relaxation_time, fov_degrees
struct RuleParams {
  std::string baseline;
  double speed_scale = 1.0;
  OrcaParams orca;
  SocialForceParams social_force;
};
/// Throws InputError "FILE:LINE:COLUMN: ..." on unknown keys, wrong types or out-of-range values.
RuleParams parse_rule_params(const std::string& text, const std::string& path);
RuleParams read_rule_params(const std::string& path);
std::string format_rule_params(const RuleParams& p, const std::string& comment);

/// Calibration of a rule's few parameters (crowdgail calibrate): coordinate descent over a grid
/// per parameter (ORCA: time_horizon, neighbor_dist, radius_margin, speed_scale; social force:
/// agent_strength A, agent_range B, relaxation_time, fov_degrees, speed_scale), minimising the
/// mean ADE on the TRAIN cases; every improvement is a candidate, and the candidate (defaults
/// included) with the lowest mean ADE on the VAL cases is chosen. Test data is never read.
struct CalibrationOptions {
  int max_train_cases = 300;  ///< evenly spaced subsample of the train cases (0: all).
  int max_val_cases = 300;    ///< same for val.
  int sweeps = 2;             ///< passes over the parameters.
  int threads = 1;
  PredictionSpeed speed;  ///< the protocol's clamp, applied after the speed scale.
};
struct CalibrationCandidate {
  RuleParams params;
  double train_ade = 0.0;  ///< m, the objective.
  double val_ade = 0.0;    ///< m, the selection criterion.
};
struct CalibrationResult {
  RuleParams best;
  std::vector<CalibrationCandidate> candidates;  ///< [0] = the defaults, then each train improvement.
  int chosen = 0;                                ///< index of `best` in candidates.
  int train_cases = 0, val_cases = 0, evaluations = 0;
};
CalibrationResult calibrate_rule(const std::string& rule, std::span<const GoalCase> train,
                                 std::span<const GoalCase> val, const CalibrationOptions& options);

}  // namespace cg
