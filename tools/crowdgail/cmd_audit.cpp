// `crowdgail audit TRAJ.csv [--comfort D] [--scene FILE] [--sampled] [--json REPORT.json]`:
// audits any trajectory file for collisions (between samples too, unless --sampled) and
// comfort violations with FCL (sim/audit.h, docs/audit.md), prints a summary and optionally
// writes the JSON report atomically.
#include <cmath>
#include <iostream>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "sim/audit.h"
#include "sim/scene.h"
#include "sim/trajectory.h"
#include "sim/util/errors.h"
#include "tools/crowdgail/command.h"

namespace {

struct AuditOptions {
  std::string trajectory;
  std::optional<double> comfort;  ///< m
  std::string scene;
  std::string json;
  bool sampled = false;  ///< collisions at the samples only, not between them
};

void run_audit(const AuditOptions& o) {
  if (o.comfort && !(std::isfinite(*o.comfort) && *o.comfort >= 0)) {
    std::ostringstream v;
    v << *o.comfort;
    throw cg::InputError({"--comfort", 0, 0}, "'" + v.str() + "' is not allowed; expected a distance >= 0 (m)");
  }
  const cg::TrajectorySet set = cg::read_trajectory_csv(o.trajectory);
  std::vector<cg::Obstacle> obstacles;
  double comfort = cg::kDefaultComfortDistance;
  if (!o.scene.empty()) {
    cg::Scene scene = cg::load_scene(o.scene);
    obstacles = std::move(scene.obstacles);
    comfort = scene.comfort_distance;
  }
  if (o.comfort) comfort = *o.comfort;
  const cg::AuditReport report = cg::audit_trajectories(set, obstacles, comfort, !o.sampled);
  std::cout << o.trajectory << ": comfort distance " << comfort << " m, " << obstacles.size() << " obstacles, "
            << (o.sampled ? "collisions at the samples only" : "collisions swept between samples") << "\n"
            << report.to_text();
  if (!o.json.empty()) report.write_json(o.json);
}

void add_audit_command(CLI::App& app) {
  auto o = std::make_shared<AuditOptions>();
  auto* cmd = app.add_subcommand("audit", "Audit a trajectory CSV for collisions and comfort violations (FCL)");
  cmd->add_option("TRAJ", o->trajectory, "Trajectory CSV (episode,agent,step,t,x,y,vx,vy,goal_x,goal_y,radius)")
      ->required();
  cmd->add_option("--comfort", o->comfort,
                  "Comfort distance in m for every agent (default: the scene's, else 0.2, CrowdNav's)");
  cmd->add_option("--scene", o->scene, "Scene TOML whose obstacles are audited too");
  cmd->add_option("--json", o->json, "Write the JSON report here (atomically)");
  cmd->add_flag("--sampled", o->sampled,
                "Collisions at the samples only (default: also between samples, on the linear motion from one "
                "row to the next)");
  cmd->callback([o] { run_audit(*o); });
}

}  // namespace
CROWDGAIL_COMMAND(30, add_audit_command);
