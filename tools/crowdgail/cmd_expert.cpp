// `crowdgail expert --scene FILE --episodes N [--seed S] [--policy orca|social_force]
//  --out TRAJ.csv [--json SUMMARY.json] [--threads T] [--no-audit]`: runs N expert episodes
// (scene seeds S, S+1, ...), writes every agent's trajectory (episode id = the scene seed),
// prints a summary and optionally writes it as JSON. Outputs are written atomically.
#include <cstdint>
#include <cstdio>
#include <iostream>
#include <limits>
#include <memory>
#include <string>
#include <utility>

#include <nlohmann/json.hpp>

#include "sim/distributed.h"
#include "sim/episode.h"
#include "sim/scene.h"
#include "sim/trajectory.h"
#include "sim/util/atomic_file.h"
#include "sim/util/errors.h"
#include "sim/util/ranks.h"
#include "tools/crowdgail/command.h"

namespace {

struct ExpertOptions {
  std::string scene;
  int episodes = 1;
  std::int64_t seed = 0;
  std::string policy;  ///< empty: each agent's own controller
  std::string out;
  std::string json;
  int threads = cg::cli::default_threads();
  bool no_audit = false;
};

void run_expert(const ExpertOptions& o) {
  if (o.episodes < 1)
    throw cg::InputError({"--episodes"}, "'" + std::to_string(o.episodes) + "' is not allowed; expected at least 1");
  if (o.seed < 0 || o.seed + o.episodes - 1 > std::numeric_limits<int>::max())
    throw cg::InputError({"--seed"}, "'" + std::to_string(o.seed) +
                                         "' is not allowed; seeds (episode ids) S..S+N-1 must lie in 0..2147483647");
  if (o.threads < 1)
    throw cg::InputError({"--threads"}, "'" + std::to_string(o.threads) + "' is not allowed; expected at least 1");
  if (o.out.empty() && o.json.empty())
    throw cg::InputError({"--out"}, "nothing to write; give --out TRAJ.csv, --json SUMMARY.json or both");
  const cg::Scene scene = cg::load_scene(o.scene);
  cg::EpisodeOptions opt;
  opt.audit = !o.no_audit;
  opt.expert_override = o.policy;
  auto results = cg::run_episodes_on_ranks(scene, static_cast<std::uint64_t>(o.seed), o.episodes, opt, o.threads, {},
                                           cg::ranks::Deliver::Root);
  if (!cg::ranks::is_root()) return;  // under MPI rank 0 writes what one process would
  const cg::EpisodeSummary summary = cg::summarize(results, opt.audit);
  // The robot's outcome apart from the humans' (CrowdNav reports the robot's only).
  const nlohmann::json robot = cg::summarize_role(results, "robot"), humans = cg::summarize_role(results, "human");
  // The trajectories are moved into the CSV's set (results keep the outcomes, used above).
  if (!o.out.empty()) cg::write_trajectory_csv(o.out, cg::merge_trajectories(std::move(results)), o.threads);
  std::cout << scene.name << " (" << o.scene << "), seeds " << o.seed << ".." << o.seed + o.episodes - 1
            << (o.policy.empty() ? std::string() : ", policy " + o.policy) << "\n"
            << summary.to_text();
  for (const nlohmann::json* r : {&robot, &humans}) {
    if ((*r)["agents"].get<int>() == 0) continue;
    char buf[256];
    std::snprintf(
        buf, sizeof buf, "%-6s success %d (%.4f)  collision %d (%.4f)  timeout %d (%.4f)  mean time to goal %s s\n",
        (*r)["role"].get<std::string>().c_str(), (*r)["success"].get<int>(), (*r)["success_rate"].get<double>(),
        (*r)["collision"].get<int>(), (*r)["collision_rate"].get<double>(), (*r)["timeout"].get<int>(),
        (*r)["timeout_rate"].get<double>(), (*r)["mean_time_to_goal"].dump().c_str());
    std::cout << buf;
  }
  if (!o.out.empty()) std::cout << "trajectories: " << o.out << "\n";
  if (!o.json.empty()) {
    nlohmann::json j = summary.to_json();
    j["robot"] = robot;
    j["humans"] = humans;
    j["scene"] = scene.name;
    j["first_seed"] = o.seed;
    j["policy"] = o.policy.empty() ? nlohmann::json(nullptr) : nlohmann::json(o.policy);
    cg::write_file_atomic(o.json, j.dump(2) + "\n");
  }
}

void add_expert_command(CLI::App& app) {
  auto o = std::make_shared<ExpertOptions>();
  auto* cmd = app.add_subcommand("expert", "Run expert (ORCA / social force) episodes and write demonstrations");
  cmd->add_option("--scene", o->scene, "Scene TOML file")->required();
  cmd->add_option("--episodes", o->episodes, "Number of episodes N")->required();
  cmd->add_option("--seed", o->seed, "First scene seed S; episode i uses seed S+i and has id S+i (default 0)");
  cmd->add_option("--policy", o->policy, "Run every orca/social_force/policy agent with this expert")
      ->check(CLI::IsMember({"orca", "social_force"}));
  cmd->add_option("--out", o->out, "Trajectory CSV to write (atomically); --out, --json or both");
  cmd->add_option("--json", o->json, "Summary JSON to write (atomically)");
  cmd->add_option("--threads", o->threads,
                  "Episodes run in parallel; results do not depend on it (default: all cores)");
  cmd->add_flag("--no-audit", o->no_audit, "Skip the FCL audit (faster; collisions and comfort not measured)");
  cmd->callback([o] { run_expert(*o); });
}

}  // namespace
CROWDGAIL_COMMAND(20, add_expert_command);
