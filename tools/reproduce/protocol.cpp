// The protocol of `crowdgail reproduce` (protocol.h).
#include "tools/reproduce/protocol.h"

#include <filesystem>
#include <system_error>

namespace cg::reproduce {
namespace {

namespace fs = std::filesystem;

/// The first of `candidates` that is a regular file (or folder), else empty.
std::string first_existing(const std::vector<fs::path>& candidates, bool directory) {
  std::error_code ec;
  for (const auto& c : candidates)
    if (directory ? fs::is_directory(c, ec) : fs::is_regular_file(c, ec)) return fs::weakly_canonical(c, ec).string();
  return {};
}

/// The folder of the running program (for finding scenes/ next to the build folder).
fs::path program_dir() {
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  return ec ? fs::current_path() : exe.parent_path();
}

}  // namespace

const std::vector<Variant>& variants() {
  static const std::vector<Variant> v = {
      {"gail-trpo", "GAIL-TRPO", 8.8},
      {"gail-ppo", "GAIL-PPO", 8.1},
      {"gail-ppo-padding", "GAIL-PPO-Padding", 9.0},
      {"memorygail", "MemoryGAIL", 52.4},
      {"crowdgail", "CrowdGAIL", 650},
      {"bc", "BC", 4.9},
  };
  return v;
}

std::vector<std::string> human_scenes(bool quick) {
  if (quick) return {"zara1"};
  return {"eth", "hotel", "univ", "zara1", "zara2"};
}
const std::vector<std::string> kHumanAlgos = {"bc", "gail-ppo", "memorygail", "crowdgail"};
const std::vector<std::string> kHumanRules = {"straight_line", "constant_velocity", "orca", "social_force"};
const std::vector<std::string> kHumanFigureKeys = {"straight_line", "orca_calibrated", "social_force_calibrated",
                                                   kHumanChosenKey};

const std::vector<SganReference> kSganReference = {
    {"eth", 0.81, 1.52, 0.87, 1.62, 0.71, 1.29},   {"hotel", 0.72, 1.61, 0.67, 1.37, 0.48, 1.02},
    {"univ", 0.60, 1.26, 0.76, 1.52, 0.56, 1.18},  {"zara1", 0.34, 0.69, 0.35, 0.68, 0.34, 0.69},
    {"zara2", 0.42, 0.84, 0.42, 0.84, 0.31, 0.64},
};

const Variant* find_variant(const std::string& algo) {
  for (const Variant& v : variants())
    if (algo == v.algo) return &v;
  return nullptr;
}

std::string label_of_baseline(const std::string& name) {
  if (name == "straight_line") return "Straight line";
  if (name == "constant_velocity") return "Constant velocity";
  if (name == "orca") return "ORCA (expert)";
  if (name == "social_force") return "Social force";
  return name;
}

const std::vector<std::string> kTable1Keys = {"gail-trpo", "gail-ppo",    "gail-ppo-padding", "memorygail",
                                              "crowdgail", "bc",          "straight_line",    "constant_velocity",
                                              "orca",      "social_force", kSganOpenLoopKey,  kSganRecedingKey};
const std::vector<std::string> kFigure3Keys = {"gail-trpo",     "gail-ppo",       "straight_line",   "constant_velocity",
                                               "orca",          "social_force",   kSganOpenLoopKey, kSganRecedingKey};
const std::vector<std::string> kFigure4Keys = {"memorygail", "gail-ppo-padding", "gail-ppo"};
const std::vector<std::string> kSocialKeys = {"crowdgail", "memorygail_joint", "straight_line_joint"};
const std::vector<std::string> kSocialLabels = {"CrowdGAIL (with neighbours)", "MemoryGAIL --joint (without)",
                                                "Straight line --joint (same condition)"};
const std::vector<std::string> kSocialMetrics = {
    "collision_rate", "comfort_violation_step_rate", "min_separation", "closest_approach", "ade", "success_rate",
    "goal_reach_rate"};  // ours, then the paper's success definition
const std::vector<std::string> kEthKeys = {"straight_line", "constant_velocity", "orca",
                                           "social_force",  "memorygail",        "crowdgail"};
const std::vector<std::string> kEthMetrics = {
    "ade", "fde", "success_rate", "collision_rate", "comfort_violation_step_rate", "path_length_ratio"};

const char* const kDefaultEthUcyText = "assets/eth_ucy";

namespace {
/// `relative` (e.g. "scenes/x.toml", "assets/eth_ucy") in the repository: under the current
/// folder, else beside the program's build folder (build/ or build/sub/). Empty when absent.
std::string find_in_repository(const std::string& relative, bool directory) {
  const fs::path exe = program_dir();
  return first_existing({fs::current_path() / relative, exe / ".." / relative, exe / "../.." / relative}, directory);
}
}  // namespace

std::string default_eth_ucy_dataset() { return find_in_repository(kDefaultEthUcyText, true); }

std::string find_scene_file(const std::string& name) { return find_in_repository("scenes/" + name, false); }

}  // namespace cg::reproduce
