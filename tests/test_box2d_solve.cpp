// The free-body path of b2World::Solve (sim/box2d_solve.h) against Box2D's own solver: the
// same episodes run with the path on and off must give the same bytes (every position and
// velocity double, every World contact, every outcome), and both of its branches (no touching
// contact; touching islands to Box2D beside free bodies) must have run.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include "sim/box2d_solve.h"
#include "sim/episode.h"
#include "sim/experts/experts.h"
#include "sim/scene.h"
#include "sim/world.h"

namespace fs = std::filesystem;

namespace {

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

/// Counts the points where `a` and `b` differ (0 when identical to the bit).
int differences(const cg::EpisodeResult& a, const cg::EpisodeResult& b) {
  int diff = 0;
  if (a.steps != b.steps || a.trajectories.size() != b.trajectories.size()) return 1;
  for (std::size_t k = 0; k < a.trajectories.size(); ++k) {
    const auto& p = a.trajectories[k].points;
    const auto& q = b.trajectories[k].points;
    if (p.size() != q.size()) return diff + 1;
    for (std::size_t i = 0; i < p.size(); ++i)
      diff += !(p[i].step == q[i].step && same_bits(p[i].position.x, q[i].position.x) &&
                same_bits(p[i].position.y, q[i].position.y) && same_bits(p[i].velocity.x, q[i].velocity.x) &&
                same_bits(p[i].velocity.y, q[i].velocity.y));
  }
  diff += !(a.contacts == b.contacts);
  for (std::size_t i = 0; i < a.agents.size(); ++i)
    diff += !(a.agents[i].outcome == b.agents[i].outcome && same_bits(a.agents[i].time_to_goal, b.agents[i].time_to_goal));
  return diff;
}

struct Paths {
  cg::Box2DSolveCounts on, off;  ///< Solve calls of the runs with the free-body path on / off.
};

/// Runs `run` with the free-body path on, then off, and checks the results are identical.
template <class Run>
void compare(const std::string& what, Run run, Paths& paths) {
  CAPTURE(what);
  const cg::Box2DSolveCounts c0 = cg::box2d_solve_counts();
  cg::set_box2d_free_body_solve(true);
  const std::vector<cg::EpisodeResult> fast = run();
  const cg::Box2DSolveCounts c1 = cg::box2d_solve_counts();
  cg::set_box2d_free_body_solve(false);
  const std::vector<cg::EpisodeResult> slow = run();
  const cg::Box2DSolveCounts c2 = cg::box2d_solve_counts();
  cg::set_box2d_free_body_solve(true);
  paths.on.free_body += c1.free_body - c0.free_body;
  paths.on.partial += c1.partial - c0.partial;
  paths.on.box2d += c1.box2d - c0.box2d;
  paths.off.free_body += c2.free_body - c1.free_body;
  paths.off.partial += c2.partial - c1.partial;
  paths.off.box2d += c2.box2d - c1.box2d;
  REQUIRE(fast.size() == slow.size());
  for (std::size_t e = 0; e < fast.size(); ++e) {
    CAPTURE(e);
    CHECK(differences(fast[e], slow[e]) == 0);
  }
}

/// Episodes seeds 0..n-1 of `scene` on this thread (the counters are per thread).
std::vector<cg::EpisodeResult> episodes(const cg::Scene& scene, int n, const std::string& policy = "") {
  cg::EpisodeOptions opt;
  opt.audit = false;
  opt.expert_override = policy;
  std::vector<cg::EpisodeResult> out;
  for (int s = 0; s < n; ++s) out.push_back(cg::run_episode(scene, s, opt));
  return out;
}

/// A jittered grid crowd at one person per 2.25 m^2 walking 6 m (bench/sim's), or pushed
/// into one point (`crush`), under ORCA: many touching contacts, many free bodies.
std::vector<cg::EpisodeResult> grid(int n, bool crush) {
  cg::Scene scene;
  scene.time_step = 0.25;
  scene.time_limit = crush ? 15.0 : 10.0;
  scene.substeps = 4;
  const int side = static_cast<int>(std::ceil(std::sqrt(static_cast<double>(n))));
  std::vector<cg::AgentDef> agents;
  for (int i = 0; i < n; ++i) {
    cg::AgentDef a;
    a.id = i;
    a.start = {1.5 * (i % side) + 0.1 * std::sin(7.0 * i), 1.5 * (i / side) + 0.1 * std::cos(3.0 * i)};
    const double th = 2.399963 * i;
    a.goal = crush ? cg::Vec2{0.75 * side, 0.75 * side} : a.start + cg::Vec2{std::cos(th), std::sin(th)} * 6.0;
    a.on_goal = crush ? cg::OnGoal::Stop : cg::OnGoal::Continue;
    a.v_pref = crush ? 1.3 : 1.0;
    agents.push_back(a);
  }
  cg::World world(scene, agents);
  cg::OrcaController orca(scene);
  std::vector<cg::Controller*> ctl(agents.size(), &orca);
  cg::EpisodeOptions opt;
  opt.audit = false;
  return {cg::run_world(world, ctl, 0, opt)};
}

/// Circle crossing's 5 agents replayed (kinematic bodies moved to recorded points) among its
/// own 5 ORCA walkers of another seed: kinematic and dynamic bodies in one world.
std::vector<cg::EpisodeResult> replay_among_walkers() {
  const cg::Scene scene = cg::load_scene(std::string(CROWDGAIL_SCENES_DIR) + "/circle_crossing.toml");
  cg::EpisodeOptions opt;
  opt.audit = false;
  opt.expert_override = "social_force";
  const cg::EpisodeResult recorded = cg::run_episode(scene, 0, opt);
  std::vector<const cg::AgentTrajectory*> episode;
  for (const auto& t : recorded.trajectories) episode.push_back(&t);
  const cg::TrajectorySet whole{recorded.trajectories};  // a whole recording: it ends at its latest row
  std::vector<cg::AgentDef> agents = cg::replay_agents(episode, whole.end_step(recorded.trajectories.front().episode));
  std::vector<cg::AgentTrajectory> paths = recorded.trajectories;
  const int replayed = static_cast<int>(agents.size());
  for (cg::AgentDef a : cg::resolve_agents(scene, 1)) {
    a.id = static_cast<int>(agents.size());
    agents.push_back(a);
    paths.emplace_back();
  }
  cg::World world(scene, agents);
  cg::ReplayController replay(paths);
  cg::OrcaController orca(scene);
  std::vector<cg::Controller*> ctl;
  for (int i = 0; i < static_cast<int>(agents.size()); ++i) ctl.push_back(i < replayed ? static_cast<cg::Controller*>(&replay) : &orca);
  cg::EpisodeOptions run;
  run.audit = false;
  return {cg::run_world(world, ctl, 0, run)};
}

}  // namespace

TEST_CASE("b2World::Solve's free-body path gives Box2D's own results, bit for bit") {
  Paths paths;
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(CROWDGAIL_SCENES_DIR))
    if (e.path().extension() == ".toml") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  REQUIRE(files.size() >= 6);
  for (const fs::path& file : files) {
    cg::Scene scene = cg::load_scene(file.string());
    if (cg::resolve_agents(scene, 0).size() > 1000) continue;  // the stadium: below, briefly
    scene.physics = cg::Physics::Box2D;  // crowdnav_circle_crossing ships kinematic
    scene.episode_end = cg::EpisodeEnd::AllAgents;
    compare(file.filename().string(), [&] { return episodes(scene, 6); }, paths);
    compare(file.filename().string() + " social_force", [&] { return episodes(scene, 3, "social_force"); }, paths);
  }
  cg::Scene stadium = cg::load_scene(std::string(CROWDGAIL_SCENES_DIR) + "/stadium_exit.toml");
  stadium.time_limit = 0.5;
  compare("stadium_exit, first 0.5 s", [&] { return episodes(stadium, 1); }, paths);
  compare("grid crowd of 200", [] { return grid(200, false); }, paths);
  compare("crush of 49", [] { return grid(49, true); }, paths);
  compare("replayed agents among ORCA walkers", [] { return replay_among_walkers(); }, paths);

  MESSAGE("Solve calls, path on: " << paths.on.free_body << " free-body, " << paths.on.partial
                                     << " Box2D's for the touching islands only, " << paths.on.box2d << " Box2D's");
  // Both branches ran (no touching contact; touching islands beside free bodies), and off means off.
  CHECK(paths.on.free_body > 1000);
  CHECK(paths.on.partial > 1000);
  CHECK(paths.on.box2d == 0);
  CHECK(paths.off.free_body == 0);
  CHECK(paths.off.partial == 0);
  CHECK(paths.off.box2d == paths.on.free_body + paths.on.partial);
}
