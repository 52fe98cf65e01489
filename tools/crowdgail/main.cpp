// crowdgail: the command-line program. Subcommands live in cmd_*.cpp files.
#include <cstdio>
#include <iostream>
#include <utility>
#include <vector>
#include <algorithm>

#include "sim/util/errors.h"
#include "tools/crowdgail/command.h"

namespace cg::cli {
namespace {
std::vector<std::pair<int, CommandSetup>>& registry() {
  static std::vector<std::pair<int, CommandSetup>> r;
  return r;
}
}  // namespace

CommandRegistrar::CommandRegistrar(int order, CommandSetup setup) {
  registry().emplace_back(order, setup);
}

void register_all(CLI::App& app) {
  auto& r = registry();
  std::stable_sort(r.begin(), r.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  for (const auto& [order, setup] : r) setup(app);
}

}  // namespace cg::cli

int main(int argc, char** argv) {
  CLI::App app{"crowdgail: physics-backed crowd navigation simulator and imitation learner"};
  app.require_subcommand(1);
  app.set_help_all_flag("--help-all", "Show help for every subcommand");
  cg::cli::register_all(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);  // prints CLI11's message naming the flag
    return 2;
  } catch (const cg::InputError& e) {
    std::cerr << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "crowdgail: error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
