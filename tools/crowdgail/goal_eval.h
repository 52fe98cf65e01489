#pragma once
// `crowdgail eval --protocol goal` and `crowdgail calibrate` (docs/evaluation.md, "The goal
// protocol"): goal-conditioned simulation of the held-out ETH/UCY scene among its real people.
#include <string>
#include <vector>

#include "learning/goal_report.h"

namespace cg::cli {

/// Evaluates `r` on the scene folders r.dataset names (goal_scene_dirs; r.scene_dirs and
/// r.rollout are set here), writes the rollout to `out` and the report to `json` (each when not
/// empty) once everything is computed, and prints the per-scene table.
void run_goal_eval(learn::GoalEvalRequest r, const std::string& out, const std::string& json);

/// The scene folders `dataset` names: itself when it holds test/, else its subfolders that do.
std::vector<std::string> goal_scene_dirs(const std::string& dataset);

}  // namespace cg::cli
