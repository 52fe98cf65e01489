// `crowdgail calibrate --baseline orca|social_force --dataset DIR/<scene> --out P.toml`: fits a
// rule's few parameters to the scene's TRAIN split and picks among the fits on its VAL split
// (never its test split) under the goal protocol (sim/eval/goal_protocol.h, calibrate_rule).
#include <iostream>
#include <memory>
#include <string>

#include "learning/goal_report.h"
#include "sim/util/atomic_file.h"
#include "sim/util/errors.h"
#include "tools/crowdgail/command.h"
#include "tools/crowdgail/goal_eval.h"

namespace {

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
  cg::learn::CalibrateRequest r;
  r.rule = a.baseline;
  r.scene_dir = dirs.front();
  r.dataset = a.dataset;
  r.radius = a.radius;
  r.max_cases = a.max_cases;
  r.threads = a.threads;
  const cg::learn::CalibrateOutput c = cg::learn::calibrate_goal_rule(r);
  cg::write_file_atomic(a.out, c.toml);
  std::cout << c.note << "\nwrote " << a.out << "\n";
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
