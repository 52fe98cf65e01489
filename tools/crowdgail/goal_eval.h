#pragma once
// `crowdgail eval --protocol goal` and `crowdgail calibrate` (docs/evaluation.md, "The goal
// protocol"): goal-conditioned simulation of the held-out ETH/UCY scene among its real people.
#include <string>
#include <vector>

namespace cg::cli {

struct GoalEvalOptions {
  std::string dataset;   ///< DIR/<scene> (with test/), or the folder of the scenes.
  std::string model;     ///< a trained policy's directory, or
  std::string baseline;  ///< straight_line | constant_velocity | orca | social_force
  std::string params;    ///< rule parameters (crowdgail calibrate --out), baselines orca / social_force only.
  std::string out, json;
  std::string split = "test";  ///< the split scored: test, or val for model selection.
  double radius = 0.3;  ///< m, every pedestrian's body
  int threads = 1;
};
void run_goal_eval(const GoalEvalOptions& o);

/// The scene folders `dataset` names: itself when it holds test/, else its subfolders that do.
std::vector<std::string> goal_scene_dirs(const std::string& dataset);

}  // namespace cg::cli
