#pragma once
// `crowdgail reproduce`: the paper's experiments end to end (docs/reproduce.md), a library the
// CLI (tools/crowdgail/cmd_reproduce.cpp) and the tests call.
// Stages, each resumable (its outputs are checked, i.e. they exist and parse, and are not
// redone): demonstrations -> training of every variant per training seed -> evaluation of
// the models and the baselines -> ETH/UCY goal-conditioned navigation (when the data is
// present) -> human-likeness (the goal protocol on the held-out scenes, same condition) ->
// tables -> figures -> report. Everything lives under one output folder.
// The protocol is in protocol.h, the stages in stages.h, the statistics in tables.h.
#include <string>

namespace cg::reproduce {

struct Options {
  std::string out;          ///< output folder (created).
  bool quick = false;       ///< the <= 10 minute budget (1 training seed).
  int seeds = 0;            ///< training seeds 1..K; 0 = 3 (full) or 1 (quick).
  int threads = 1;          ///< rollout threads; results do not depend on it.
  std::string scene;        ///< circle-crossing scene; empty = find scenes/circle_crossing.toml.
  std::string eth_ucy;      ///< ETH/UCY dataset folder; empty = the repository's assets/eth_ucy.
  bool no_eth_ucy = false;  ///< skip the ETH/UCY stage.
  /// Hidden (tests): multiplies every training budget (env steps and BC epochs), > 0.
  double budget_scale = 1.0;
  /// Hidden (tests): ETH/UCY windows (episodes) evaluated; 0 = the mode's default.
  int eth_windows = 0;
  bool progress = true;  ///< stage lines and training progress on stderr.
};

/// The `crowdgail reproduce` command that gives these options (the report's "command").
std::string command_line(const Options& options);

/// Runs (or continues) the whole reproduction; throws InputError for bad options or inputs.
/// Returns false when interrupted (Ctrl-C): finished stages are kept, rerun to continue.
bool run(const Options& options);

}  // namespace cg::reproduce
