// The free-body path of b2World::Solve and the time-of-impact search of b2World::SolveTOI
// (sim/box2d_solve.h) against Box2D's own: the same episodes run with each replacement on and
// off must give the same bytes (every position and velocity double, every World contact, every
// outcome), and every branch of each (Solve: no touching contact, touching islands to Box2D
// beside free bodies; SolveTOI: events, times of impact known without b2TimeOfImpact) must have run.
#include <doctest/doctest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include "sim/box2d_solve.h"
#include "sim/episode.h"
#include "sim/eval/baselines.h"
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

/// Runs `run` with a replacement on (`set(true)`), then off, and leaves it on; the two runs'
/// results must be identical. Returns the counters `read()` before, between and after.
template <class Counts, class Run, class Set, class Read>
std::array<Counts, 3> run_on_off(const std::string& what, Run run, Set set, Read read) {
  CAPTURE(what);
  std::array<Counts, 3> c;
  c[0] = read();
  set(true);
  const std::vector<cg::EpisodeResult> fast = run();
  c[1] = read();
  set(false);
  const std::vector<cg::EpisodeResult> slow = run();
  c[2] = read();
  set(true);
  REQUIRE(fast.size() == slow.size());
  for (std::size_t e = 0; e < fast.size(); ++e) {
    CAPTURE(e);
    CHECK(differences(fast[e], slow[e]) == 0);
  }
  return c;
}

/// The free-body path of Solve on and off; its call counts added to `paths`.
template <class Run>
void compare(const std::string& what, Run run, Paths& paths) {
  const auto c = run_on_off<cg::Box2DSolveCounts>(what, run, cg::set_box2d_free_body_solve, cg::box2d_solve_counts);
  const auto add = [](cg::Box2DSolveCounts& sum, const cg::Box2DSolveCounts& a, const cg::Box2DSolveCounts& b) {
    sum.free_body += b.free_body - a.free_body;
    sum.partial += b.partial - a.partial;
    sum.box2d += b.box2d - a.box2d;
  };
  add(paths.on, c[0], c[1]);
  add(paths.off, c[1], c[2]);
}

/// The time-of-impact search of SolveTOI on and off; its counts added to `on` and `off`.
template <class Run>
void compare_toi(const std::string& what, Run run, cg::Box2DToiCounts& on, cg::Box2DToiCounts& off) {
  const auto c = run_on_off<cg::Box2DToiCounts>(what, run, cg::set_box2d_toi_search, cg::box2d_toi_counts);
  const auto add = [](cg::Box2DToiCounts& sum, const cg::Box2DToiCounts& a, const cg::Box2DToiCounts& b) {
    sum.searched += b.searched - a.searched;
    sum.box2d += b.box2d - a.box2d;
    sum.events += b.events - a.events;
    sum.not_solid += b.not_solid - a.not_solid;
    sum.skipped += b.skipped - a.skipped;
    sum.added += b.added - a.added;
  };
  add(on, c[0], c[1]);
  add(off, c[1], c[2]);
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

/// Two blocks of `n` agents each (rows 0.7 m apart, jittered) running through each other at
/// `speed` m/s, straight at their goals and blind to everyone: bodies that would pass through
/// one another in a substep without continuous collision, so the time-of-impact events come
/// thick, many of them moving bodies out of their broad-phase boxes.
std::vector<cg::EpisodeResult> stampede(int n, double speed) {
  cg::Scene scene;
  scene.time_step = 0.25;
  scene.time_limit = 6.0;
  scene.substeps = 4;
  std::vector<cg::AgentDef> agents;
  for (int side = 0; side < 2; ++side)
    for (int i = 0; i < n; ++i) {
      cg::AgentDef a;
      a.id = static_cast<int>(agents.size());
      const double x = (side == 0 ? -4.0 : 4.0) + (side == 0 ? -1 : 1) * 0.7 * (i / 8) + 0.05 * std::sin(5.0 * i);
      const double y = 0.7 * (i % 8) + 0.05 * std::cos(3.0 * i + side);
      a.start = {x, y};
      a.goal = {-x, y + (side == 0 ? 0.35 : -0.35)};
      a.v_pref = speed;
      a.on_goal = cg::OnGoal::Stop;
      agents.push_back(a);
    }
  cg::World world(scene, agents);
  cg::StraightLineController straight;
  std::vector<cg::Controller*> ctl(agents.size(), &straight);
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

/// Calls compare(name, run) for every case both replacements are checked on: each shipped scene
/// on Box2D (ORCA, seeds 0-5; social force, 0-2), the stadium's first 0.5 s, the grid of 200, the
/// crush of 49, the replay mix and two stampedes (3 and 10 m/s).
template <class Compare>
void every_case(Compare compare) {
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
    compare(file.filename().string(), [&] { return episodes(scene, 6); });
    compare(file.filename().string() + " social_force", [&] { return episodes(scene, 3, "social_force"); });
  }
  cg::Scene stadium = cg::load_scene(std::string(CROWDGAIL_SCENES_DIR) + "/stadium_exit.toml");
  stadium.time_limit = 0.5;
  compare("stadium_exit, first 0.5 s", [&] { return episodes(stadium, 1); });
  compare("grid crowd of 200", [] { return grid(200, false); });
  compare("crush of 49", [] { return grid(49, true); });
  compare("replayed agents among ORCA walkers", [] { return replay_among_walkers(); });
  compare("stampede at 3 m/s", [] { return stampede(40, 3.0); });
  compare("stampede at 10 m/s", [] { return stampede(40, 10.0); });
}

}  // namespace

TEST_CASE("b2World::Solve's free-body path gives Box2D's own results, bit for bit") {
  Paths paths;
  every_case([&](const std::string& what, auto run) { compare(what, run, paths); });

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

TEST_CASE("b2World::SolveTOI's search gives Box2D's own results, bit for bit") {
  cg::Box2DToiCounts on, off;
  every_case([&](const std::string& what, auto run) { compare_toi(what, run, on, off); });

  MESSAGE("SolveTOI calls, search on: " << on.searched << " searched (" << on.events << " events, " << on.not_solid
                                        << " not solid, " << on.added << " contacts added by them, " << on.skipped
                                        << " times of impact known apart), " << on.box2d << " Box2D's");
  CHECK(on.searched > 1000);
  CHECK(on.events > 10000);
  CHECK(on.added > 1000);
  CHECK(on.skipped > 1000);
  CHECK(on.box2d == 0);
  CHECK(off.searched == 0);
  CHECK(off.box2d == on.searched);
}
