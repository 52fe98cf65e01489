// `crowdgail calibrate --baseline orca|social_force --dataset DIR/<scene> --out P.toml`: fits a
// rule's few parameters to the scene's TRAIN split and picks among the fits on its VAL split
// (never its test split) under the goal protocol (sim/eval/goal_protocol.h, calibrate_rule).
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <memory>
#include <sstream>
#include <string>

#include "sim/eval/goal_protocol.h"
#include "sim/util/atomic_file.h"
#include "sim/util/errors.h"
#include "tools/crowdgail/command.h"
#include "tools/crowdgail/goal_eval.h"

namespace {

namespace fs = std::filesystem;

struct CalibrateOptions {
  std::string baseline;
  std::string dataset;
  std::string out;
  double radius = 0.3;  // m
  int max_cases = 300;
  int threads = cg::cli::default_threads();
};

void run_calibrate(const CalibrateOptions& a) {
  const auto dirs = cg::cli::goal_scene_dirs(a.dataset);
  if (dirs.size() != 1) throw cg::InputError({a.dataset}, "give one scene folder (DIR/<scene> with train/ and val/)");
  const fs::path dir = dirs.front();
  for (const char* split : {"train", "val"})
    if (!fs::is_directory(dir / split))
      throw cg::InputError({(dir / split).string()}, "no such folder; calibration fits on train/ and picks on val/");
  cg::GoalProtocolOptions protocol;
  const auto train = cg::load_goal_cases((dir / "train").string(), protocol, a.radius);
  const auto val = cg::load_goal_cases((dir / "val").string(), protocol, a.radius);
  if (train.empty() || val.empty())
    throw cg::InputError({dir.string()}, "train/ or val/ has no pedestrian with at least 20 annotated steps");
  cg::CalibrationOptions co;
  co.max_train_cases = co.max_val_cases = a.max_cases;
  co.threads = a.threads;
  const cg::CalibrationResult r = cg::calibrate_rule(a.baseline, train, val, co);
  const auto& chosen = r.candidates[static_cast<std::size_t>(r.chosen)];
  std::ostringstream note;
  note << std::setprecision(6) << "crowdgail calibrate --baseline " << a.baseline << " --dataset " << a.dataset
       << " (goal protocol, radius " << a.radius << " m)\n"
       << "fitted on " << r.train_cases << " train pedestrians (mean ADE " << r.candidates.front().train_ade
       << " m with the defaults, " << chosen.train_ade << " m chosen), picked on " << r.val_cases
       << " val pedestrians (" << r.candidates.front().val_ade << " m with the defaults, " << chosen.val_ade
       << " m chosen); candidate " << r.chosen << " of " << r.candidates.size() << ", " << r.evaluations
       << " evaluations; test never read";
  cg::write_file_atomic(a.out, cg::format_rule_params(r.best, note.str()));
  std::cout << note.str() << "\nwrote " << a.out << "\n";
}

void add_calibrate_command(CLI::App& app) {
  auto* cmd = app.add_subcommand("calibrate", "Fit a rule's parameters to real people (ETH/UCY train, picked on val)");
  auto o = std::make_shared<CalibrateOptions>();
  cmd->add_option("--baseline", o->baseline, "orca or social_force")
      ->required()
      ->check(CLI::IsMember({"orca", "social_force"}));
  cmd->add_option("--dataset", o->dataset, "a scene folder with train/ and val/ (e.g. assets/eth_ucy/zara1)")
      ->required();
  cmd->add_option("--out", o->out, "parameter file to write (eval --protocol goal --params)")->required();
  cmd->add_option("--radius", o->radius, "m: every pedestrian's body radius")->check(CLI::Range(0.01, 2.0));
  cmd->add_option("--max-cases", o->max_cases, "pedestrians per split used, evenly spaced (0: all)")
      ->check(CLI::Range(0, 1000000));
  cmd->add_option("--threads", o->threads, "threads (results do not depend on it; default: all cores)")
      ->check(CLI::Range(1, 256));
  cmd->callback([o] { run_calibrate(*o); });
}

}  // namespace
CROWDGAIL_COMMAND(65, add_calibrate_command);
