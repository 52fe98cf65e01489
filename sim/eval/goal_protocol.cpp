// The goal protocol: cases, rule rollouts, scores and calibrated parameters (goal_protocol.h).
#include "sim/eval/goal_protocol.h"

#include <algorithm>
#include <map>
#include <memory>
#include <sstream>
#include <stdexcept>

#include <nlohmann/json.hpp>
#include <toml++/toml.h>

#include "sim/episode.h"
#include "sim/eval/baselines.h"
#include "sim/experts/experts.h"
#include "sim/util/atomic_file.h"
#include "sim/util/parallel.h"
#include "sim/util/errors.h"
#include "sim/world.h"

namespace cg {
namespace {

constexpr double kDt = kEthUcyFrameStep * kEthUcySecondsPerFrame;  // s between annotations

/// The rows of `t` with steps in [from, to], rebased so that step `from` is 0.
AgentTrajectory cut(const AgentTrajectory& t, int agent, int from, int to) {
  AgentTrajectory out;
  out.episode = 0;
  out.agent = agent;
  out.radius = t.radius;
  for (const TrajectoryPoint& p : t.points)
    if (p.step >= from && p.step <= to) out.points.push_back({p.step - from, (p.step - from) * kDt, p.position, p.velocity});
  if (!out.points.empty()) out.goal = out.points.back().position;
  return out;
}

/// The rows of `t` with steps in [from, to], rebased so that step `from` is 0, as `agent` of episode `episode`.
AgentTrajectory cut(const AgentTrajectory& t, int agent, int from, int to, int episode) {
  AgentTrajectory out = cut(t, agent, from, to);
  out.episode = episode;
  return out;
}

/// Position of `t` at local step k, if it has a row there (rows are contiguous).
const TrajectoryPoint* row_at(const AgentTrajectory& t, int k) {
  if (t.points.empty()) return nullptr;
  const int i = k - t.points.front().step;
  if (i < 0 || i >= static_cast<int>(t.points.size())) return nullptr;
  return &t.points[static_cast<std::size_t>(i)];
}

/// Minimum surface distance (m) of `path` (local steps) to the case's others over steps >= 1.
double closest_approach(const GoalCase& c, const AgentTrajectory& path) {
  double best = std::numeric_limits<double>::infinity();
  for (const TrajectoryPoint& p : path.points) {
    if (p.step < 1) continue;
    for (std::size_t j = 1; j < c.local.trajectories.size(); ++j) {
      const AgentTrajectory& o = c.local.trajectories[j];
      if (const TrajectoryPoint* q = row_at(o, p.step))
        best = std::min(best, norm(p.position - q->position) - c.radius - o.radius);
    }
  }
  return best;
}

/// Step speeds (m/s) of a path's consecutive points.
std::vector<double> step_speeds(const AgentTrajectory& path) {
  std::vector<double> v;
  for (std::size_t k = 1; k < path.points.size(); ++k)
    v.push_back(norm(path.points[k].position - path.points[k - 1].position) / kDt);
  return v;
}

nlohmann::ordered_json ms_json(const MeanStd& m) {
  auto num = [](double v) { return std::isfinite(v) ? nlohmann::ordered_json(v) : nlohmann::ordered_json(nullptr); };
  return {{"mean", num(m.mean)}, {"std", num(m.std)}, {"n", m.n}};
}

}  // namespace

std::vector<GoalCase> goal_cases(const TrajectorySet& set, const GoalProtocolOptions& o) {
  if (o.obs_len < 2 || o.min_future < 1 || !(o.time_factor >= 1.0))
    throw std::invalid_argument("goal_cases: need obs_len >= 2, min_future >= 1 and time_factor >= 1");
  std::vector<GoalCase> cases;
  for (int ep : set.episodes()) {
    const auto trs = set.episode(ep);
    const int file_end = set.end_step(ep);
    for (const AgentTrajectory* tr : trs) {
      const int len = static_cast<int>(tr->points.size());
      if (len < o.obs_len + o.min_future) continue;
      for (int k = 1; k < len; ++k)
        if (tr->points[k].step != tr->points[k - 1].step + 1)
          throw std::invalid_argument("goal_cases: episode " + std::to_string(ep) + " agent " +
                                      std::to_string(tr->agent) + " skips steps");
      GoalCase c;
      c.episode = ep;
      c.agent = tr->agent;
      c.first_step = tr->points.front().step;
      c.start_step = c.first_step + o.obs_len - 1;
      // The time since the first observed point may reach time_factor x the track's duration.
      c.max_steps = static_cast<int>(std::ceil(o.time_factor * (len - 1) - 1e-9)) - (o.obs_len - 1);
      c.radius = tr->radius;
      c.truth = *tr;
      c.goal = tr->points.back().position;
      for (int k = 0; k < o.obs_len; ++k) c.observed.push_back(tr->points[k].position);
      c.v_pref = goal_v_pref(c, o.speed_scale, o.speed);
      const int last = c.start_step + c.max_steps;
      // The window's recording ends at its last step, or where the file's does if that is sooner:
      // a neighbour whose rows stop before then has left (recorded_lifetime).
      c.local.end_steps[0] = std::min(last, file_end) - c.start_step;
      c.local.trajectories.push_back(cut(*tr, 0, c.start_step, last));
      for (const AgentTrajectory* other : trs) {
        if (other == tr) continue;
        AgentTrajectory piece = cut(*other, static_cast<int>(c.local.trajectories.size()), c.start_step, last);
        if (!piece.points.empty()) c.local.trajectories.push_back(std::move(piece));
      }
      cases.push_back(std::move(c));
    }
  }
  return cases;
}

std::vector<GoalCase> load_goal_cases(const std::string& split_dir, const GoalProtocolOptions& options,
                                      double radius) {
  std::vector<EthUcyFile> files;
  for (const auto& f : eth_ucy_files(split_dir)) files.push_back(read_eth_ucy(f));
  ImportOptions io;
  io.radius = radius;
  return goal_cases(import_eth_ucy(files, io).set, options);
}

double recorded_v_pref(const AgentTrajectory& track, const GoalProtocolOptions& o) {
  const int n = std::min(o.obs_len, static_cast<int>(track.points.size()));
  if (n < 2) return o.speed.min;
  SganTrack observed{0.0, {}};
  for (int k = 0; k < n; ++k) observed.positions.push_back(track.points[static_cast<std::size_t>(k)].position);
  return std::clamp(o.speed_scale * observed_speed(observed, n), o.speed.min, o.speed.max);
}

PedestrianEpisodes pedestrian_episodes(const TrajectorySet& recording, int max_steps) {
  PedestrianEpisodes out;
  out.set.has_group = recording.has_group;
  std::map<int, std::vector<std::size_t>> by_episode;  // file episode -> its trajectories
  for (std::size_t i = 0; i < recording.trajectories.size(); ++i)
    by_episode[recording.trajectories[i].episode].push_back(i);
  std::map<int, int> file_end;  // file episode -> the step its recording ends at
  for (const auto& [ep, members] : by_episode) file_end[ep] = recording.end_step(ep);
  for (std::size_t i = 0; i < recording.trajectories.size(); ++i) {
    const AgentTrajectory& self = recording.trajectories[i];
    if (self.points.empty()) continue;
    const int k = static_cast<int>(out.origin.size());
    const int first = self.points.front().step, last = first + max_steps;
    out.set.end_steps[k] = std::min(last, file_end[self.episode]) - first;  // as goal_cases' windows
    AgentTrajectory own = cut(self, 0, first, self.points.back().step, k);
    own.goal = self.goal;
    own.group = self.group;
    out.set.trajectories.push_back(std::move(own));
    int agent = 1;
    for (std::size_t j : by_episode[self.episode]) {
      if (j == i) continue;
      AgentTrajectory piece = cut(recording.trajectories[j], agent, first, last, k);
      if (piece.points.empty()) continue;
      piece.group = recording.trajectories[j].group;
      out.set.trajectories.push_back(std::move(piece));
      ++agent;
    }
    out.origin.push_back(i);
  }
  return out;
}

double goal_v_pref(const GoalCase& c, double scale, const PredictionSpeed& speed) {
  const SganTrack observed{0.0, c.observed};
  return std::clamp(scale * observed_speed(observed, static_cast<int>(c.observed.size())), speed.min, speed.max);
}

Scene goal_scene(const OrcaParams& orca, const SocialForceParams& social_force) {
  Scene s;
  s.name = "eth_ucy_goal";
  s.time_step = kDt;
  s.substeps = 8;  // 0.05 s, as scenes/eth_ucy_open.toml
  s.comfort_distance = 0.2;
  s.orca = orca;
  s.orca.pref_speed_is_v_pref = true;  // people walk at their own speed, not CrowdNav's 1 m/s
  s.social_force = social_force;
  return s;
}

AgentTrajectory run_goal_rule(const Scene& base, const GoalCase& c, const std::string& rule) {
  Scene scene = base;
  scene.time_limit = c.max_steps * scene.time_step;
  const auto episode = c.local.episode(0);
  std::vector<AgentDef> defs = replay_agents(episode, c.local.end_step(0));
  AgentDef& self = defs[0];
  self.controller = "policy";
  self.v_pref = c.v_pref;
  self.on_goal = OnGoal::Remove;  // it leaves at its goal
  self.exit_step = -1;
  self.goal = c.goal;
  std::unique_ptr<Controller> method;
  if (rule == "straight_line") {
    method = std::make_unique<StraightLineController>();
  } else if (rule == "constant_velocity") {
    // The last observed displacement, never the future's.
    std::vector<Vec2> v(defs.size());
    v[0] = (c.observed.back() - c.observed[c.observed.size() - 2]) / kDt;
    self.v_pref = std::max(norm(v[0]), 1e-9);
    method = std::make_unique<ConstantVelocityController>(std::move(v));
  } else if (rule == "orca" || rule == "social_force") {
    method = make_expert_controller(rule, scene);
  } else {
    throw std::invalid_argument("no goal-protocol rule '" + rule +
                                "'; allowed: straight_line, constant_velocity, orca, social_force");
  }
  std::vector<AgentTrajectory> paths;
  for (const AgentTrajectory* t : episode) paths.push_back(*t);
  paths[0] = AgentTrajectory{};
  ReplayController replay(std::move(paths));
  std::vector<Controller*> controllers(defs.size(), &replay);
  controllers[0] = method.get();
  World world(scene, defs);
  EpisodeOptions eo;
  eo.audit = false;  // scored from positions (score_goal_case)
  const EpisodeResult r = run_world(world, controllers, 0, eo);
  return r.trajectories.at(0);
}

GoalMetrics score_goal_case(const GoalCase& c, const AgentTrajectory& sim) {
  if (sim.points.empty()) throw std::invalid_argument("score_goal_case: an empty rollout");
  GoalMetrics m;
  m.episode = c.episode;
  m.agent = c.agent;
  const AgentTrajectory& real = c.local.trajectories.at(0);
  const int T = c.future_steps();
  auto sim_at = [&](int k) {
    return sim.points[std::min<std::size_t>(static_cast<std::size_t>(k), sim.points.size() - 1)].position;
  };
  double sum = 0.0;
  for (int k = 1; k <= T; ++k) sum += norm(sim_at(k) - real.points[static_cast<std::size_t>(k)].position);
  m.ade = sum / T;
  m.fde = norm(sim_at(T) - real.points[static_cast<std::size_t>(T)].position);
  const TrajectoryPoint& end = sim.points.back();
  m.arrived = norm(end.position - c.goal) < c.radius;
  if (m.arrived) m.arrival_time_error = end.step * kDt - T * kDt;
  const std::vector<double> vs = step_speeds(sim), vr = step_speeds(real);
  const MeanStd s = mean_std(vs), r = mean_std(vr);
  m.speed_mean = s.n > 0 ? s.mean : 0.0;
  m.speed_std = s.n > 0 ? s.std : 0.0;
  m.real_speed_mean = r.mean;
  m.real_speed_std = r.std;
  m.path_length_ratio = path_length_ratio(sim, real);
  m.closest_approach = closest_approach(c, sim);
  m.real_closest_approach = closest_approach(c, real);
  m.contact = m.closest_approach < 0.0;
  m.real_contact = m.real_closest_approach < 0.0;
  return m;
}

AgentTrajectory goal_rollout_rows(const GoalCase& c, const AgentTrajectory& sim, double dt) {
  AgentTrajectory out;
  out.episode = c.episode;
  out.agent = c.agent;
  out.goal = c.goal;
  out.radius = c.radius;
  for (int k = 0; k + 1 < static_cast<int>(c.observed.size()); ++k) out.points.push_back(c.truth.points[k]);
  for (const TrajectoryPoint& p : sim.points) {
    const int step = c.start_step + p.step;
    out.points.push_back({step, step * dt, p.position, {}});
  }
  for (std::size_t k = c.observed.size() - 1; k < out.points.size(); ++k)
    out.points[k].velocity = (out.points[k].position - out.points[k - 1].position) / dt;
  return out;
}

std::vector<GoalMetrics> evaluate_goal_rule(const Scene& scene, std::span<const GoalCase> cases,
                                            const std::string& rule, int threads,
                                            std::vector<AgentTrajectory>* rollouts) {
  std::vector<GoalMetrics> items(cases.size());
  std::vector<AgentTrajectory> paths(cases.size());
  parallel_for(
      cases.size(), threads, [] { return 0; },
      [&](int&, std::size_t i) {
        paths[i] = run_goal_rule(scene, cases[i], rule);
        items[i] = score_goal_case(cases[i], paths[i]);
      });
  if (rollouts != nullptr) *rollouts = std::move(paths);
  return items;
}

double wasserstein1(std::vector<double> a, std::vector<double> b) {
  std::erase_if(a, [](double v) { return !std::isfinite(v); });
  std::erase_if(b, [](double v) { return !std::isfinite(v); });
  if (a.empty() || b.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(a.begin(), a.end());
  std::sort(b.begin(), b.end());
  // Integral over x of |F_a(x) - F_b(x)|, walking the merged breakpoints.
  std::vector<double> xs(a);
  xs.insert(xs.end(), b.begin(), b.end());
  std::sort(xs.begin(), xs.end());
  double w = 0.0;
  std::size_t ia = 0, ib = 0;
  for (std::size_t k = 0; k + 1 < xs.size(); ++k) {
    while (ia < a.size() && a[ia] <= xs[k]) ++ia;
    while (ib < b.size() && b[ib] <= xs[k]) ++ib;
    const double fa = static_cast<double>(ia) / a.size(), fb = static_cast<double>(ib) / b.size();
    w += std::abs(fa - fb) * (xs[k + 1] - xs[k]);
  }
  return w;
}

GoalSceneSummary summarize_goal(std::span<const GoalMetrics> items, const std::string& scene) {
  GoalSceneSummary s;
  s.scene = scene;
  s.pedestrians = static_cast<int>(items.size());
  auto column = [&](auto field) {
    std::vector<double> v;
    for (const GoalMetrics& m : items) v.push_back(field(m));
    return v;
  };
  s.ade = mean_std(column([](const GoalMetrics& m) { return m.ade; }));
  s.fde = mean_std(column([](const GoalMetrics& m) { return m.fde; }));
  s.arrival_time_error = mean_std(column([](const GoalMetrics& m) { return m.arrival_time_error; }));
  s.speed_mean = mean_std(column([](const GoalMetrics& m) { return m.speed_mean; }));
  s.real_speed_mean = mean_std(column([](const GoalMetrics& m) { return m.real_speed_mean; }));
  s.speed_std = mean_std(column([](const GoalMetrics& m) { return m.speed_std; }));
  s.real_speed_std = mean_std(column([](const GoalMetrics& m) { return m.real_speed_std; }));
  s.path_length_ratio = mean_std(column([](const GoalMetrics& m) { return m.path_length_ratio; }));
  const std::vector<double> ca = column([](const GoalMetrics& m) { return m.closest_approach; });
  const std::vector<double> rca = column([](const GoalMetrics& m) { return m.real_closest_approach; });
  s.closest_approach = mean_std(ca);
  s.real_closest_approach = mean_std(rca);
  s.closest_approach_w1 = wasserstein1(ca, rca);
  if (!items.empty()) {
    double arrived = 0, contact = 0, real_contact = 0;
    for (const GoalMetrics& m : items) {
      arrived += m.arrived;
      contact += m.contact;
      real_contact += m.real_contact;
    }
    s.arrival_rate = arrived / items.size();
    s.contact_rate = contact / items.size();
    s.real_contact_rate = real_contact / items.size();
  }
  return s;
}

nlohmann::ordered_json goal_summary_json(const GoalSceneSummary& s) {
  auto num = [](double v) { return std::isfinite(v) ? nlohmann::ordered_json(v) : nlohmann::ordered_json(nullptr); };
  return {{"scene", s.scene},
          {"pedestrians", s.pedestrians},
          {"ade", ms_json(s.ade)},
          {"fde", ms_json(s.fde)},
          {"arrival_rate", s.arrival_rate},
          {"arrival_time_error", ms_json(s.arrival_time_error)},
          {"speed_mean", ms_json(s.speed_mean)},
          {"real_speed_mean", ms_json(s.real_speed_mean)},
          {"speed_std", ms_json(s.speed_std)},
          {"real_speed_std", ms_json(s.real_speed_std)},
          {"path_length_ratio", ms_json(s.path_length_ratio)},
          {"closest_approach", ms_json(s.closest_approach)},
          {"real_closest_approach", ms_json(s.real_closest_approach)},
          {"closest_approach_w1", num(s.closest_approach_w1)},
          {"contact_rate", s.contact_rate},
          {"real_contact_rate", s.real_contact_rate}};
}

// ------------------------------------------------------------ calibrated parameters

namespace {

SourcePos where(const std::string& path, const toml::node& n) {
  return {path, static_cast<int>(n.source().begin.line), static_cast<int>(n.source().begin.column)};
}

/// A number in (lo, hi] (or [lo, hi] when `closed`), at `key` of `t` if present.
void read_number(const toml::table& t, const char* key, double lo, double hi, const std::string& path, double& out) {
  const toml::node* n = t.get(key);
  if (n == nullptr) return;
  const auto v = n->value<double>();
  if (!v || !std::isfinite(*v) || *v < lo || *v > hi) {
    std::ostringstream m;
    m << key << " must be a number in [" << lo << ", " << hi << "]";
    throw InputError(where(path, *n), m.str());
  }
  out = *v;
}

void check_keys(const toml::table& t, std::initializer_list<std::string_view> allowed, const std::string& context,
                const std::string& path) {
  for (auto&& [k, v] : t) {
    if (std::find(allowed.begin(), allowed.end(), k.str()) != allowed.end()) continue;
    std::string list;
    for (auto a : allowed) list += (list.empty() ? "" : ", ") + std::string(a);
    throw InputError(where(path, v), "unknown key '" + std::string(k.str()) + "' in " + context + "; allowed: " + list);
  }
}

}  // namespace

RuleParams parse_rule_params(const std::string& text, const std::string& path) {
  toml::table root;
  try {
    root = toml::parse(text, path);
  } catch (const toml::parse_error& e) {
    throw InputError({path, static_cast<int>(e.source().begin.line), static_cast<int>(e.source().begin.column)},
                     "invalid TOML: " + std::string(e.description()));
  }
  check_keys(root, {"baseline", "speed_scale", "orca", "social_force"}, "the parameter file", path);
  RuleParams p;
  const toml::node* b = root.get("baseline");
  if (b == nullptr) throw InputError({path}, "missing key 'baseline' (\"orca\" or \"social_force\")");
  const auto name = b->value<std::string>();
  if (!name || (*name != "orca" && *name != "social_force"))
    throw InputError(where(path, *b), "baseline must be \"orca\" or \"social_force\"");
  p.baseline = *name;
  read_number(root, "speed_scale", 0.2, 3.0, path, p.speed_scale);
  if (const toml::node* n = root.get("orca")) {
    if (!n->is_table()) throw InputError(where(path, *n), "[orca] must be a table");
    const toml::table& t = *n->as_table();
    check_keys(t, {"time_horizon", "neighbor_dist", "radius_margin"}, "[orca]", path);
    read_number(t, "time_horizon", 0.05, 60.0, path, p.orca.time_horizon);
    read_number(t, "neighbor_dist", 0.1, 100.0, path, p.orca.neighbor_dist);
    read_number(t, "radius_margin", 0.0, 2.0, path, p.orca.radius_margin);
  }
  if (const toml::node* n = root.get("social_force")) {
    if (!n->is_table()) throw InputError(where(path, *n), "[social_force] must be a table");
    const toml::table& t = *n->as_table();
    check_keys(t, {"agent_strength", "agent_range", "relaxation_time", "fov_degrees"}, "[social_force]", path);
    read_number(t, "agent_strength", 0.0, 100.0, path, p.social_force.agent_strength);
    read_number(t, "agent_range", 0.01, 10.0, path, p.social_force.agent_range);
    read_number(t, "relaxation_time", 0.05, 10.0, path, p.social_force.relaxation_time);
    read_number(t, "fov_degrees", 1.0, 360.0, path, p.social_force.fov_degrees);
  }
  return p;
}

RuleParams read_rule_params(const std::string& path) { return parse_rule_params(read_file(path), path); }

std::string format_rule_params(const RuleParams& p, const std::string& comment) {
  std::ostringstream o;
  o.precision(17);
  std::istringstream lines(comment);
  for (std::string line; std::getline(lines, line);) o << "# " << line << "\n";
  o << "baseline = \"" << p.baseline << "\"\n";
  o << "speed_scale = " << p.speed_scale << "\n";
  if (p.baseline == "orca") {
    o << "\n[orca]\n";
    o << "time_horizon = " << p.orca.time_horizon << "\n";
    o << "neighbor_dist = " << p.orca.neighbor_dist << "\n";
    o << "radius_margin = " << p.orca.radius_margin << "\n";
  } else {
    o << "\n[social_force]\n";
    o << "agent_strength = " << p.social_force.agent_strength << "\n";
    o << "agent_range = " << p.social_force.agent_range << "\n";
    o << "relaxation_time = " << p.social_force.relaxation_time << "\n";
    o << "fov_degrees = " << p.social_force.fov_degrees << "\n";
  }
  return o.str();
}

// ------------------------------------------------------------------ calibration

namespace {

/// Every k-th case so that at most `cap` remain (0: all).
std::vector<GoalCase> subsample(std::span<const GoalCase> cases, int cap) {
  std::vector<GoalCase> out;
  if (cap <= 0 || static_cast<int>(cases.size()) <= cap) return {cases.begin(), cases.end()};
  for (int k = 0; k < cap; ++k) out.push_back(cases[static_cast<std::size_t>(k) * cases.size() / cap]);
  return out;
}

/// One calibrated parameter: where it lives in RuleParams and the grid it is searched on.
struct Knob {
  const char* name;
  double* (*field)(RuleParams&);
  std::vector<double> grid;
};

std::vector<Knob> knobs_of(const std::string& rule) {
  auto scale = [](RuleParams& p) { return &p.speed_scale; };
  if (rule == "orca")
    return {{"time_horizon", [](RuleParams& p) { return &p.orca.time_horizon; }, {0.5, 1.0, 2.0, 3.0, 5.0, 8.0}},
            {"neighbor_dist", [](RuleParams& p) { return &p.orca.neighbor_dist; }, {1.0, 2.0, 3.0, 5.0, 10.0}},
            {"radius_margin", [](RuleParams& p) { return &p.orca.radius_margin; }, {0.0, 0.01, 0.05, 0.1, 0.2}},
            {"speed_scale", scale, {0.8, 0.9, 1.0, 1.1, 1.2}}};
  if (rule == "social_force")
    return {{"agent_strength", [](RuleParams& p) { return &p.social_force.agent_strength; }, {0.5, 1.0, 2.1, 4.0, 8.0}},
            {"agent_range", [](RuleParams& p) { return &p.social_force.agent_range; }, {0.1, 0.2, 0.3, 0.5, 0.8}},
            {"relaxation_time", [](RuleParams& p) { return &p.social_force.relaxation_time; },
             {0.2, 0.3, 0.5, 0.8, 1.2}},
            {"fov_degrees", [](RuleParams& p) { return &p.social_force.fov_degrees; }, {100.0, 150.0, 200.0, 270.0, 360.0}},
            {"speed_scale", scale, {0.8, 0.9, 1.0, 1.1, 1.2}}};
  throw std::invalid_argument("calibrate: no rule '" + rule + "'; allowed: orca, social_force");
}

/// Mean ADE (m) of `rule` with `p` on `cases`.
double mean_ade(const std::string& rule, const RuleParams& p, std::vector<GoalCase> cases, const PredictionSpeed& speed,
                int threads) {
  for (GoalCase& c : cases) c.v_pref = goal_v_pref(c, p.speed_scale, speed);
  const Scene scene = goal_scene(p.orca, p.social_force);
  const std::vector<GoalMetrics> items = evaluate_goal_rule(scene, cases, rule, threads);
  double sum = 0.0;
  for (const GoalMetrics& m : items) sum += m.ade;
  return items.empty() ? std::numeric_limits<double>::quiet_NaN() : sum / items.size();
}

}  // namespace

CalibrationResult calibrate_rule(const std::string& rule, std::span<const GoalCase> train_all,
                                 std::span<const GoalCase> val_all, const CalibrationOptions& o) {
  const std::vector<Knob> knobs = knobs_of(rule);
  const std::vector<GoalCase> train = subsample(train_all, o.max_train_cases);
  const std::vector<GoalCase> val = subsample(val_all, o.max_val_cases);
  if (train.empty() || val.empty()) throw std::invalid_argument("calibrate: needs train and val cases");
  CalibrationResult r;
  r.train_cases = static_cast<int>(train.size());
  r.val_cases = static_cast<int>(val.size());
  RuleParams current;
  current.baseline = rule;
  double best = mean_ade(rule, current, train, o.speed, o.threads);
  ++r.evaluations;
  r.candidates.push_back({current, best, 0.0});
  for (int sweep = 0; sweep < o.sweeps; ++sweep) {
    bool improved = false;
    for (const Knob& k : knobs)
      for (double v : k.grid) {
        RuleParams trial = current;
        if (*k.field(trial) == v) continue;
        *k.field(trial) = v;
        const double ade = mean_ade(rule, trial, train, o.speed, o.threads);
        ++r.evaluations;
        if (ade < best - 1e-12) {
          best = ade;
          current = trial;
          improved = true;
          r.candidates.push_back({current, ade, 0.0});
        }
      }
    if (!improved) break;
  }
  // Pick on val: the train path's points, defaults included.
  for (std::size_t i = 0; i < r.candidates.size(); ++i) {
    r.candidates[i].val_ade = mean_ade(rule, r.candidates[i].params, val, o.speed, o.threads);
    ++r.evaluations;
    if (r.candidates[i].val_ade < r.candidates[static_cast<std::size_t>(r.chosen)].val_ade) r.chosen = static_cast<int>(i);
  }
  r.best = r.candidates[static_cast<std::size_t>(r.chosen)].params;
  return r;
}

}  // namespace cg
