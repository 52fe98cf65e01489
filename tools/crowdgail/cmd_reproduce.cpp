// `crowdgail reproduce --out DIR [--quick] [--seeds K] [--threads T]`: the paper's
// experiments end to end (tools/reproduce/reproduce.h, docs/reproduce.md).
#include <iostream>
#include <memory>
#include <string>

#include "tools/crowdgail/command.h"
#include "tools/reproduce/protocol.h"
#include "tools/reproduce/reproduce.h"

namespace {

void add_reproduce_command(CLI::App& app) {
  auto o = std::make_shared<cg::reproduce::Options>();
  o->threads = cg::cli::default_threads();
  auto* cmd = app.add_subcommand(
      "reproduce", "The paper's experiments end to end: demonstrations, every variant trained, models and baselines "
                   "evaluated, Table 1, Figures 3-6, ETH/UCY, report.md (resumable)");
  cmd->add_option("--out", o->out, "output folder (created; rerun with the same flags to continue)")->required();
  cmd->add_flag("--quick", o->quick, "the <= 10 minute run: 1 training seed (same step budgets), 4 ETH/UCY windows");
  cmd->add_option("--seeds", o->seeds, "training seeds 1..K (default 3, or 1 with --quick)")->check(CLI::Range(1, 100));
  cmd->add_option("--threads", o->threads, "rollout threads (results do not depend on it; default: all cores)")
      ->check(CLI::Range(1, 256));
  cmd->add_option("--scene", o->scene, "circle-crossing scene (default: scenes/circle_crossing.toml)")
      ->check(CLI::ExistingFile);
  cmd->add_option(
         "--eth-ucy", o->eth_ucy,
         std::string("ETH/UCY dataset folder (default: ") + cg::reproduce::kDefaultEthUcyText + " of the repository)")
      ->check(CLI::ExistingDirectory);
  cmd->add_flag("--no-eth-ucy", o->no_eth_ucy, "skip the ETH/UCY stages (goal-conditioned navigation, human-likeness)");
  cmd->add_flag(
      "--quiet", [o](std::int64_t) { o->progress = false; }, "no stage or training progress lines");
  // Hidden: for tests, seconds instead of minutes.
  cmd->add_option("--budget-scale", o->budget_scale)->group("")->check(CLI::PositiveNumber);
  cmd->add_option("--eth-windows", o->eth_windows)->group("")->check(CLI::Range(1, 100000));
  cmd->callback([o] {
    bool finished = false;
    {
      const cg::cli::SigintScope sigint;
      finished = cg::reproduce::run(*o);
    }
    if (!finished) {
      std::cerr << "crowdgail reproduce: interrupted; finished stages are kept, rerun the same command to continue\n";
      throw CLI::RuntimeError(130);
    }
    std::cout << "reproduce: tables, figures and report in " << o->out << " (report.md)\n";
  });
}

}  // namespace
CROWDGAIL_COMMAND(90, add_reproduce_command);
