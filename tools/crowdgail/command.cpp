// The subcommand registry and the helpers every subcommand shares (command.h).
#include "tools/crowdgail/command.h"

#include <algorithm>
#include <csignal>
#include <stdexcept>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "learning/trainer.h"

namespace cg::cli {
namespace {

std::vector<std::pair<int, CommandSetup>>& registry() {
  static std::vector<std::pair<int, CommandSetup>> r;
  return r;
}

void on_sigint(int) { learn::interrupt_flag().store(true); }

}  // namespace

CommandRegistrar::CommandRegistrar(int order, CommandSetup setup) { registry().emplace_back(order, setup); }

void register_all(CLI::App& app) {
  auto& r = registry();
  std::sort(r.begin(), r.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  for (std::size_t i = 1; i < r.size(); ++i)
    if (r[i].first == r[i - 1].first)
      throw std::logic_error("two subcommands registered with help order " + std::to_string(r[i].first));
  for (const auto& [order, setup] : r) setup(app);
}

int default_threads() {
  const unsigned n = std::thread::hardware_concurrency();
  return n == 0 ? 1 : static_cast<int>(n);
}

SigintScope::SigintScope() { std::signal(SIGINT, on_sigint); }
SigintScope::~SigintScope() { std::signal(SIGINT, SIG_DFL); }

}  // namespace cg::cli
