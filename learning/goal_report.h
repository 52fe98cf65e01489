#pragma once
// The goal protocol's whole evaluation and its calibration as library calls
// (docs/evaluation.md §6): what `crowdgail eval --protocol goal` and `crowdgail calibrate`
// compute, without their file writing, so `crowdgail reproduce` (tools/reproduce/) makes the
// same numbers and the same files as the commands it lists.
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "sim/eval/goal_protocol.h"
#include "sim/trajectory.h"

namespace cg::learn {

/// One method on the `split` of each scene folder.
struct GoalEvalRequest {
  std::string dataset;                  ///< named in the report (the --dataset given).
  std::vector<std::string> scene_dirs;  ///< DIR/<scene> folders, each with `split`/.
  std::string model;                    ///< a trained policy's directory, or
  /// With `model`: more trained policies' directories (the same observation); each step's
  /// action is the mean of all their mean actions (RolloutOptions::ensemble).
  std::vector<std::string> ensemble;
  std::string baseline;                 ///< straight_line | constant_velocity | orca | social_force
  std::string params;  ///< calibrated rule parameters (crowdgail calibrate --out); orca / social_force only.
  std::string split = "test";  ///< test, or val for model selection.
  double radius = 0.3;         ///< m, every pedestrian's body.
  int threads = 1;             ///< results do not depend on it.
  bool rollout = false;        ///< fill GoalEvalResult::rollout (one scene folder only).
};

struct GoalEvalResult {
  std::string method;  ///< "memorygail", "orca (calibrated)", ...
  GoalProtocolOptions protocol;
  std::vector<GoalSceneSummary> summaries;  ///< one per scene folder, in order.
  nlohmann::ordered_json report;            ///< the --json file: protocol, per-scene summaries, average.
  /// The evaluated pedestrians' rows in the importer's ids (observed, then simulated), by
  /// (episode, agent): the --out file.
  TrajectorySet rollout;
};

/// Throws InputError for bad inputs (a parameter file of another rule, --params with a model,
/// a missing split, a rollout asked of several scenes).
GoalEvalResult evaluate_goal_protocol(const GoalEvalRequest& r);

/// `crowdgail calibrate`: the rule's parameters fitted on DIR/train, picked on DIR/val.
struct CalibrateRequest {
  std::string rule;       ///< orca | social_force
  std::string scene_dir;  ///< DIR/<scene> with train/ and val/.
  std::string dataset;    ///< as named in the file's comment (the --dataset given).
  double radius = 0.3;    ///< m
  int max_cases = 300;    ///< pedestrians per split, evenly spaced (0: all).
  int threads = 1;        ///< results do not depend on it.
};
struct CalibrateOutput {
  CalibrationResult result;
  std::string note;  ///< what was fitted and picked (the file's comment, printed by the CLI).
  std::string toml;  ///< the parameter file's text (read_rule_params reads it back).
};
CalibrateOutput calibrate_goal_rule(const CalibrateRequest& r);

}  // namespace cg::learn
