// `crowdgail scene check FILE...` validates scene files (parsing, then placing the agents
// of seed 0 to catch impossible placements); `crowdgail scene show FILE [--seed S]
// [--json]` prints the resolved agents of one episode.
#include <cstdint>
#include <cstdio>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "sim/scene.h"
#include "sim/util/errors.h"
#include "tools/crowdgail/command.h"

namespace {

struct SceneOptions {
  std::vector<std::string> files;
  std::string file;
  std::uint64_t seed = 0;
  bool json = false;
};

int count_role(const std::vector<cg::AgentDef>& agents, const std::string& role) {
  int n = 0;
  for (const auto& a : agents) n += a.role == role;
  return n;
}

void run_check(const SceneOptions& args) {
  bool all_ok = true;
  for (const std::string& file : args.files) {
    try {
      const cg::Scene scene = cg::load_scene(file);
      const auto agents = cg::resolve_agents(scene, 0);
      const int robots = count_role(agents, "robot");
      std::cout << file << ": ok (" << agents.size() << " agents at seed 0";
      if (robots > 0) std::cout << ", " << robots << " robot";
      std::cout << ", " << scene.obstacles.size() << " obstacles, " << scene.generators.size()
                << " generators, time_step " << scene.time_step << " s)\n";
    } catch (const cg::InputError& e) {
      std::cerr << e.what() << "\n";
      all_ok = false;
    }
  }
  if (!all_ok) throw CLI::RuntimeError(2);
}

void run_show(const SceneOptions& args) {
  const cg::Scene scene = cg::load_scene(args.file);
  const auto agents = cg::resolve_agents(scene, args.seed);
  if (args.json) {
    // Keys in the order of issue 2's schema; nlohmann prints doubles round-trip exact.
    nlohmann::ordered_json out;
    out["scene"] = scene.name;
    out["seed"] = args.seed;
    out["time_step"] = scene.time_step;
    out["physics"] = cg::to_string(scene.physics);
    out["episode_end"] = cg::to_string(scene.episode_end);
    out["orca"] = {{"stopped_as_obstacle", scene.orca.stopped_as_obstacle},
                   {"arithmetic", scene.orca.float_arithmetic ? "float" : "double"}};
    out["agents"] = nlohmann::ordered_json::array();
    for (const auto& a : agents) {
      nlohmann::ordered_json j;
      j["id"] = a.id;
      j["start"] = {a.start.x, a.start.y};
      j["goal"] = {a.goal.x, a.goal.y};
      j["radius"] = a.radius;
      j["v_pref"] = a.v_pref;
      j["controller"] = a.controller;
      j["visible"] = a.visible;
      j["group"] = a.group;
      out["agents"].push_back(std::move(j));
    }
    std::cout << out.dump(2) << "\n";
    return;
  }
  std::printf("scene %s (%s), seed %llu: %zu agents, time_step %g s, time_limit %g s, %zu obstacles\n",
              scene.name.c_str(), scene.path.c_str(), static_cast<unsigned long long>(args.seed), agents.size(),
              scene.time_step, scene.time_limit, scene.obstacles.size());
  std::printf("physics %s, episode_end %s, orca: stopped_as_obstacle %s, arithmetic %s\n", cg::to_string(scene.physics),
              cg::to_string(scene.episode_end), scene.orca.stopped_as_obstacle ? "true" : "false",
              scene.orca.float_arithmetic ? "float" : "double");
  std::printf("%4s %-6s %9s %9s %9s %9s %6s %6s %-12s %-7s %5s %-8s\n", "id", "role", "start_x", "start_y", "goal_x",
              "goal_y", "r[m]", "v[m/s]", "controller", "visible", "group", "on_goal");
  for (const auto& a : agents)
    std::printf("%4d %-6s %9.4f %9.4f %9.4f %9.4f %6.3f %6.3f %-12s %-7s %5d %-8s\n", a.id, a.role.c_str(), a.start.x,
                a.start.y, a.goal.x, a.goal.y, a.radius, a.v_pref, a.controller.c_str(), a.visible ? "yes" : "no",
                a.group, cg::to_string(a.on_goal));
}

void add_scene_commands(CLI::App& app) {
  auto args = std::make_shared<SceneOptions>();
  auto* scene = app.add_subcommand("scene", "Validate scene files or print the agents of one episode");
  scene->require_subcommand(1);

  auto* check = scene->add_subcommand("check", "Validate scene files (exit status 2 if any is bad)");
  check->add_option("files", args->files, "Scene files (.toml)")->required();
  check->callback([args] { run_check(*args); });

  auto* show = scene->add_subcommand("show", "Print the resolved agents of one episode");
  show->add_option("file", args->file, "Scene file (.toml)")->required();
  show->add_option("--seed", args->seed, "Episode seed (default 0)");
  show->add_flag("--json", args->json, "Print JSON instead of a table");
  show->callback([args] { run_show(*args); });
}

}  // namespace

CROWDGAIL_COMMAND(10, add_scene_commands);
