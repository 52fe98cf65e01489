// `crowdgail reproduce --out DIR [--quick] [--seeds K] [--threads T]`: the paper's
// experiments end to end (tools/crowdgail/reproduce.h, docs/reproduce.md).
#include <csignal>
#include <cstdio>
#include <iostream>
#include <memory>
#include <string>
#include <thread>

#include "learning/trainer.h"
#include "tools/crowdgail/command.h"
#include "tools/crowdgail/reproduce.h"

namespace {

std::string fmt(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

void on_sigint(int) { cg::learn::interrupt_flag().store(true); }

void add_reproduce_command(CLI::App& app) {
  auto o = std::make_shared<cg::reproduce::Options>();
  const unsigned hw = std::thread::hardware_concurrency();
  o->threads = hw == 0 ? 1 : static_cast<int>(hw);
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
  cmd->add_option("--eth-ucy", o->eth_ucy, "ETH/UCY dataset folder (default: the repository's assets/eth_ucy)")
      ->check(CLI::ExistingDirectory);
  cmd->add_flag("--no-eth-ucy", o->no_eth_ucy, "skip the goal-conditioned ETH/UCY stage");
  cmd->add_flag("--quiet", [o](std::int64_t) { o->progress = false; }, "no stage or training progress lines");
  // Hidden: for tests, seconds instead of minutes.
  cmd->add_option("--budget-scale", o->budget_scale)->group("")->check(CLI::PositiveNumber);
  cmd->add_option("--eth-windows", o->eth_windows)->group("")->check(CLI::Range(1, 100000));
  cmd->callback([o] {
    o->command_line = "crowdgail reproduce --out " + o->out + (o->quick ? " --quick" : "") +
                      (o->seeds > 0 ? " --seeds " + std::to_string(o->seeds) : "") + " --threads " +
                      std::to_string(o->threads) + (o->no_eth_ucy ? " --no-eth-ucy" : "") +
                      (o->budget_scale != 1.0 ? " --budget-scale " + fmt(o->budget_scale) : "") +
                      (o->eth_windows > 0 ? " --eth-windows " + std::to_string(o->eth_windows) : "");
    std::signal(SIGINT, on_sigint);
    const bool finished = cg::reproduce::run(*o);
    std::signal(SIGINT, SIG_DFL);
    if (!finished) {
      std::cerr << "crowdgail reproduce: interrupted; finished stages are kept, rerun the same command to continue\n";
      throw CLI::RuntimeError(130);
    }
    std::cout << "reproduce: tables, figures and report in " << o->out << " (report.md)\n";
  });
}

}  // namespace
CROWDGAIL_COMMAND(70, add_reproduce_command);
