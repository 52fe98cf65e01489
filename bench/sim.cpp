// build/bench/sim: simulator throughput with ORCA agents, the whole episode loop timed
// (ORCA controller, Box2D world, trajectory recording, and the FCL audit when on).
// Times are the thread's CPU time (the machine is shared). One JSON object per line:
//   {"bench":"sim","case":"orca_6","metric":"agent_steps_per_s","value":..,"unit":"agent-steps/s","agents":6,"audit":true}
//   {"bench":"sim","case":"orca_6","metric":"step_latency_us","value":..,"unit":"us","agents":6,"audit":true}
// Cases: orca_6 = CrowdNav's circle crossing (scenes/crowdnav_circle_crossing.toml: robot
// + 5 humans, the setting of CrowdNav's 40,000 agent-steps/s) on Box2D physics, ending when
// every agent is home; crowdnav_6 = that scene as shipped (kinematic physics, float ORCA,
// the episode ends with the robot's, as in CrowdNav); 50, 500, 5000 agents = a
// jittered grid crowd made here at constant density (one person per 2.25 m^2), each walking
// 6 m in a random direction, so cost per agent-step can be compared across sizes;
// orca_5000_tiles = 100 copies of the 50-agent crowd 50 m apart in one World (each agent does
// orca_50's work: against orca_50 it measures what sharing a World with 4,950 others costs).
// stadium_50000 = scenes/stadium_exit.toml (50,000 spectators, eight gates), its first 10 s,
// with the per-step latency percentiles. cli_expert_500 = the user's job `crowdgail expert
// --scene scenes/crowdnav_circle_crossing.toml --episodes 500 --seed 1000 --threads 2 --out
// F.csv` on the CLI's path (scene load, episodes with the audit, summary, CSV written), in
// wall-clock seconds beside CrowdNav's 2.24 s for those 500 cases (process start excluded);
// cli_process_500 = that command run as the user runs it, the built program in a process of its
// own (process start, loading its shared libraries, exit included): wall and CPU time, median of 10.
// threads_2 = 1000 episodes of CrowdNav's scene on Box2D, and 5000 as shipped, on 1 and on 2
// threads, wall clock and process CPU time, best of 5 each; the speed-up's line also gives the
// machine's 1-minute load average before and after (a second core is only there when it is free).
// Usage: sim [--quick] [--case NAME] (--quick: fewer repetitions, for smoke tests; --case:
// only that case, e.g. orca_6, for profiling).
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <random>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "sim/episode.h"
#include "sim/experts/experts.h"
#include "sim/scene.h"
#include "sim/trajectory.h"
#include "sim/world.h"

namespace {

/// CPU time of the calling thread (s). The machine is shared: wall time would count other
/// processes' time slices; for this single-threaded loop CPU time is the wall time of an
/// idle machine.
double cpu_seconds() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

/// A square grid crowd of n agents at spacing 1.5 m (jitter +-0.3 m), goals 6 m away.
std::vector<cg::AgentDef> grid_crowd(int n, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> jitter(-0.3, 0.3), angle(0.0, 2.0 * M_PI);
  const int side = static_cast<int>(std::ceil(std::sqrt(static_cast<double>(n))));
  std::vector<cg::AgentDef> agents;
  for (int i = 0; i < n; ++i) {
    cg::AgentDef a;
    a.id = i;
    a.start = {1.5 * (i % side) + jitter(rng), 1.5 * (i / side) + jitter(rng)};
    const double th = angle(rng);
    a.goal = a.start + cg::Vec2{std::cos(th), std::sin(th)} * 6.0;
    a.radius = 0.3;
    a.v_pref = 1.0;
    a.on_goal = cg::OnGoal::Continue;
    agents.push_back(a);
  }
  return agents;
}

/// The open ground the grid crowds walk on: 0.25 s steps of 4 substeps, 10 s (40 steps).
cg::Scene grid_scene(std::string name) {
  cg::Scene scene;
  scene.name = std::move(name);
  scene.time_step = 0.25;
  scene.time_limit = 10.0;
  scene.substeps = 4;
  return scene;
}

/// `tiles` grid crowds of n agents (seeds seed, seed + 1, ...) 50 m apart on a 10-wide
/// lattice: a crowd spans about 23 m with its goals, so no agent of one comes within ORCA's
/// 10 m neighbour distance of another's.
std::vector<cg::AgentDef> tiled_grid_crowds(int n, int tiles, std::uint32_t seed) {
  std::vector<cg::AgentDef> agents;
  for (int t = 0; t < tiles; ++t) {
    const cg::Vec2 offset{50.0 * (t % 10), 50.0 * (t / 10)};
    for (cg::AgentDef a : grid_crowd(n, seed + static_cast<std::uint32_t>(t))) {
      a.id = static_cast<int>(agents.size());
      a.start = a.start + offset;
      a.goal = a.goal + offset;
      agents.push_back(a);
    }
  }
  return agents;
}

struct Measure {
  double agent_steps_per_s = 0;
  double step_latency_us = 0;  ///< mean CPU time of one control step (all agents)
  double p50_latency_us = 0, p90_latency_us = 0, p99_latency_us = 0;
};

/// Runs the episode loop on `agents` for the scene's time limit, `reps` times.
Measure run(const cg::Scene& scene, const std::vector<std::vector<cg::AgentDef>>& episodes, bool audit) {
  cg::EpisodeOptions opt;
  opt.audit = audit;
  std::vector<double> lat;
  long long agent_steps = 0;
  double total_s = 0;
  for (const auto& agents : episodes) {
    cg::World world(scene, agents);
    cg::OrcaController orca(scene);
    std::vector<cg::Controller*> ctl(agents.size(), &orca);
    double last = cpu_seconds();
    const double t0 = last;
    const cg::EpisodeResult r = cg::run_world(world, ctl, 0, opt, [&](const cg::World& w, std::span<const cg::Vec2>) {
      const double now = cpu_seconds();
      lat.push_back(1e6 * (now - last));
      last = now;
      (void)w;
    });
    total_s += cpu_seconds() - t0;
    for (const auto& t : r.trajectories) agent_steps += static_cast<long long>(t.points.size()) - 1;
  }
  Measure m;
  m.agent_steps_per_s = agent_steps / total_s;
  double sum = 0;
  for (double v : lat) sum += v;
  m.step_latency_us = sum / lat.size();
  std::sort(lat.begin(), lat.end());
  auto pct = [&](double q) { return lat[static_cast<std::size_t>(q * static_cast<double>(lat.size() - 1))]; };
  m.p50_latency_us = pct(0.5);
  m.p90_latency_us = pct(0.9);
  m.p99_latency_us = pct(0.99);
  return m;
}

void print(const char* c, const char* metric, double value, const char* unit, int agents, bool audit) {
  std::printf("{\"bench\":\"sim\",\"case\":\"%s\",\"metric\":\"%s\",\"value\":%.6g,\"unit\":\"%s\",\"agents\":%d,"
              "\"audit\":%s,\"clock\":\"thread_cpu\"}\n",
              c, metric, value, unit, agents, audit ? "true" : "false");
  std::fflush(stdout);
}

void report(const std::string& name, int agents, bool audit, const Measure& m, bool percentiles = false) {
  print(name.c_str(), "agent_steps_per_s", m.agent_steps_per_s, "agent-steps/s", agents, audit);
  print(name.c_str(), "step_latency_us", m.step_latency_us, "us", agents, audit);
  if (percentiles) {
    print(name.c_str(), "step_latency_p50_us", m.p50_latency_us, "us", agents, audit);
    print(name.c_str(), "step_latency_p90_us", m.p90_latency_us, "us", agents, audit);
  }
  print(name.c_str(), "step_latency_p99_us", m.p99_latency_us, "us", agents, audit);
}

/// CPU time of the whole process, every thread (s).
double process_cpu_seconds() {
  timespec ts;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

/// A job's times: of one run, or the best of several (cli_expert_seconds).
struct JobTime {
  double wall_s = 1e300;  ///< wall clock, s
  double cpu_s = 1e300;   ///< CPU time summed over the threads, s
};

/// The user's expert job on the CLI's path (the best of `reps`).
JobTime cli_expert_seconds(int reps) {
  const std::string out = "/tmp/crowdgail_bench_sim_" + std::to_string(::getpid()) + ".csv";
  JobTime best;
  for (int r = 0; r < reps; ++r) {
    const double c0 = process_cpu_seconds();
    const auto t0 = std::chrono::steady_clock::now();
    const cg::Scene scene = cg::load_scene(std::string(CROWDGAIL_SCENES_DIR) + "/crowdnav_circle_crossing.toml");
    auto results = cg::run_episodes(scene, 1000, 500, {}, 2);
    const std::string text = cg::summarize(results, true).to_text();
    cg::write_trajectory_csv(out, cg::merge_trajectories(std::move(results)), 2);
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (text.empty()) return {};
    best.wall_s = std::min(best.wall_s, s);
    best.cpu_s = std::min(best.cpu_s, process_cpu_seconds() - c0);
  }
  std::remove(out.c_str());
  return best;
}

/// Wall time and CPU time (s, every thread, user + system) of `reps` runs of the user's expert
/// job by the built program, each a process of its own (fork, exec, wait4), its output to
/// /dev/null. Empty when a run fails.
std::vector<JobTime> cli_process_seconds(int reps) {
  const std::string out = "/tmp/crowdgail_bench_sim_" + std::to_string(::getpid()) + "_process.csv";
  const std::string scene = std::string(CROWDGAIL_SCENES_DIR) + "/crowdnav_circle_crossing.toml";
  const char* argv[] = {CROWDGAIL_BIN, "expert", "--scene", scene.c_str(), "--episodes", "500", "--seed", "1000",
                        "--threads", "2", "--out", out.c_str(), nullptr};
  std::vector<JobTime> times;
  for (int r = 0; r < reps; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    const pid_t pid = ::fork();
    if (pid == 0) {
      if (std::freopen("/dev/null", "w", stdout) == nullptr) ::_exit(127);
      ::execv(CROWDGAIL_BIN, const_cast<char* const*>(argv));
      ::_exit(127);
    }
    int status = 0;
    rusage ru{};
    if (pid < 0 || ::wait4(pid, &status, 0, &ru) != pid || !WIFEXITED(status) || WEXITSTATUS(status) != 0) return {};
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const auto seconds = [](const timeval& tv) { return static_cast<double>(tv.tv_sec) + 1e-6 * tv.tv_usec; };
    times.push_back({wall, seconds(ru.ru_utime) + seconds(ru.ru_stime)});
  }
  std::remove(out.c_str());
  return times;
}

/// The machine's 1-minute load average (getloadavg), -1 when unreadable. A second thread
/// only speeds a batch up when a core is free for it: on 2 cores at load 2 or more, the two
/// threads share the cores with the other processes and wall time says little about the code.
double load_average() {
  double load = -1.0;
  return ::getloadavg(&load, 1) == 1 ? load : -1.0;
}

/// Wall time and process CPU time (s, every thread) of run_episodes over `count` episodes on
/// `threads` threads. Wall clock measures how the batch spreads over cores; CPU time whether
/// the threads add work (contention, serial parts) beside it.
JobTime batch_seconds(const cg::Scene& scene, int count, int threads) {
  const double c0 = process_cpu_seconds();
  const auto t0 = std::chrono::steady_clock::now();
  const auto results = cg::run_episodes(scene, 0, count, {}, threads);
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (results.size() != static_cast<std::size_t>(count)) return {};
  return {s, process_cpu_seconds() - c0};
}

}  // namespace

int main(int argc, char** argv) {
  bool quick = false;
  std::string only;
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--quick") == 0) {
      quick = true;
    } else if (std::strcmp(argv[i], "--case") == 0 && i + 1 < argc) {
      only = argv[++i];
    } else {
      std::fprintf(stderr,
                   "usage: sim [--quick] [--case orca_6|crowdnav_6|orca_50|orca_500|orca_5000|orca_5000_tiles|stadium_50000|"
                   "cli_expert_500|cli_process_500|threads_2]\n");
      return 2;
    }
  }
  auto wanted = [&](const std::string& name) { return only.empty() || only == name; };
  // 6 agents: CrowdNav's scene, many seeds; on Box2D (about 100 steps per episode) and as
  // shipped (CrowdNav's model: about 40 steps, the robot's episode).
  for (const char* name : {"orca_6", "crowdnav_6"}) {
    if (!wanted(name)) continue;
    cg::Scene scene = cg::load_scene(std::string(CROWDGAIL_SCENES_DIR) + "/crowdnav_circle_crossing.toml");
    if (std::strcmp(name, "orca_6") == 0) {
      scene.physics = cg::Physics::Box2D;
      scene.episode_end = cg::EpisodeEnd::AllAgents;
      scene.orca.float_arithmetic = false;
    }
    std::vector<std::vector<cg::AgentDef>> eps;
    for (int s = 0; s < (quick ? 20 : 400); ++s) eps.push_back(cg::resolve_agents(scene, s));
    for (bool audit : {true, false}) report(name, 6, audit, run(scene, eps, audit));
  }
  // 50, 500, 5000 agents: the grid crowd, 10 s (40 steps), same agent-steps budget each.
  for (int n : {50, 500, 5000}) {
    if (!wanted("orca_" + std::to_string(n))) continue;
    const cg::Scene scene = grid_scene("grid_crowd_" + std::to_string(n));
    const int reps = std::max(1, (quick ? 20000 : 400000) / (n * 40));
    std::vector<std::vector<cg::AgentDef>> eps;
    for (int s = 0; s < reps; ++s) eps.push_back(grid_crowd(n, 1000 + s));
    for (bool audit : {true, false}) report("orca_" + std::to_string(n), n, audit, run(scene, eps, audit));
  }
  // 5,000 agents as 100 separate copies of the 50-agent crowd: each agent does orca_50's
  // work, so against orca_50 only the cost of sharing one World with 4,950 others remains.
  if (wanted("orca_5000_tiles")) {
    const cg::Scene scene = grid_scene("grid_crowd_50_tiled_100");
    const int reps = std::max(1, (quick ? 20000 : 400000) / (5000 * 40));
    std::vector<std::vector<cg::AgentDef>> eps;
    for (int s = 0; s < reps; ++s) eps.push_back(tiled_grid_crowds(50, 100, 1000 + 100 * s));
    for (bool audit : {true, false}) report("orca_5000_tiles", 5000, audit, run(scene, eps, audit));
  }
  // 50,000 agents: the stadium exit's first 10 s (40 steps), one episode, audit on.
  if (wanted("stadium_50000")) {
    cg::Scene scene = cg::load_scene(std::string(CROWDGAIL_SCENES_DIR) + "/stadium_exit.toml");
    scene.time_limit = quick ? 2.5 : 10.0;
    const std::vector<std::vector<cg::AgentDef>> eps{cg::resolve_agents(scene, 0)};
    report("stadium_50000", static_cast<int>(eps[0].size()), true, run(scene, eps, true), true);
  }
  // Thread scaling of an episode batch (run_episodes, audit on): 1 and 2 threads
  // alternately, the best wall time of each; CrowdNav's scene on Box2D (orca_6's setting)
  // and as shipped (kinematic).
  if (wanted("threads_2")) {
    for (const char* name : {"orca_6", "crowdnav_6"}) {
      cg::Scene scene = cg::load_scene(std::string(CROWDGAIL_SCENES_DIR) + "/crowdnav_circle_crossing.toml");
      if (std::strcmp(name, "orca_6") == 0) {
        scene.physics = cg::Physics::Box2D;
        scene.episode_end = cg::EpisodeEnd::AllAgents;
        scene.orca.float_arithmetic = false;
      }
      // As shipped an episode costs a fifth of one on Box2D (0.07 against 0.37 s per 1,000), so
      // that batch is 5,000 episodes long: a time slice lost to another process or a thread's
      // wake-up then weighs on both cases alike.
      const bool box2d = std::strcmp(name, "orca_6") == 0;
      const int count = quick ? 40 : (box2d ? 1000 : 5000);
      const double load_before = load_average();
      double best1 = 1e300, best2 = 1e300, cpu1 = 1e300, cpu2 = 1e300;
      for (int r = 0; r < (quick ? 1 : 5); ++r) {
        const JobTime one = batch_seconds(scene, count, 1), two = batch_seconds(scene, count, 2);
        best1 = std::min(best1, one.wall_s);
        best2 = std::min(best2, two.wall_s);
        cpu1 = std::min(cpu1, one.cpu_s);
        cpu2 = std::min(cpu2, two.cpu_s);
      }
      const std::string c = std::string("threads_2_") + name;
      const double load_after = load_average();
      std::printf("{\"bench\":\"sim\",\"case\":\"%s\",\"metric\":\"wall_s_1_thread\",\"value\":%.6g,\"unit\":\"s\","
                  "\"episodes\":%d,\"clock\":\"wall\"}\n",
                  c.c_str(), best1, count);
      std::printf("{\"bench\":\"sim\",\"case\":\"%s\",\"metric\":\"wall_s_2_threads\",\"value\":%.6g,\"unit\":\"s\","
                  "\"episodes\":%d,\"clock\":\"wall\"}\n",
                  c.c_str(), best2, count);
      std::printf("{\"bench\":\"sim\",\"case\":\"%s\",\"metric\":\"speedup_2_vs_1\",\"value\":%.4g,\"unit\":\"x\","
                  "\"load_before\":%.2f,\"load_after\":%.2f}\n",
                  c.c_str(), best1 / best2, load_before, load_after);
      std::printf("{\"bench\":\"sim\",\"case\":\"%s\",\"metric\":\"cpu_s_1_thread\",\"value\":%.6g,\"unit\":\"s\","
                  "\"clock\":\"process_cpu\"}\n",
                  c.c_str(), cpu1);
      std::printf("{\"bench\":\"sim\",\"case\":\"%s\",\"metric\":\"cpu_s_2_threads\",\"value\":%.6g,\"unit\":\"s\","
                  "\"clock\":\"process_cpu\"}\n",
                  c.c_str(), cpu2);
      std::fflush(stdout);
    }
  }
  if (wanted("cli_expert_500")) {
    // Wall time counts other processes' time slices on a shared machine; the CPU time over
    // both threads is what the job costs, and 2.24 s / cpu_s is its speed-up on one core.
    const JobTime t = cli_expert_seconds(quick ? 1 : 5);
    std::printf("{\"bench\":\"sim\",\"case\":\"cli_expert_500\",\"metric\":\"wall_s\",\"value\":%.6g,\"unit\":\"s\","
                "\"threads\":2,\"clock\":\"wall\"}\n",
                t.wall_s);
    std::printf("{\"bench\":\"sim\",\"case\":\"cli_expert_500\",\"metric\":\"cpu_s\",\"value\":%.6g,\"unit\":\"s\","
                "\"threads\":2,\"clock\":\"process_cpu\"}\n",
                t.cpu_s);
    std::printf("{\"bench\":\"sim\",\"case\":\"cli_expert_500\",\"metric\":\"speedup_vs_crowdnav_wall\",\"value\":%.4g,"
                "\"unit\":\"x\",\"baseline_s\":2.24}\n",
                2.24 / t.wall_s);
    std::printf("{\"bench\":\"sim\",\"case\":\"cli_expert_500\",\"metric\":\"speedup_vs_crowdnav_one_core\",\"value\":%.4g,"
                "\"unit\":\"x\",\"baseline_s\":2.24}\n",
                2.24 / t.cpu_s);
  }
  if (wanted("cli_process_500")) {
    // As in cli_expert_500, the wall clock counts other processes' time slices on a shared
    // machine; the CPU time (the child's, over its threads) is what the job costs.
    const std::vector<JobTime> t = cli_process_seconds(quick ? 2 : 10);
    if (t.empty()) {
      std::fprintf(stderr, "sim: %s expert failed\n", CROWDGAIL_BIN);
      return 1;
    }
    const auto median = [](std::vector<double> v) {
      std::sort(v.begin(), v.end());
      return v[v.size() / 2];
    };
    std::vector<double> wall, cpu;
    for (const JobTime& j : t) {
      wall.push_back(j.wall_s);
      cpu.push_back(j.cpu_s);
    }
    const double wall_median = median(wall), cpu_median = median(cpu);
    for (const auto& [metric, clock, v] : {std::tuple{"wall_s_median", "wall", wall_median},
                                           std::tuple{"wall_s_best", "wall", *std::min_element(wall.begin(), wall.end())},
                                           std::tuple{"cpu_s_median", "process_cpu", cpu_median}})
      std::printf("{\"bench\":\"sim\",\"case\":\"cli_process_500\",\"metric\":\"%s\",\"value\":%.6g,\"unit\":\"s\","
                  "\"threads\":2,\"clock\":\"%s\",\"runs\":%zu}\n",
                  metric, v, clock, t.size());
    for (const auto& [metric, v] : {std::pair{"speedup_vs_crowdnav_wall", wall_median},
                                    std::pair{"speedup_vs_crowdnav_one_core", cpu_median}})
      std::printf("{\"bench\":\"sim\",\"case\":\"cli_process_500\",\"metric\":\"%s\",\"value\":%.4g,"
                  "\"unit\":\"x\",\"baseline_s\":2.24,\"of\":\"median\"}\n",
                  metric, 2.24 / v);
  }
  return 0;
}
