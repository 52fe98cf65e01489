// `crowdgail import eth-ucy PATH --out TRAJ.csv [--window SECONDS] [--radius M]`: ETH/UCY
// pedestrian files (Social-GAN's text format) to our trajectory CSV (sim/eval/eth_ucy.h).
#include <cmath>
#include <iostream>
#include <memory>
#include <string>

#include "sim/eval/eth_ucy.h"
#include "sim/trajectory.h"
#include "sim/util/errors.h"
#include "tools/crowdgail/command.h"

namespace {

struct ImportOptions {
  std::string path;
  std::string out;
  double window = 0.0;  // s
  double radius = 0.3;  // m
};

void run_import(const ImportOptions& a) {
  cg::ImportOptions o;
  o.window = a.window;
  o.radius = a.radius;
  std::vector<cg::EthUcyFile> files;
  for (const auto& f : cg::eth_ucy_files(a.path)) files.push_back(cg::read_eth_ucy(f));
  const cg::ImportResult r = cg::import_eth_ucy(files, o);
  if (r.set.trajectories.empty())
    throw cg::InputError({a.path}, "no pedestrian track with at least 2 annotations; nothing to import");
  cg::write_trajectory_csv(a.out, r.set);
  for (const auto& e : r.episodes)
    std::cout << "episode " << e.episode << ": " << e.file << " frames " << e.first_frame << ".." << e.last_frame
              << ", " << e.agents << " pedestrians\n";
  std::cout << "wrote " << a.out << ": " << r.episodes.size() << " episodes, " << r.set.trajectories.size()
            << " trajectories (dt 0.4 s, radius " << a.radius << " m)\n";
}

void add_import_commands(CLI::App& app) {
  auto* imp = app.add_subcommand("import", "Import external trajectory data");
  imp->require_subcommand(1);
  auto* eth = imp->add_subcommand("eth-ucy", "ETH/UCY text files (frame ped x y) to a trajectory CSV");
  auto args = std::make_shared<ImportOptions>();
  eth->add_option("PATH", args->path, "an ETH/UCY .txt file or a folder of them")->required();
  eth->add_option("--out", args->out, "trajectory CSV to write")->required();
  eth->add_option("--window", args->window, "s: one episode per time window of this length (default: one per file)")
      ->check(CLI::NonNegativeNumber);
  eth->add_option("--radius", args->radius, "m: radius given to every pedestrian")->check(CLI::PositiveNumber);
  eth->callback([args] {
    if (!std::isfinite(args->window) || !std::isfinite(args->radius))
      throw cg::InputError({"--window/--radius"}, "must be finite numbers");
    run_import(*args);
  });
}

}  // namespace
CROWDGAIL_COMMAND(70, add_import_commands);
