#pragma once
// The convention every `crowdgail` subcommand follows (one cmd_NAME.cpp per command):
//   - an options struct (NameOptions) held in a std::shared_ptr that the CLI11 callback
//     captures: no function-level statics, so registering twice gives two independent sets;
//   - a run function that takes the options and does the work (errors as cg::InputError,
//     which main() prints and turns into exit status 2);
//   - CROWDGAIL_COMMAND(order, add_name_command) registers the setup; main.cpp adds every
//     command to the app in ascending `order` (the help's order), and no two commands share
//     an order, so adding a command never edits main.cpp.
// --threads defaults to default_threads() everywhere; long jobs install a SigintScope.
#include <CLI/CLI.hpp>

namespace cg::cli {

using CommandSetup = void (*)(CLI::App& app);

struct CommandRegistrar {
  CommandRegistrar(int order, CommandSetup setup);
};

/// Runs every registered setup function in ascending order; throws std::logic_error when two
/// commands were registered with the same order.
void register_all(CLI::App& app);

/// Every --threads' default: the hardware threads (all cores), at least 1.
int default_threads();

/// While alive, Ctrl-C (SIGINT) sets learn::interrupt_flag(): training saves a checkpoint
/// after the current iteration and returns. The default handler comes back on destruction.
class SigintScope {
 public:
  SigintScope();
  ~SigintScope();
  SigintScope(const SigintScope&) = delete;
  SigintScope& operator=(const SigintScope&) = delete;
};

}  // namespace cg::cli

#define CROWDGAIL_CONCAT2(a, b) a##b
#define CROWDGAIL_CONCAT(a, b) CROWDGAIL_CONCAT2(a, b)
/// CROWDGAIL_COMMAND(10, add_scene_command): calls add_scene_command(app) at start-up.
#define CROWDGAIL_COMMAND(order, fn) \
  static ::cg::cli::CommandRegistrar CROWDGAIL_CONCAT(crowdgail_registrar_, __LINE__)(order, fn)
