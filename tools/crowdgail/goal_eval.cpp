// `crowdgail eval --protocol goal`: every evaluated pedestrian of each scene's test split, the
// method's rollout, the per-scene summaries and their average (goal_eval.h).
#include "tools/crowdgail/goal_eval.h"

#include <algorithm>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <optional>
#include <sstream>

#include <nlohmann/json.hpp>

#include "learning/goal_report.h"
#include "sim/eval/goal_protocol.h"
#include "sim/trajectory.h"
#include "sim/util/atomic_file.h"
#include "sim/util/errors.h"

namespace cg::cli {
namespace fs = std::filesystem;

std::vector<std::string> goal_scene_dirs(const std::string& dataset) {
  std::error_code ec;
  if (!fs::is_directory(dataset, ec))
    throw InputError({dataset}, "no such folder; --dataset takes a scene folder with test/, train/ and val/ "
                                "(e.g. assets/eth_ucy/zara1) or the folder holding such scene folders");
  if (fs::is_directory(fs::path(dataset) / "test", ec)) return {dataset};
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(dataset))
    if (e.is_directory() && fs::is_directory(e.path() / "test", ec)) out.push_back(e.path().string());
  std::sort(out.begin(), out.end());
  if (out.empty()) throw InputError({dataset}, "no test/ folder here or in its subfolders; the layout is <scene>/test/*.txt");
  return out;
}

namespace {

std::string pm(const MeanStd& m) {
  std::ostringstream o;
  o << std::fixed << std::setprecision(3) << m.mean << " +- " << m.std;
  return o.str();
}

}  // namespace

void run_goal_eval(learn::GoalEvalRequest r, const std::string& out, const std::string& json) {
  r.scene_dirs = goal_scene_dirs(r.dataset);
  r.rollout = !out.empty();
  const learn::GoalEvalResult e = learn::evaluate_goal_protocol(r);
  // Outputs only once everything was computed.
  if (!out.empty()) write_trajectory_csv(out, e.rollout);
  if (!json.empty()) write_file_atomic(json, e.report.dump(2) + "\n");

  const std::string& method = e.method;
  const GoalProtocolOptions& protocol = e.protocol;
  const std::vector<GoalSceneSummary>& summaries = e.summaries;
  std::cout << method << " (goal protocol: obs " << protocol.obs_len
            << " steps, GOAL = THE TRUE LAST POSITION, privileged; radius " << r.radius << " m)\n";
  std::cout << "  scene      peds   ADE (m)          FDE (m)          arrived  contact  real contact  closest (m)  "
               "real closest  W1 (m)\n";
  for (const auto& s : summaries)
    std::cout << "  " << std::left << std::setw(10) << s.scene << std::right << std::setw(5) << s.pedestrians << "   "
              << std::setw(15) << pm(s.ade) << "  " << std::setw(15) << pm(s.fde) << std::fixed << std::setprecision(3)
              << std::setw(9) << s.arrival_rate << std::setw(9) << s.contact_rate << std::setw(14)
              << s.real_contact_rate << std::setw(13) << s.closest_approach.mean << std::setw(14)
              << s.real_closest_approach.mean << std::setw(8) << s.closest_approach_w1 << "\n";
}

}  // namespace cg::cli
