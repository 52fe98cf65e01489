// The learner above the nn core: observation stages, the Sequential DemoBuffer, the
// training configuration, policy checkpoints, rollouts and training determinism.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>

#include "learning/config.h"
#include "learning/demo_buffer.h"
#include "learning/evaluate.h"
#include "learning/gail/dagger.h"
#include "learning/gail/discriminator.h"
#include "learning/nn/checkpoint.h"
#include "learning/observation.h"
#include "learning/policy.h"
#include "learning/policy_controller.h"
#include "learning/rollout.h"
#include "learning/trainer.h"
#include "sim/audit.h"
#include "sim/episode.h"
#include "sim/experts/experts.h"
#include "sim/scene.h"
#include "sim/trajectory.h"
#include "sim/util/atomic_file.h"
#include "sim/util/errors.h"
#include "temp_dir.h"

namespace fs = std::filesystem;
using cg::test::fresh_dir;
using namespace cg;
using namespace cg::learn;

namespace {

std::string scene_path() { return std::string(CROWDGAIL_SCENES_DIR) + "/circle_crossing.toml"; }

/// Expert demonstrations of `episodes` circle-crossing episodes from seed `seed`.
std::string make_demos(const fs::path& dir, int episodes, int seed) {
  const Scene scene = load_scene(scene_path());
  EpisodeOptions o;
  o.audit = false;
  const auto results = run_episodes(scene, static_cast<std::uint64_t>(seed), episodes, o, 1);
  const std::string path = (dir / ("demos_" + std::to_string(seed) + ".csv")).string();
  write_trajectory_csv(path, merge_trajectories(results));
  return path;
}

TrainConfig tiny_config(Algo algo) {
  TrainConfig c = default_config(algo);
  without_teacher(c);  // CrowdGAIL by GAIL: these tests exercise its steps (DAgger's set its keys)
  c.total_steps = 600;
  c.steps_per_iter = 300;
  c.bc_epochs = 2;
  c.epochs = 2;
  c.minibatch = 64;
  c.policy_hidden = {16, 16};
  c.lstm_hidden = 8;
  c.disc_hidden = {16, 16};
  return c;
}

/// A quiet request to train tiny_config(algo) on `demos` into `out_dir`.
TrainRequest tiny_request(const std::string& demos, const fs::path& out_dir, Algo algo, int threads = 1) {
  TrainRequest r;
  r.scene_path = scene_path();
  r.demos_path = demos;
  r.out_dir = out_dir.string();
  r.config = tiny_config(algo);
  r.threads = threads;
  r.progress = false;
  return r;
}

/// Trains `r` and loads the policy it wrote.
NavPolicy train_and_load(const TrainRequest& r) {
  train(r);
  return NavPolicy::load(r.out_dir + "/model.ckpt");
}

/// Agent 0 of `scene_file` learned with an all-zero policy (mean action 0: it stands at its
/// start), the others replayed from the scene's ORCA episode, under `ro` with the mean action.
/// With `forward` > 0 the policy's output bias (the action_dim numbers before the log-std in
/// its parameter layout) is (forward, 0): it walks toward its goal at forward * v_pref.
TaskResult standing_agent_rollout(const std::string& scene_file, Algo algo, RolloutOptions ro, float forward = 0) {
  const Scene scene = load_scene(scene_file);
  EpisodeOptions eo;
  eo.audit = false;
  TrajectorySet demos = merge_trajectories(run_episodes(scene, 0, 1, eo, 1));
  NavPolicy policy(tiny_config(algo));
  policy.net().params().setZero();
  policy.net().params()(policy.net().log_std().data() - policy.net().params().data() - 2) = forward;
  RolloutTask task;
  task.episode = demos.trajectories.front().episode;
  task.learned = {0};
  ro.mode = RolloutOptions::Mode::Mean;
  nn::Rng rng(1);
  return run_task(scene, demos, task, policy, ro, rng);
}

/// dir/pass.toml: agent 0 at the origin (bound for (0, -8), 1.5 m/s) and agent 1 walking
/// across from (-3, offset) to (3, offset) at 1 m/s, both of radius 0.3 m, 6 s of 0.25 s steps.
std::string crossing_scene(const fs::path& dir, double offset) {
  const std::string scene_file = (dir / "pass.toml").string();
  std::ofstream(scene_file) << "name = \"pass\"\ntime_step = 0.25\ntime_limit = 6.0\nsubsteps = 4\n"
                               "[[agents]]\nstart = [0.0, 0.0]\ngoal = [0.0, -8.0]\nradius = 0.3\nv_pref = 1.5\n"
                               "controller = \"orca\"\n"
                               "[[agents]]\nstart = [-3.0, "
                            << offset << "]\ngoal = [3.0, " << offset
                            << "]\nradius = 0.3\nv_pref = 1.0\ncontroller = \"orca\"\n";
  return scene_file;
}

/// Stage 3 through an LSTM, window 3, 2 neighbours, with every option of ours on.
ObsSpec every_option_spec() {
  ObsSpec spec;
  spec.stage = 3;
  spec.recurrent = true;
  spec.window = 3;
  spec.neighbours = 2;
  spec.goal_relative = true;
  spec.goal_frame = true;
  spec.neighbour_velocity = true;
  return spec;
}

/// A key config.toml leaves out at its default: absent from crowdgail's resolved TOML, read
/// from `[section]\nkey = text`, then written back as `key = text`; returns the configuration.
TrainConfig check_optional_key(const std::string& section, const std::string& key, const std::string& text) {
  TrainConfig c = default_config(Algo::CrowdGail);
  without_teacher(c);  // the DAgger default sets several of these keys
  CHECK(to_toml(c).find(key) == std::string::npos);
  apply_config_text("[" + section + "]\n" + key + " = " + text + "\n", "cfg.toml", c);
  CHECK(to_toml(c).find(key + " = " + text) != std::string::npos);
  return c;
}

}  // namespace

TEST_CASE("stage layouts: sizes and the paper's zero padding") {
  ObsSpec s1;
  CHECK(s1.dim() == 5);
  ObsSpec s2;
  s2.stage = 2;
  CHECK(s2.dim() == 25);  // flattened window, no duplicated state
  s2.recurrent = true;
  CHECK(s2.state_dim() == 5);
  CHECK(s2.dim() == 30);
  ObsSpec s3;
  s3.stage = 3;
  s3.recurrent = true;
  CHECK(s3.dim() == 5 + 8 + 25);

  // Two points of history: the window's first three slots stay zero.
  std::vector<HistoryPoint> h{{0.0, {1, 2}}, {0.25, {1.5, 2}}};
  std::vector<Vec2> others{{5, 5}, {1.5, 3}};
  std::vector<float> o(static_cast<size_t>(s3.dim()));
  build_observation(s3, h, {4, 2}, others, o);
  // state: the current tuple <t, x, y, xg, yg>, then the nearest neighbour first
  CHECK(o[0] == doctest::Approx(0.25));
  CHECK(o[1] == doctest::Approx(1.5));
  CHECK(o[3] == doctest::Approx(4));
  CHECK(o[5] == doctest::Approx(1.5));
  CHECK(o[6] == doctest::Approx(3));
  CHECK(o[7] == doctest::Approx(5));
  const int w = s3.state_dim();
  for (int k = 0; k < 15; ++k) CHECK(o[static_cast<size_t>(w + k)] == 0.0f);
  CHECK(o[static_cast<size_t>(w + 15 + 1)] == doctest::Approx(1.0));  // slot 3 = point 0: x
  CHECK(o[static_cast<size_t>(w + 20 + 1)] == doctest::Approx(1.5));  // slot 4 = point 1: x

  // Goal-relative: positions relative to now, goal as a vector, neighbours relative.
  s3.goal_relative = true;
  build_observation(s3, h, {4, 2}, others, o);
  CHECK(o[1] == 0.0f);
  CHECK(o[3] == doctest::Approx(2.5));
  CHECK(o[5] == doctest::Approx(0.0));
  CHECK(o[6] == doctest::Approx(1.0));
  CHECK(o[static_cast<size_t>(w + 15 + 1)] == doctest::Approx(-0.5));
}

TEST_CASE("goal frame: the same observation in every direction of travel, actions turned back") {
  ObsSpec spec = every_option_spec();
  // A scene, and the same scene turned by 0.7 rad about (0.3, -0.2) and shifted.
  const double th = 0.7;
  const Vec2 c{0.3, -0.2}, shift{5, -3};
  auto turn = [&](Vec2 p) {
    const Vec2 d = p - c;
    return Vec2{c.x + std::cos(th) * d.x - std::sin(th) * d.y, c.y + std::sin(th) * d.x + std::cos(th) * d.y} + shift;
  };
  auto turn_v = [&](Vec2 v) {
    return Vec2{std::cos(th) * v.x - std::sin(th) * v.y, std::sin(th) * v.x + std::cos(th) * v.y};
  };
  std::vector<HistoryPoint> h{{0.0, {1, 2}}, {0.25, {1.4, 2.1}}, {0.5, {1.7, 2.3}}};
  const Vec2 goal{4, 1};
  std::vector<Vec2> others{{3, 3}, {1.5, 1}}, vel{{0.5, -0.2}, {0, 1}};
  std::vector<HistoryPoint> ht;
  for (const auto& p : h) ht.push_back({p.t, turn(p.position)});
  std::vector<Vec2> ot{turn(others[0]), turn(others[1])}, vt{turn_v(vel[0]), turn_v(vel[1])};
  std::vector<float> a(static_cast<size_t>(spec.dim())), b(a.size());
  build_observation(spec, h, goal, others, a, vel);
  build_observation(spec, ht, turn(goal), ot, b, vt);
  for (size_t r = 0; r < a.size(); ++r) CHECK(a[r] == doctest::Approx(b[r]).epsilon(1e-5));
  // The current tuple is <t, 0, 0, |g - x|, 0>: the goal lies on the frame's x-axis.
  CHECK(a[3] == doctest::Approx(norm(goal - h.back().position)));
  CHECK(a[4] == doctest::Approx(0.0).epsilon(1e-6));
  // Neighbours carry 4 numbers: the nearest, (1.5, 1), with its velocity (0, 1).
  CHECK(spec.state_dim() == 5 + 4 * 2);
  const Vec2 axis = frame_axis(spec, h.back().position, goal);
  const Vec2 rel = to_frame(others[1] - h.back().position, axis), v = to_frame(vel[1], axis);
  CHECK(a[5] == doctest::Approx(rel.x));
  CHECK(a[6] == doctest::Approx(rel.y));
  CHECK(a[7] == doctest::Approx(v.x));
  CHECK(a[8] == doctest::Approx(v.y));
  // An action straight ahead in the frame points at the goal in the world.
  const Vec2 world = from_frame({1, 0}, axis);
  const Vec2 want = (goal - h.back().position) / norm(goal - h.back().position);
  CHECK(world.x == doctest::Approx(want.x));
  CHECK(world.y == doctest::Approx(want.y));
  CHECK(norm(to_frame(from_frame({0.3, -0.8}, axis), axis) - Vec2{0.3, -0.8}) < 1e-12);
  // Off: the identity frame.
  spec.goal_frame = false;
  CHECK(frame_axis(spec, {1, 1}, {3, 5}).x == 1.0);
}

TEST_CASE("mirror_observation is the observation of the mirrored world") {
  ObsSpec spec = every_option_spec();
  // Mirror the world about the line through the agent and its goal (here the x-axis):
  // the goal frame is unchanged, so the observation's y components change sign.
  std::vector<HistoryPoint> h{{0.0, {-1, 0.3}}, {0.25, {-0.6, 0.2}}, {0.5, {0, 0}}};
  std::vector<Vec2> others{{1, 0.5}, {2, -1}}, vel{{-1, 0.2}, {0.3, 0.4}};
  std::vector<HistoryPoint> hm;
  for (const auto& p : h) hm.push_back({p.t, {p.position.x, -p.position.y}});
  std::vector<Vec2> om{{1, -0.5}, {2, 1}}, vm{{-1, -0.2}, {0.3, -0.4}};
  std::vector<float> a(static_cast<size_t>(spec.dim())), b(a.size());
  build_observation(spec, h, {3, 0}, others, a, vel);
  build_observation(spec, hm, {3, 0}, om, b, vm);
  mirror_observation(spec, a);
  for (size_t r = 0; r < a.size(); ++r) CHECK(a[r] == doctest::Approx(b[r]));
  // Stage 2 (a flattened window) and stage 1 too. The spec keeps neighbour_velocity on, so
  // the velocities go in as well (build_observation's precondition: one per other agent).
  for (int stage : {1, 2}) {
    ObsSpec s = spec;
    s.stage = stage;
    s.recurrent = false;
    std::vector<float> x(static_cast<size_t>(s.dim())), y(x.size());
    build_observation(s, h, {3, 0}, others, x, vel);
    build_observation(s, hm, {3, 0}, om, y, vm);
    mirror_observation(s, x);
    for (size_t r = 0; r < x.size(); ++r) CHECK(x[r] == doctest::Approx(y[r]));
  }
}

TEST_CASE("the DemoBuffer holds exactly the rollout's windows and the expert's actions") {
  const TrajectorySet demos = read_trajectory_csv(std::string(CROWDGAIL_TESTS_DIR) + "/data/learn/tiny_demos.csv");
  ObsSpec spec;
  spec.stage = 3;
  spec.recurrent = true;
  spec.window = 2;
  spec.neighbours = 1;
  const SequentialDemoBuffer buf(demos, spec, [](int, int agent) { return DemoAgentInfo{agent == 0 ? 1.0 : 0.8}; });
  REQUIRE(buf.size() == 4);  // 2 agents x (3 points - 1)
  // Agent 0, step 0: action (0.25 m / 0.25 s) / 1.0 = (1, 0); agent 1: (0.2 / 0.25) / 0.8 = (0, 1).
  CHECK(buf.actions()(0, 0) == doctest::Approx(1.0));
  CHECK(buf.actions()(1, 0) == doctest::Approx(0.0));
  CHECK(buf.actions()(1, 2) == doctest::Approx(1.0));
  // Its observation equals build_observation on the same history.
  std::vector<HistoryPoint> h{{0.0, {-2, 0}}, {0.25, {-1.75, 0}}};
  std::vector<Vec2> others{{0, -1.8}};
  std::vector<float> o(static_cast<size_t>(spec.dim()));
  build_observation(spec, h, {2, 0}, others, o);
  for (int r = 0; r < spec.dim(); ++r) CHECK(buf.observations()(r, 1) == doctest::Approx(o[static_cast<size_t>(r)]));
  // In the goal frame agent 1's action toward its goal (0, 1) reads (1, 0): straight ahead.
  spec.goal_relative = true;
  spec.goal_frame = true;
  const SequentialDemoBuffer turned(demos, spec, [](int, int agent) { return DemoAgentInfo{agent == 0 ? 1.0 : 0.8}; });
  CHECK(turned.actions()(0, 2) == doctest::Approx(1.0));
  CHECK(turned.actions()(1, 2) == doctest::Approx(0.0));
  CHECK(turned.actions()(0, 0) == doctest::Approx(1.0));

  // add_mirrored appends each sample's left-right mirror after the originals.
  SequentialDemoBuffer both(demos, spec, [](int, int agent) { return DemoAgentInfo{agent == 0 ? 1.0 : 0.8}; });
  both.add_mirrored();
  REQUIRE(both.size() == 2 * turned.size());
  CHECK(both.goal_endings() == 2 * turned.goal_endings());
  for (int k = 0; k < turned.size(); ++k) {
    std::vector<float> m(turned.observations().col(k).data(), turned.observations().col(k).data() + spec.dim());
    mirror_observation(spec, m);
    for (int r = 0; r < spec.dim(); ++r) CHECK(both.observations()(r, turned.size() + k) == m[static_cast<size_t>(r)]);
    CHECK(both.actions()(0, turned.size() + k) == turned.actions()(0, k));
    CHECK(both.actions()(1, turned.size() + k) == -turned.actions()(1, k));
    CHECK(both.reaches_goal()[static_cast<size_t>(turned.size() + k)] == turned.reaches_goal()[static_cast<size_t>(k)]);
  }
}

TEST_CASE("training configuration: TOML round trip and precise errors") {
  TrainConfig c = default_config(Algo::GailPpo);
  apply_config_text("[ppo]\nclip = 0.1\nepochs = 3\n[network]\npolicy_hidden = [32, 16]\n", "cfg.toml", c);
  CHECK(c.clip == doctest::Approx(0.1));
  CHECK(c.epochs == 3);
  CHECK(c.policy_hidden == std::vector<int>{32, 16});
  TrainConfig back = default_config(Algo::MemoryGail);
  apply_config_text(to_toml(c), "resolved.toml", back);
  CHECK(to_toml(back) == to_toml(c));
  auto error_of = [](const std::string& text) {
    TrainConfig t;
    try {
      apply_config_text(text, "cfg.toml", t);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  CHECK(error_of("[ppo]\nclpi = 0.2\n").find("cfg.toml:2:1: unknown key 'clpi' in [ppo]; did you mean 'clip'?") == 0);
  CHECK(error_of("[ppoo]\n").find("cfg.toml:1:2: unknown section [ppoo]; did you mean [ppo]?") == 0);
  CHECK(error_of("[ppo]\nepochs = -1\n").find("cfg.toml:2:10: epochs = -1 is out of range") == 0);
  CHECK(error_of("[disc]\nreward = \"log\"\n").find("unknown reward 'log'") != std::string::npos);
  CHECK(error_of("[ppo\n").find("cfg.toml:1:") == 0);
  CHECK(error_of("[obs]\ngoal_relative = false\n")
            .find("cfg.toml:2:17: [obs] goal_frame = true needs goal_relative = true") == 0);
  CHECK(error_of("[obs]\ngoal_relative = false\ngoal_frame = false\n")
            .find("cfg.toml:3:14: [demos] mirror = true needs [obs] goal_frame = true") == 0);
  CHECK(error_of("[obs]\ngoal_relative = false\ngoal_frame = false\n[demos]\nmirror = false\n") == "no error");
  CHECK(error_of("[episode]\nscene_episodes = 2\n")
            .find("cfg.toml:2:18: [episode] scene_episodes needs a joint algorithm") == 0);
  CHECK(error_of("[train]\nalgo = \"crowdgail\"\n[episode]\nscene_episodes = 2\n") == "no error");
  TrainConfig joint_only = default_config(Algo::GailPpo);
  joint_only.scene_episodes = 1;
  CHECK_THROWS_WITH_AS(validate(joint_only, {"--config"}), doctest::Contains("--config: [episode] scene_episodes"),
                       InputError);
  // gamma = 1 makes DAC's absorbing value r / (1 - gamma) infinite: refused at its key.
  CHECK(error_of("[ppo]\ngamma = 1\n").find("cfg.toml:2:9: gamma = 1.0 is out of range; allowed: 0.0 to below 1.0") ==
        0);
  CHECK(error_of("[ppo]\ngamma = 0.999\n") == "no error");
  CHECK(error_of("[ppo]\ncritic = \"shared\"\n")
            .find("cfg.toml:2:10: unknown critic 'shared'; allowed: own_lstm, detached") == 0);
}

TEST_CASE("policy checkpoints: bit-exact round trip, clear errors on bad files") {
  const fs::path dir = fresh_dir("ckpt");
  NavPolicy p(tiny_config(Algo::CrowdGail));
  const std::string path = (dir / "model.ckpt").string();
  p.save(path);
  const NavPolicy q = NavPolicy::load(path);
  CHECK(q.algo() == Algo::CrowdGail);
  CHECK(q.spec().describe() == p.spec().describe());
  CHECK((q.net().params().array() == p.net().params().array()).all());
  // Truncated.
  {
    std::string bytes;
    {
      std::ifstream in(path, std::ios::binary);
      bytes.assign(std::istreambuf_iterator<char>(in), {});
    }
    std::ofstream(dir / "cut.ckpt", std::ios::binary)
        .write(bytes.data(), static_cast<std::streamsize>(bytes.size() / 2));
    CHECK_THROWS_AS(NavPolicy::load((dir / "cut.ckpt").string()), InputError);
    std::ofstream(dir / "junk.ckpt", std::ios::binary) << "not a checkpoint at all";
    CHECK_THROWS_AS(NavPolicy::load((dir / "junk.ckpt").string()), InputError);
    CHECK_THROWS_AS(NavPolicy::load((dir / "missing.ckpt").string()), InputError);
  }
  // A version-1 checkpoint (no 'version' header: its critic shared the actor's LSTM) is
  // refused by name, not read as garbage.
  {
    nn::Checkpoint old = nn::load_checkpoint(path);
    std::erase_if(old.header, [](const auto& kv) { return kv.first == "version"; });
    const std::string old_path = (dir / "v1.ckpt").string();
    nn::save_checkpoint(old_path, old);
    std::string message;
    try {
      NavPolicy::load(old_path);
    } catch (const InputError& e) {
      message = e.what();
    }
    CHECK(message.find(old_path) == 0);
    CHECK(message.find("policy checkpoint version 1") != std::string::npos);
  }
  fs::remove_all(dir);
}

TEST_CASE("rollouts and training are identical whatever the thread count") {
  const fs::path dir = fresh_dir("determinism");
  const std::string demos = make_demos(dir, 2, 0);
  auto run = [&](int threads, const std::string& name) {
    const TrainRequest r = tiny_request(demos, dir / name, Algo::MemoryGail, threads);
    const TrainSummary s = train(r);
    CHECK(s.env_steps >= 600);
    return NavPolicy::load(r.out_dir + "/model.ckpt");
  };
  const NavPolicy a = run(1, "t1");
  const NavPolicy b = run(2, "t2");
  CHECK((a.net().params().array() == b.net().params().array()).all());
  for (const char* f : {"config.toml", "model.ckpt", "state.ckpt", "train_log.csv"}) CHECK(fs::exists(dir / "t1" / f));

  // Evaluation with 1 and 2 threads gives the same rollouts.
  const Scene scene = load_scene(scene_path());
  const TrajectorySet test = read_trajectory_csv(demos);
  PolicyEvalOptions o;
  o.rollouts = 3;
  o.seed = 5;
  o.threads = 1;
  const auto e1 = evaluate_policy(scene, test, demos, a, o);
  o.threads = 2;
  const auto e2 = evaluate_policy(scene, test, demos, a, o);
  CHECK(format_trajectory_csv(e1.report.rollouts) == format_trajectory_csv(e2.report.rollouts));
  CHECK(e1.report.items.size() == 10);
  fs::remove_all(dir);
}

TEST_CASE("mirror loss, BC term and neighbour velocities: effective and thread-independent") {
  const fs::path dir = fresh_dir("options");
  const std::string demos = make_demos(dir, 2, 0);
  auto run = [&](Algo algo, int threads, const std::string& name, double mirror, double bc, bool velocity) {
    TrainRequest r = tiny_request(demos, dir / name, algo, threads);
    r.config.mirror_coef = mirror;
    r.config.bc_coef = bc;
    r.config.neighbour_velocity = velocity;
    if (algo == Algo::Bc) r.config.bc_epochs = 30;
    return train_and_load(r);
  };
  const NavPolicy a = run(Algo::CrowdGail, 1, "a", 1.0, 1.0, true);
  const NavPolicy b = run(Algo::CrowdGail, 2, "b", 1.0, 1.0, true);
  CHECK((a.net().params().array() == b.net().params().array()).all());
  CHECK(a.spec().neighbour_velocity);
  CHECK(a.spec().dim() == 5 + 4 * 4 + 5 * 5);
  const NavPolicy plain = run(Algo::CrowdGail, 1, "plain", 0.0, 0.0, true);
  CHECK((a.net().params().array() != plain.net().params().array()).any());

  // Behaviour cloning with a strong mirror term: the policy's left and right agree far better.
  auto asymmetry = [&](const NavPolicy& p) {
    const SequentialDemoBuffer buf(read_trajectory_csv(demos), p.spec(), [](int, int) { return DemoAgentInfo{}; });
    Eigen::MatrixXf raw = buf.observations(), mirrored = raw, n1, n2;
    for (Eigen::Index k = 0; k < raw.cols(); ++k)
      mirror_observation(p.spec(), std::span<float>(mirrored.col(k).data(), static_cast<size_t>(raw.rows())));
    NavPolicy q = p;
    q.normalize(raw, n1);
    q.normalize(mirrored, n2);
    const Eigen::MatrixXf m1 = q.net().mean(n1);
    Eigen::MatrixXf m2 = q.net().mean(n2);
    m2.row(1) *= -1.0f;
    return (m1 - m2).squaredNorm() / static_cast<float>(raw.cols());
  };
  const NavPolicy free_bc = run(Algo::Bc, 1, "bc", 0.0, 0.0, false);
  const NavPolicy sym_bc = run(Algo::Bc, 1, "bc_sym", 30.0, 0.0, false);
  CAPTURE(asymmetry(free_bc));
  CAPTURE(asymmetry(sym_bc));
  CHECK(asymmetry(sym_bc) < 0.25f * asymmetry(free_bc));
  fs::remove_all(dir);
}

TEST_CASE("grad_chunk: BC, discriminator, PPO and value fit in chunks give the same model on 1 and 2 threads") {
  const fs::path dir = fresh_dir("grad_chunk");
  const std::string demos = make_demos(dir, 2, 0);
  auto run = [&](Algo algo, int threads, int chunk, const std::string& name) {
    TrainRequest r = tiny_request(demos, dir / name, algo, threads);
    r.config.grad_chunk = chunk;  // minibatch 64, disc batch 128: 4 and 8 chunks
    r.config.mirror_coef = 1.0;
    r.config.bc_coef = 1.0;
    r.config.value_warmup_epochs = 2;
    return train_and_load(r);
  };
  for (Algo algo : {Algo::CrowdGail, Algo::MemoryGail}) {
    CAPTURE(to_string(algo));
    const NavPolicy a = run(algo, 1, 16, "a");
    const NavPolicy b = run(algo, 2, 16, "b");
    CHECK((a.net().params().array() == b.net().params().array()).all());
    CHECK(read_file((dir / "a" / "train_log.csv").string()).size() > 100);
    CHECK(read_file((dir / "a" / "config.toml").string()).find("grad_chunk = 16\n") != std::string::npos);
    // One chunk per minibatch is the unchunked update; 16 rounds differently.
    const NavPolicy whole = run(algo, 1, 0, "whole");
    const NavPolicy big = run(algo, 2, 1000, "big");
    CHECK((whole.net().params().array() == big.net().params().array()).all());
    CHECK((whole.net().params().array() != a.net().params().array()).any());
    CHECK(read_file((dir / "whole" / "config.toml").string()).find("grad_chunk") == std::string::npos);
  }
  fs::remove_all(dir);
}

TEST_CASE("--resume continues a run exactly where it stopped") {
  const fs::path dir = fresh_dir("resume");
  const std::string demos = make_demos(dir, 1, 3);
  TrainRequest r = tiny_request(demos, dir / "whole", Algo::GailPpo);
  r.config.steps_per_iter = 200;
  r.config.checkpoint_every = 1;
  r.config.lr_anneal = true;  // the schedule must resume from the counters too
  // One run of 800 steps ...
  r.steps_override = 800;
  train(r);
  // ... equals 400 steps, then resumed to 800.
  r.out_dir = (dir / "split").string();
  r.steps_override = 400;
  train(r);
  r.resume = true;
  r.steps_override = 800;
  const TrainSummary s = train(r);
  CHECK(s.env_steps >= 800);
  const NavPolicy a = NavPolicy::load((dir / "whole" / "model.ckpt").string());
  const NavPolicy b = NavPolicy::load((dir / "split" / "model.ckpt").string());
  CHECK((a.net().params().array() == b.net().params().array()).all());
  // Both logs hold a row per iteration (the resumed one: those before the stop, read back).
  auto lines = [](const fs::path& p) {
    const std::string t = cg::read_file(p.string());
    return std::count(t.begin(), t.end(), '\n');
  };
  CHECK(lines(dir / "split" / "train_log.csv") == lines(dir / "whole" / "train_log.csv"));
  CHECK(lines(dir / "whole" / "train_log.csv") == 1 + s.iterations);
  // Every input is read before any output is written: a bad state.ckpt leaves the model
  // directory as it was.
  fs::copy(dir / "split", dir / "broken");
  cg::write_file_atomic((dir / "broken" / "state.ckpt").string(), "not a checkpoint");
  const std::string saved_config = cg::read_file((dir / "broken" / "config.toml").string());
  TrainRequest broken = r;
  broken.out_dir = (dir / "broken").string();
  broken.steps_override = 1200;
  CHECK_THROWS_AS(train(broken), cg::InputError);
  CHECK(cg::read_file((dir / "broken" / "config.toml").string()) == saved_config);
  // ... and the anneal is in effect: without it the same run ends elsewhere.
  r.resume = false;
  r.config.lr_anneal = false;
  r.out_dir = (dir / "constant").string();
  const NavPolicy c = train_and_load(r);
  CHECK((a.net().params().array() != c.net().params().array()).any());
  fs::remove_all(dir);
}

TEST_CASE("joint rollouts drive every agent; single-agent ones replay the others") {
  const fs::path dir = fresh_dir("tasks");
  const std::string demos_path = make_demos(dir, 2, 7);
  const TrajectorySet demos = read_trajectory_csv(demos_path);
  CHECK(make_tasks(demos, false).size() == 10);
  const auto joint = make_tasks(demos, true);
  REQUIRE(joint.size() == 2);
  CHECK(joint[0].learned.size() == 5);
  const Scene scene = load_scene(scene_path());
  NavPolicy p(tiny_config(Algo::CrowdGail));
  RolloutOptions o;
  o.mode = RolloutOptions::Mode::Mean;
  o.record_training = false;
  nn::Rng rng(1);
  const TaskResult r = run_task(scene, demos, joint[0], p, o, rng);
  REQUIRE(r.paths.size() == 5);
  for (const auto& path : r.paths) {
    CHECK(path.path.points.front().position ==
          demos.episode(joint[0].episode)[static_cast<size_t>(path.agent)]->points.front().position);
    CHECK(path.steps > 0);
  }
  fs::remove_all(dir);
}

TEST_CASE("generated scene episodes: the scene's agents, all learned; training stays thread-independent") {
  const fs::path dir = fresh_dir("scene_episodes");
  const std::string demos_path = make_demos(dir, 1, 0);
  const TrajectorySet demos = read_trajectory_csv(demos_path);
  const Scene scene = load_scene(scene_path());
  NavPolicy p(tiny_config(Algo::CrowdGail));
  RolloutOptions o;
  o.mode = RolloutOptions::Mode::Mean;
  o.record_training = false;
  RolloutTask t;
  t.scene_seed = (1ull << 63) | 12345u;
  const auto agents = resolve_agents(scene, *t.scene_seed);
  for (const auto& a : agents) t.learned.push_back(a.id);
  nn::Rng rng(1);
  const TaskResult r = run_task(scene, demos, t, p, o, rng);
  REQUIRE(r.paths.size() == agents.size());
  for (const auto& path : r.paths) {
    CHECK(norm(path.path.points.front().position - agents[static_cast<size_t>(path.agent)].start) <
          1e-5);  // Box2D's floats
    CHECK(path.path.goal == agents[static_cast<size_t>(path.agent)].goal);
  }
  t.learned.pop_back();  // nothing to replay the last agent from
  CHECK_THROWS_AS(run_task(scene, demos, t, p, o, rng), std::invalid_argument);

  auto run = [&](Algo algo, int threads, int episodes, const std::string& name) {
    TrainRequest req = tiny_request(demos_path, dir / name, algo, threads);
    req.config.scene_episodes = episodes;
    return train_and_load(req);
  };
  const NavPolicy a = run(Algo::CrowdGail, 1, 2, "a");
  const NavPolicy b = run(Algo::CrowdGail, 2, 2, "b");
  CHECK((a.net().params().array() == b.net().params().array()).all());
  const NavPolicy plain = run(Algo::CrowdGail, 1, 0, "plain");
  CHECK((a.net().params().array() != plain.net().params().array()).any());
  CHECK_THROWS_AS(run(Algo::MemoryGail, 1, 2, "single"), InputError);  // validate(), exit 2 in the CLI
  fs::remove_all(dir);
}

TEST_CASE("a trained policy is a Controller: same rollout through run_world, mixes with ORCA") {
  const fs::path dir = fresh_dir("controller");
  const std::string demos_path = make_demos(dir, 1, 11);
  const TrajectorySet demos = read_trajectory_csv(demos_path);
  const Scene scene = load_scene(scene_path());
  const NavPolicy policy(tiny_config(Algo::CrowdGail));
  const auto task = make_tasks(demos, true).front();
  RolloutOptions o;
  o.mode = RolloutOptions::Mode::Mean;
  o.record_training = false;
  nn::Rng rng(0);
  NavPolicy copy = policy;
  const TaskResult engine = run_task(scene, demos, task, copy, o, rng);

  auto defs = demo_agent_defs(scene, demos.episode(task.episode), demos.end_step(task.episode));
  for (auto& d : defs) d.controller = "policy", d.on_goal = OnGoal::Stop;
  World world(scene, defs);
  PolicyController pc(policy);
  std::vector<Controller*> controllers(defs.size(), &pc);
  EpisodeOptions eo;
  eo.audit = false;
  const EpisodeResult r = run_world(world, controllers, task.episode, eo);
  for (const LearnedPath& p : engine.paths) {
    const auto& mine = r.trajectories[static_cast<size_t>(p.agent)].points;
    REQUIRE(mine.size() >= p.path.points.size());
    for (size_t k = 0; k < p.path.points.size(); ++k) CHECK(mine[k].position == p.path.points[k].position);
  }

  // Any mix: two learned agents beside three ORCA agents in one world.
  OrcaController orca(scene);
  World mixed(scene, defs);
  std::vector<Controller*> mix{&pc, &pc, &orca, &orca, &orca};
  PolicyController fresh(policy);
  mix[0] = mix[1] = &fresh;
  const EpisodeResult m = run_world(mixed, mix, task.episode, eo);
  CHECK(m.steps > 0);
  CHECK(m.trajectories.size() == 5);
  fs::remove_all(dir);
}

TEST_CASE("a diverged run stops at once, naming the iteration and the quantity; the last checkpoint stays finite") {
  const fs::path dir = fresh_dir("nan");
  TrainRequest r = tiny_request(make_demos(dir, 2, 0), dir / "model", Algo::MemoryGail);
  r.config.total_steps = 3000;
  r.config.checkpoint_every = 1;
  // Iteration 2's update "diverges": one policy parameter becomes NaN.
  r.after_update = [](int iteration, NavPolicy& p) {
    if (iteration == 2) p.net().params()(3) = std::numeric_limits<float>::quiet_NaN();
  };
  int iteration = 0;
  std::string quantity, message;
  try {
    train(r);
  } catch (const TrainingDiverged& e) {
    iteration = e.iteration;
    quantity = e.quantity;
    message = e.what();
  }
  CHECK(iteration == 2);
  CHECK(quantity == "policy parameters");
  CHECK(message.find("training diverged at iteration 2: the policy parameters are not finite") == 0);
  CHECK(message.find("keeps the checkpoint of iteration 1") != std::string::npos);
  // The files are those of iteration 1, and they load.
  const NavPolicy saved = NavPolicy::load(r.out_dir + "/model.ckpt");
  CHECK(saved.net().params().allFinite());
  const nn::Checkpoint state = nn::load_checkpoint(r.out_dir + "/state.ckpt");
  REQUIRE(state.find("state.iteration"));
  CHECK(*state.find("state.iteration") == "1");

  // Diverging before the first checkpoint leaves no model to mistake for a trained one.
  TrainRequest first = tiny_request(r.demos_path, dir / "first", Algo::MemoryGail);
  first.after_update = [](int, NavPolicy& p) { p.net().params()(0) = std::numeric_limits<float>::infinity(); };
  message.clear();
  try {
    train(first);
  } catch (const TrainingDiverged& e) {
    message = e.what();
  }
  CHECK(message.find("training diverged at iteration 1: the policy parameters are not finite") == 0);
  CHECK(message.find("no checkpoint was written") != std::string::npos);
  CHECK_FALSE(fs::exists(dir / "first" / "model.ckpt"));
  fs::remove_all(dir);
}

TEST_CASE("CrowdNav scene: demo windows and rollout observations leave out the same invisible robot") {
  // Issue 11: the demo buffer listed every recorded agent while rollouts skip the invisible
  // robot, so the discriminator saw neighbour layouts the policy never sees.
  const Scene scene = load_scene(std::string(CROWDGAIL_SCENES_DIR) + "/crowdnav_circle_crossing.toml");
  EpisodeOptions eo;
  eo.audit = false;
  const TrajectorySet demos = merge_trajectories(run_episodes(scene, 1000, 2, eo, 1));
  TrainConfig cfg = tiny_config(Algo::CrowdGail);
  cfg.neighbours = 5;  // every other agent would fit: the robot's slot must stay empty
  cfg.window = 2;
  cfg.goal_frame = false;
  cfg.mirror_demos = false;
  const NavPolicy policy(cfg);
  const ObsSpec& spec = policy.spec();
  std::map<std::pair<int, int>, DemoAgentInfo> info;
  for (int ep : demos.episodes())
    for (const AgentDef& d : demo_agent_defs(scene, demos.episode(ep), demos.end_step(ep))) info[{ep, d.id}] = {d.v_pref, d.visible};
  const SequentialDemoBuffer buffer(demos, spec, [&](int ep, int a) { return info.at({ep, a}); });
  RolloutOptions ro;
  ro.mode = RolloutOptions::Mode::Mean;
  int col = 0, checked = 0;
  for (const AgentTrajectory& tr : demos.trajectories) {
    // The buffer's first sample of this trajectory is at column `col` (trajectories are cut
    // at the first point within the goal's radius).
    size_t used = tr.points.size();
    for (size_t k = 0; k < tr.points.size(); ++k)
      if (norm(tr.points[k].position - tr.goal) < tr.radius) {
        used = k + 1;
        break;
      }
    RolloutTask task;
    task.episode = tr.episode;
    task.learned = {tr.agent};
    NavPolicy local = policy;
    nn::Rng rng(1);
    const TaskResult r = run_task(scene, demos, task, local, ro, rng);
    REQUIRE(r.paths.front().obs.size() >= static_cast<size_t>(spec.dim()));
    CAPTURE(tr.episode);
    CAPTURE(tr.agent);
    // Step 0: everyone is at the recorded start, so both observations must be equal.
    for (int row = 0; row < spec.dim(); ++row)
      CHECK(buffer.observations()(row, col) == r.paths.front().obs[static_cast<size_t>(row)]);
    // The robot (agent 0) sees the 5 humans; a human sees 4 others, the 5th slot is empty.
    const int last_slot = ObsSpec::kTuple + spec.neighbour_dim() * 4;
    const bool fifth_empty =
        buffer.observations()(last_slot, col) == 0 && buffer.observations()(last_slot + 1, col) == 0;
    CHECK(fifth_empty == (tr.agent != 0));
    col += static_cast<int>(used) - 1;
    ++checked;
  }
  CHECK(checked == 12);
  CHECK(col == buffer.size());
}

TEST_CASE("the comfort penalty uses the pair's comfort distance: never a bonus when the agents' differ") {
  // Issue 11: the penalty took the learned agent's own comfort distance while the audit
  // takes the larger of the pair's, so (c - d) / c turned negative between the two.
  const fs::path dir = fresh_dir("comfort");
  const std::string scene_file = (dir / "pair.toml").string();
  // Agent 0 (comfort 0.1 m) stays near its start; agent 1 (comfort 0.5 m) walks past it at
  // 0.9 m between centres: a surface distance of 0.3 m, inside 0.5 but not inside 0.1.
  std::ofstream(scene_file) << "name = \"pair\"\ntime_step = 0.25\ntime_limit = 6.0\nsubsteps = 4\n"
                               "[[agents]]\nstart = [0.0, 0.0]\ngoal = [0.0, -8.0]\nradius = 0.3\nv_pref = 1.0\n"
                               "comfort_distance = 0.1\ncontroller = \"orca\"\n"
                               "[[agents]]\nstart = [-3.0, 0.9]\ngoal = [3.0, 0.9]\nradius = 0.3\nv_pref = 1.0\n"
                               "comfort_distance = 0.5\ncontroller = \"orca\"\n";
  RolloutOptions ro;
  ro.comfort_coef = 1.0;
  const TaskResult r = standing_agent_rollout(scene_file, Algo::MemoryGail, ro);
  REQUIRE_FALSE(r.audit.comfort_violations.empty());
  const std::vector<double> comfort{0.1, 0.5};
  double penalised = 0;
  for (const AuditEvent& e : r.audit.comfort_violations) {
    CHECK(e.distance >= 0.1);  // never inside agent 0's own comfort distance
    CHECK(event_comfort_distance(e, comfort) == 0.5);
    CHECK(comfort_violation_depth(e, comfort) > 0);
  }
  for (float p : r.paths.front().penalty) {
    CHECK(p >= 0.0f);
    penalised += p;
  }
  CHECK(penalised > 0);
  fs::remove_all(dir);
}

TEST_CASE("normalised returns and the critic's warm-up: finite, saved, independent of the thread count") {
  const fs::path dir = fresh_dir("value_norm");
  const std::string demos = make_demos(dir, 2, 0);
  auto run = [&](int threads, const std::string& name) {
    TrainRequest r = tiny_request(demos, dir / name, Algo::MemoryGail, threads);
    r.config.normalize_returns = true;
    r.config.value_warmup_epochs = 2;
    train(r);
    return NavPolicy::load(r.out_dir + "/model.ckpt");
  };
  NavPolicy a = run(1, "t1");
  const NavPolicy b = run(2, "t2");
  CHECK((a.net().params().array() == b.net().params().array()).all());
  CHECK(a.normalizes_returns());
  CHECK(a.return_norm().count() >= 600);  // every iteration's returns went into the statistics
  CHECK(std::isfinite(a.return_norm().mean()(0)));
  fs::remove_all(dir);
}

TEST_CASE("time to contact by hand; the penalty charges a neighbour closing in before the contact") {
  const double inf = std::numeric_limits<double>::infinity();
  CHECK(time_to_contact({2.0, 0.0}, {-1.0, 0.0}, 0.6) == doctest::Approx(1.4));   // head-on: (2 - 0.6) / 1
  CHECK(time_to_contact({0.0, 0.7}, {0.0, -0.1}, 0.6) == doctest::Approx(1.0));   // side by side, merging
  CHECK(time_to_contact({2.0, 0.3}, {-1.0, 0.0}, 0.6) == doctest::Approx(2.0 - std::sqrt(0.27)));  // oblique
  CHECK(time_to_contact({0.5, 0.0}, {1.0, 0.0}, 0.6) == 0.0);                     // overlapping now
  CHECK(time_to_contact({2.0, 0.0}, {1.0, 0.0}, 0.6) == inf);                     // moving apart
  CHECK(time_to_contact({2.0, 1.0}, {-1.0, 0.0}, 0.6) == inf);                    // passing wide
  CHECK(time_to_contact({2.0, 0.0}, {0.0, 0.0}, 0.6) == inf);                     // the same velocity

  // Agent 0 (learned, zero policy) stands at its start; agent 1 is replayed across it, its
  // centre line `offset` m to the side. Only the ttc term is on.
  const fs::path dir = fresh_dir("ttc");
  auto run = [&](double offset) {
    RolloutOptions ro;
    ro.ttc_coef = 1.0;
    ro.ttc_horizon = 1.0;
    return standing_agent_rollout(crossing_scene(dir, offset), Algo::CrowdGail, ro);
  };
  const TaskResult wide = run(0.9);  // the 0.6 m of the two radii never close
  for (float p : wide.paths.front().penalty) CHECK(p == 0.0f);
  const TaskResult near = run(0.4);
  const std::vector<float>& pen = near.paths.front().penalty;
  REQUIRE_FALSE(near.audit.collisions.empty());
  const auto first = std::find_if(pen.begin(), pen.end(), [](float p) { return p > 0.0f; });
  REQUIRE(first != pen.end());
  // Decision k is step k + 1: charged at least one step before the first contact, never more
  // than ttc_coef per neighbour.
  CHECK(first - pen.begin() + 1 < near.audit.collisions.front().step);
  for (float p : pen) CHECK((p >= 0.0f && p <= 1.0f));
  fs::remove_all(dir);

  TrainConfig c = default_config(Algo::CrowdGail);
  apply_config_text("[episode]\nttc_coef = 2\nttc_horizon = 1.5\n", "cfg.toml", c);
  CHECK(c.ttc_coef == 2.0);
  CHECK(c.ttc_horizon == 1.5);
  CHECK_THROWS_WITH_AS(apply_config_text("[episode]\nttc_horizon = 0\n", "cfg.toml", c),
                       doctest::Contains("cfg.toml:2:15: ttc_horizon = 0.0 is out of range"), InputError);
}

TEST_CASE("collision_continues: a contact cuts the return, the walk goes on") {
  // Agent 1 is replayed through the standing agent 0, 0.4 m off its centre.
  const fs::path dir = fresh_dir("continues");
  const std::string scene_file = crossing_scene(dir, 0.4);
  RolloutOptions ro;
  ro.collision_terminal = true;
  ro.collision_penalty = 2.0;
  const TaskResult ends = standing_agent_rollout(scene_file, Algo::CrowdGail, ro);
  const LearnedPath& e = ends.paths.front();
  REQUIRE(e.end == EndKind::Collision);
  CHECK(e.cuts.empty());
  CHECK(e.steps < 24);
  ro.collision_continues = true;
  const TaskResult goes_on = standing_agent_rollout(scene_file, Algo::CrowdGail, ro);
  const LearnedPath& g = goes_on.paths.front();
  CHECK(g.end == EndKind::Timeout);
  CHECK(g.steps == 24);  // 6 s of 0.25 s steps
  REQUIRE(g.cuts.size() >= 2);  // in contact for more than one step
  CHECK(g.cuts.front() == e.steps - 1);  // the first contact, where the terminal episode ended
  for (size_t k = 0; k < g.cuts.size(); ++k) {
    if (k > 0) CHECK(g.cuts[k] > g.cuts[k - 1]);
    CHECK(g.penalty[static_cast<size_t>(g.cuts[k])] >= 2.0f);  // every step in contact is charged
  }
  CHECK(g.penalty.back() == 0.0f);  // apart again at the end
  fs::remove_all(dir);

  TrainConfig c = default_config(Algo::CrowdGail);
  CHECK(to_toml(c).find("collision_continues") == std::string::npos);
  apply_config_text("[episode]\ncollision_continues = true\n", "cfg.toml", c);
  CHECK(c.collision_continues);
  CHECK(to_toml(c).find("collision_continues = true") != std::string::npos);
  CHECK_THROWS_WITH_AS(apply_config_text("[episode]\ncollision_terminal = false\n", "cfg.toml", c),
                       doctest::Contains("cfg.toml:2:22: [episode] collision_continues = true needs collision_terminal"),
                       InputError);
}

TEST_CASE("dagger_coef: every decision labelled with ORCA's action at its state, in the policy's frame") {
  // Agent 0 (learned, zero policy: it stands) is bound 8 m down at v_pref 1.5 m/s. ORCA
  // alone would walk at CrowdNav's preferred 1 m/s straight to the goal: 1 / 1.5 along the
  // goal frame's x-axis.
  const fs::path dir = fresh_dir("dagger");
  RolloutOptions ro;
  ro.expert_labels = true;
  const TaskResult alone = standing_agent_rollout(crossing_scene(dir, 40.0), Algo::CrowdGail, ro);
  const LearnedPath& a = alone.paths.front();
  REQUIRE(a.expert_actions.size() == 2 * static_cast<size_t>(a.steps));
  for (size_t k = 0; k < a.expert_actions.size(); k += 2) {
    CHECK(a.expert_actions[k] == doctest::Approx(1.0 / 1.5).epsilon(1e-5));
    CHECK(a.expert_actions[k + 1] == doctest::Approx(0.0).epsilon(1e-5));
  }
  // Agent 1 walks across its way 1 m ahead: ORCA's answer is another (it gives way).
  const TaskResult crossed = standing_agent_rollout(crossing_scene(dir, -1.0), Algo::CrowdGail, ro);
  const LearnedPath& c = crossed.paths.front();
  REQUIRE(c.expert_actions.size() == 2 * static_cast<size_t>(c.steps));
  double largest_change = 0;
  for (size_t k = 0; k < c.expert_actions.size(); k += 2)
    largest_change = std::max(largest_change, std::hypot(c.expert_actions[k] - 1.0 / 1.5, c.expert_actions[k + 1]));
  CHECK(largest_change > 0.1);
  // A wider teacher (expert_margin) gives other labels there, the same ones alone.
  ro.expert_margin = 0.3;
  const LearnedPath wide = standing_agent_rollout(crossing_scene(dir, -1.0), Algo::CrowdGail, ro).paths.front();
  CHECK(wide.expert_actions != c.expert_actions);
  CHECK(standing_agent_rollout(crossing_scene(dir, 40.0), Algo::CrowdGail, ro).paths.front().expert_actions ==
        a.expert_actions);
  ro.expert_margin = 0.0;
  ro.expert_labels = false;  // no labels unless asked for
  CHECK(standing_agent_rollout(crossing_scene(dir, 0.4), Algo::CrowdGail, ro).paths.front().expert_actions.empty());
  fs::remove_all(dir);

  CHECK(check_optional_key("bc", "dagger_coef", "0.5").dagger_coef == 0.5);
  CHECK(check_optional_key("bc", "dagger_margin", "0.04").dagger_margin == 0.04);
  TrainConfig trpo = default_config(Algo::GailTrpo);
  CHECK_THROWS_WITH_AS(apply_config_text("[bc]\ndagger_coef = 1\n", "cfg.toml", trpo),
                       doctest::Contains("cfg.toml:2:15: [bc] dagger_coef > 0 needs a PPO variant"), InputError);
  // The labels are in v_pref units on the unit disc: a residual or a headroom action is refused.
  TrainConfig residual = default_config(Algo::MemoryGail);
  CHECK_THROWS_WITH_AS(apply_config_text("[obs]\nresidual = true\n[bc]\ndagger_coef = 1\n", "cfg.toml", residual),
                       doctest::Contains("labels actions in units of v_pref"), InputError);
  TrainConfig headroom = default_config(Algo::MemoryGail);
  CHECK_THROWS_WITH_AS(apply_config_text("[obs]\nspeed_headroom = 1.5\n[bc]\ndagger_coef = 1\n", "cfg.toml", headroom),
                       doctest::Contains("labels actions in units of v_pref"), InputError);
}

TEST_CASE("dagger_rounds: each round's labelled decisions join the aggregate; the keys and their refusals") {
  const fs::path dir = fresh_dir("dagger_rounds");
  const std::string demos_path = make_demos(dir, 2, 0);
  const Scene scene = load_scene(scene_path());
  const TrajectorySet demos = read_trajectory_csv(demos_path);
  TrainConfig cfg = tiny_config(Algo::CrowdGail);
  cfg.scene_episodes = 0;
  cfg.dagger_rounds = 1;
  cfg.dagger_epochs = 2;
  cfg.dagger_margin = 0.04;
  NavPolicy policy(cfg);
  SequentialDemoBuffer buffer(demos, cfg.obs_spec(), demo_agent_lookup(scene, demos));
  buffer.add_mirrored();  // as the trainer's (mirror_demos)
  policy.norm().update<float>(buffer.observations());
  const std::vector<RolloutTask> tasks = make_tasks(demos, true);
  // The decisions the round must label: the mean-action joint rollout of the policy as it is.
  RolloutOptions eval;
  eval.mode = RolloutOptions::Mode::Mean;
  eval.record_training = false;
  long decisions = 0;
  for (const TaskResult& r : run_tasks(scene, demos, tasks, policy, eval, 1, 1))
    for (const LearnedPath& p : r.paths) decisions += p.steps;
  REQUIRE(decisions > 0);
  const LabelledStates expected = collect_labelled_states(scene, demos, tasks, cfg, policy, 1, 1);
  CHECK(expected.labels.cols() == decisions);
  CHECK(expected.raw.cols() == decisions);
  // dagger_samples = K: the rounds act as `eval --rollouts K` does (the mean of K samples of the
  // policy's Gaussian per step), so other states are labelled; at a vanishing sigma, the same.
  TrainConfig sampled = cfg;
  sampled.dagger_samples = 3;
  const LabelledStates noisy = collect_labelled_states(scene, demos, tasks, sampled, policy, 1, 1);
  CHECK_FALSE((noisy.raw.cols() == decisions && noisy.raw == expected.raw));
  NavPolicy quiet = policy;
  quiet.net().log_std().setConstant(-40.0f);
  const LabelledStates still = collect_labelled_states(scene, demos, tasks, sampled, quiet, 1, 1);
  CHECK((still.raw.cols() == decisions && still.raw == expected.raw && still.labels == expected.labels));

  LabelledSet set = demo_set(policy, cfg, buffer.observations(), buffer.actions());
  const Eigen::MatrixXf before = policy.net().mean([&] {
    Eigen::MatrixXf o;
    policy.normalize(expected.raw, o);
    return o;
  }());
  nn::Adam<float> adam(policy.net().size(), nn::AdamConfig{cfg.bc_lr});
  nn::Rng rng(9);
  const DaggerRoundStats st = dagger_round(scene, demos, tasks, cfg, policy, adam, set, 1, rng);
  CHECK(st.decisions == decisions);
  // Mirrored (mirror_demos): twice the decisions, the labels first, then their mirror images.
  CHECK(st.aggregate == buffer.size() + 2 * decisions);
  CHECK(set.size() == st.aggregate);
  CHECK(set.demos == buffer.size());
  CHECK(set.act.middleCols(buffer.size(), decisions) == expected.labels);
  // One block per addition, normalised: the demonstrations', then the round's (labels, mirrors).
  REQUIRE(set.obs.size() == 2);
  CHECK(set.starts == std::vector<Eigen::Index>{0, buffer.size()});
  Eigen::MatrixXf expected_obs;
  policy.normalize(expected.raw, expected_obs);
  CHECK(set.obs[1].leftCols(decisions) == expected_obs);
  Eigen::MatrixXf demo_obs;
  policy.normalize(buffer.observations(), demo_obs);
  CHECK(set.obs[0] == demo_obs);
  // gather() reads across the blocks: the last demonstration and the round's first decision.
  Eigen::MatrixXf o, a, m;
  set.gather({buffer.size() - 1, buffer.size()}, 0, 2, o, a, m);
  CHECK(o.col(0) == demo_obs.col(buffer.size() - 1));
  CHECK(o.col(1) == expected_obs.col(0));
  CHECK(a.col(1) == expected.labels.col(0));
  // A round without decisions adds no block (with mirrors kept, `mirror` must stay block for block).
  LabelledSet kept;
  kept.append(demo_obs, demo_obs, buffer.actions());
  kept.append(Eigen::MatrixXf(demo_obs.rows(), 0), Eigen::MatrixXf(demo_obs.rows(), 0), Eigen::MatrixXf(2, 0));
  CHECK(kept.obs.size() == 1);
  CHECK(kept.mirror.size() == 1);
  CHECK(kept.starts.size() == 1);
  CHECK(kept.size() == buffer.size());
  CHECK(set.act.row(1).tail(decisions) == -expected.labels.row(1));
  CHECK(st.walks == 10);
  CHECK(st.label_mse == doctest::Approx((before - expected.labels).colwise().squaredNorm().mean()));
  // The refit moved the policy.
  CHECK(policy.net().mean([&] {
    Eigen::MatrixXf o;
    policy.normalize(expected.raw, o);
    return o;
  }()) != before);

  // Through train(): one policy per round and the log; nothing of it with the keys off.
  TrainRequest r = tiny_request(demos_path, dir / "m", Algo::CrowdGail);
  r.config.total_steps = 0;
  r.config.scene_episodes = 1;
  r.config.dagger_rounds = 2;
  r.config.dagger_epochs = 1;
  train(r);
  CHECK(fs::exists(dir / "m" / "dagger" / "round_1" / "model.ckpt"));
  CHECK(fs::exists(dir / "m" / "dagger" / "round_2" / "model.ckpt"));
  const std::string log = read_file((dir / "m" / "dagger_log.csv").string());
  std::istringstream lines(log);
  std::string line;
  std::getline(lines, line);
  CHECK(line.rfind("round,decisions,aggregate,", 0) == 0);
  long prev = buffer.size();
  for (int round = 1; round <= 2; ++round) {
    REQUIRE(std::getline(lines, line));
    long k = 0, n = 0, agg = 0;
    char c1 = 0, c2 = 0;
    std::istringstream f(line);
    f >> k >> c1 >> n >> c2 >> agg;
    CHECK(k == round);
    CHECK(n > 0);
    CHECK(agg == prev + 2 * n);
    prev = agg;
  }
  CHECK(read_file((dir / "m" / "config.toml").string()).find("dagger_rounds = 2") != std::string::npos);
  // dagger_noise_scale: the model is the last round's with sigma times the scale (its mean and the
  // rounds' own files unchanged); at 1, the last round itself.
  NavPolicy last = NavPolicy::load((dir / "m" / "dagger" / "round_2" / "model.ckpt").string());
  CHECK(NavPolicy::load((dir / "m" / "model.ckpt").string()).net().params() == last.net().params());
  TrainRequest quiet_run = r;
  quiet_run.out_dir = (dir / "quiet").string();
  quiet_run.config.dagger_noise_scale = 0.25;
  train(quiet_run);
  NavPolicy quiet_model = NavPolicy::load(quiet_run.out_dir + "/model.ckpt");
  CHECK(NavPolicy::load(quiet_run.out_dir + "/dagger/round_2/model.ckpt").net().params() == last.net().params());
  const Eigen::VectorXf fitted = last.net().log_std();
  last.net().log_std().array() += static_cast<float>(std::log(0.25));
  CHECK(quiet_model.net().params() == last.net().params());
  for (Eigen::Index k = 0; k < fitted.size(); ++k)
    CHECK(std::exp(quiet_model.net().log_std()(k) - fitted(k)) == doctest::Approx(0.25).epsilon(1e-5));
  CHECK(read_file(quiet_run.out_dir + "/config.toml").find("dagger_noise_scale = 0.25") != std::string::npos);
  TrainRequest off = tiny_request(demos_path, dir / "off", Algo::CrowdGail);
  off.config.total_steps = 0;
  train(off);
  CHECK_FALSE(fs::exists(dir / "off" / "dagger"));
  CHECK_FALSE(fs::exists(dir / "off" / "dagger_log.csv"));
  CHECK(read_file((dir / "off" / "config.toml").string()).find("dagger") == std::string::npos);
  // Interrupted before its rounds end, the run leaves no state.ckpt (a resume starts after
  // the warm start, so it would keep the cut one), and removes an older one.
  TrainRequest cut = r;
  cut.out_dir = (dir / "cut").string();
  fs::create_directories(cut.out_dir);
  write_file_atomic(cut.out_dir + "/state.ckpt", "an older run's");
  interrupt_flag() = true;
  const TrainSummary cs = train(cut);
  interrupt_flag() = false;
  CHECK(cs.interrupted);
  CHECK_FALSE(fs::exists(dir / "cut" / "state.ckpt"));
  CHECK_FALSE(fs::exists(dir / "cut" / "model.ckpt"));
  fs::remove_all(dir);

  CHECK(check_optional_key("bc", "dagger_rounds", "3").dagger_rounds == 3);
  CHECK(check_optional_key("bc", "dagger_epochs", "5").dagger_epochs == 5);
  CHECK(check_optional_key("bc", "dagger_samples", "3").dagger_samples == 3);
  CHECK(check_optional_key("bc", "dagger_noise_scale", "0.5").dagger_noise_scale == 0.5);
  TrainConfig noise = default_config(Algo::CrowdGail);
  CHECK_THROWS_WITH_AS(
      apply_config_text("[bc]\ndagger_noise_scale = 0\n", "cfg.toml", noise),
      doctest::Contains("cfg.toml:2:22: dagger_noise_scale = 0.0 is out of range; allowed: 1e-06 to 1.0"), InputError);
  // Not joint: the replayed agents do not avoid in turn, as the labelling ORCA assumes.
  for (Algo a : {Algo::MemoryGail, Algo::GailPpo, Algo::GailTrpo, Algo::Bc}) {
    TrainConfig c = default_config(a);
    CHECK_THROWS_WITH_AS(apply_config_text("[bc]\ndagger_rounds = 2\n", "cfg.toml", c),
                         doctest::Contains("cfg.toml:2:17: [bc] dagger_rounds > 0 needs crowdgail"), InputError);
  }
  TrainConfig residual = default_config(Algo::CrowdGail);
  CHECK_THROWS_WITH_AS(apply_config_text("[obs]\nresidual = true\n[bc]\ndagger_rounds = 1\n", "cfg.toml", residual),
                       doctest::Contains("cfg.toml:4:17: [bc] dagger_rounds > 0 labels actions in units of v_pref"),
                       InputError);
  TrainConfig headroom = default_config(Algo::CrowdGail);
  CHECK_THROWS_WITH_AS(
      apply_config_text("[bc]\ndagger_rounds = 1\n[obs]\nspeed_headroom = 1.5\n", "cfg.toml", headroom),
      doctest::Contains("cfg.toml:2:17: [bc] dagger_rounds > 0 labels actions in units of v_pref"), InputError);
  TrainConfig epochs = default_config(Algo::CrowdGail);
  CHECK_THROWS_WITH_AS(apply_config_text("[bc]\ndagger_epochs = 0\n", "cfg.toml", epochs),
                       doctest::Contains("cfg.toml:2:17: dagger_epochs = 0 is out of range"), InputError);
}

TEST_CASE("dagger_validation: the model is the round that walks the held-out episodes best (DAgger's return step)") {
  const fs::path dir = fresh_dir("dagger_validation");
  const std::string demos_path = make_demos(dir, 2, 0);
  const Scene scene = load_scene(scene_path());
  // The rule: fewer walks touched, then the lower ADE; equal scores are not better.
  CHECK(better({10, 0, 0.7}, {10, 1, 0.5}));
  CHECK(better({10, 1, 0.5}, {10, 1, 0.6}));
  CHECK_FALSE(better({10, 1, 0.6}, {10, 1, 0.5}));
  CHECK_FALSE(better({10, 0, 0.5}, {10, 0, 0.5}));

  TrainRequest r = tiny_request(demos_path, dir / "m", Algo::CrowdGail);
  r.config.total_steps = 0;
  r.config.scene_episodes = 1;
  r.config.dagger_rounds = 4;
  r.config.dagger_epochs = 1;
  r.config.dagger_samples = 3;
  r.config.dagger_noise_scale = 0.5;
  r.config.dagger_validation = 2;
  r.config.dagger_validation_seed = 300;
  r.config.bc_epochs = 20;
  r.config.bc_lr = 0.03;  // a large step: rounds that differ in both touches and ADE
  // The held-out episodes are the expert's, as `crowdgail expert --episodes 2 --seed 300` writes
  // them, and score the same read back from that file.
  const TrajectorySet validation = validation_episodes(scene, r.config);
  CHECK(validation.episodes() == std::vector<int>{300, 301});
  const TrajectorySet written =
      parse_trajectory_csv(format_trajectory_csv(merge_trajectories(run_episodes(scene, 300, 2))), "expert.csv");
  CHECK(format_trajectory_csv(validation) == format_trajectory_csv(written));

  train(r);
  // Each round scored by hand: its file, sigma times the scale, `eval --joint --rollouts 3 --seed 0`.
  std::vector<ValidationScore> scores;
  for (int k = 1; k <= 4; ++k) {
    const NavPolicy saved =
        NavPolicy::load((dir / "m" / "dagger" / ("round_" + std::to_string(k)) / "model.ckpt").string());
    NavPolicy round = saved;
    round.net().log_std().array() += static_cast<float>(std::log(0.5));
    PolicyEvalOptions o;
    o.joint = true;
    o.rollouts = 3;
    o.seed = 0;
    const PolicyEval e = evaluate_policy(scene, written, "expert.csv", round, o);
    ValidationScore sc;
    sc.walks = e.report.summary.trajectories;
    sc.ade = e.report.summary.ade.mean;
    sc.touched = static_cast<int>(std::lround(e.report.summary.collision_rate * sc.walks));
    scores.push_back(sc);
    CHECK(sc.walks == 10);
    const ValidationScore in_trainer = validate_round(scene, validation, saved, r.config);
    CHECK(in_trainer.touched == sc.touched);
    CHECK(in_trainer.ade == sc.ade);
  }
  int best = 1;
  for (int k = 2; k <= 4; ++k)
    if (!better(scores[static_cast<size_t>(best - 1)], scores[static_cast<size_t>(k - 1)])) best = k;
  // The log's columns are those scores.
  std::istringstream lines(read_file((dir / "m" / "dagger_log.csv").string()));
  std::string line;
  std::getline(lines, line);
  CHECK(line.find(",val_walks,val_touched,val_ade") != std::string::npos);
  for (int k = 1; k <= 4; ++k) {
    REQUIRE(std::getline(lines, line));
    std::vector<std::string> f;
    std::istringstream cells(line);
    for (std::string c; std::getline(cells, c, ',');) f.push_back(c);
    REQUIRE(f.size() == 13);
    CHECK(std::stoi(f[10]) == 10);
    CHECK(std::stoi(f[11]) == scores[static_cast<size_t>(k - 1)].touched);
    CHECK(std::stod(f[12]) == doctest::Approx(scores[static_cast<size_t>(k - 1)].ade).epsilon(1e-5));
  }
  // The case must tell the rule from "the last round" and from "the lowest ADE": here another
  // round touches least, and a third has the lowest ADE.
  int lowest_ade = 1;
  for (int k = 2; k <= 4; ++k)
    if (scores[static_cast<size_t>(k - 1)].ade < scores[static_cast<size_t>(lowest_ade - 1)].ade) lowest_ade = k;
  REQUIRE(best != 4);
  REQUIRE(lowest_ade != best);
  NavPolicy chosen =
      NavPolicy::load((dir / "m" / "dagger" / ("round_" + std::to_string(best)) / "model.ckpt").string());
  chosen.net().log_std().array() += static_cast<float>(std::log(0.5));
  CHECK(NavPolicy::load((dir / "m" / "model.ckpt").string()).net().params() == chosen.net().params());
  CHECK(read_file((dir / "m" / "config.toml").string()).find("dagger_validation = 2") != std::string::npos);

  // Held out means held out: validation seeds among the demonstrations' episode ids are refused.
  TrainRequest overlap = r;
  overlap.out_dir = (dir / "overlap").string();
  overlap.config.dagger_validation_seed = 1;
  CHECK_THROWS_WITH_AS(train(overlap),
                       doctest::Contains("episode 1 of the demonstrations is one of the DAgger validation episodes "
                                         "(scene seeds 1..2)"),
                       InputError);
  CHECK_FALSE(fs::exists(dir / "overlap" / "dagger"));
  fs::remove_all(dir);

  CHECK(check_optional_key("bc", "dagger_validation", "40").dagger_validation == 40);
  CHECK(check_optional_key("bc", "dagger_validation_seed", "500").dagger_validation_seed == 500);
  TrainConfig c = default_config(Algo::CrowdGail);
  CHECK_THROWS_WITH_AS(apply_config_text("[bc]\ndagger_validation = -1\n", "cfg.toml", c),
                       doctest::Contains("cfg.toml:2:21: dagger_validation = -1 is out of range"), InputError);
}

TEST_CASE("same_direction_coef: a pair's comfort and ttc terms weighted by how alike their headings are") {
  CHECK(same_direction_weight({1, 0}, {2, 0}, 2.0) == doctest::Approx(3.0));
  CHECK(same_direction_weight({1, 0}, {0.5, std::sqrt(0.75)}, 2.0) == doctest::Approx(2.0));  // 60 degrees
  CHECK(same_direction_weight({1, 0}, {0, 1}, 2.0) == 1.0);
  CHECK(same_direction_weight({1, 0}, {-1, 0}, 2.0) == 1.0);
  CHECK(same_direction_weight({0, 0}, {1, 0}, 2.0) == 1.0);  // standing: no heading
  CHECK(same_direction_weight({1, 0}, {1, 0}, 0.0) == 1.0);

  // Agent 0 walks toward its goal at 1 m/s; agent 1 is replayed 0.75 m beside its line
  // (0.15 m between surfaces, inside the 0.2 m comfort distance), the same way or the other.
  const fs::path dir = fresh_dir("same_direction");
  auto penalties = [&](bool same_way, double coef) {
    const std::string scene_file = (dir / "side.toml").string();
    std::ofstream(scene_file) << "name = \"side\"\ntime_step = 0.25\ntime_limit = 4.0\nsubsteps = 4\n"
                                 "[[agents]]\nstart = [0.0, 0.0]\ngoal = [8.0, 0.0]\nradius = 0.3\nv_pref = 1.0\n"
                                 "comfort_distance = 0.2\ncontroller = \"orca\"\n"
                                 "[[agents]]\nstart = ["
                              << (same_way ? "0.0" : "4.0") << ", 0.75]\ngoal = [" << (same_way ? "8.0" : "-4.0")
                              << ", 0.75]\nradius = 0.3\nv_pref = 1.0\ncomfort_distance = 0.2\ncontroller = \"orca\"\n";
    RolloutOptions ro;
    ro.comfort_coef = 1.0;
    ro.ttc_coef = 1.0;
    ro.same_direction_coef = coef;
    const TaskResult r = standing_agent_rollout(scene_file, Algo::CrowdGail, ro, 1.0f);
    REQUIRE(r.audit.collisions.empty());
    REQUIRE_FALSE(r.audit.comfort_violations.empty());
    return r.paths.front().penalty;
  };
  const std::vector<float> plain = penalties(true, 0.0), weighted = penalties(true, 2.0);
  REQUIRE(plain.size() == weighted.size());
  int charged = 0;
  for (size_t k = 0; k < plain.size(); ++k) {
    if (plain[k] == 0.0f) continue;
    ++charged;
    CHECK(weighted[k] / plain[k] == doctest::Approx(3.0).epsilon(0.05));  // cos ~ 1: 1 + 2
  }
  CHECK(charged > 4);
  const std::vector<float> opposite = penalties(false, 0.0), opposite_weighted = penalties(false, 2.0);
  CHECK(opposite == opposite_weighted);  // cos -1: weight 1
  CHECK(std::any_of(opposite.begin(), opposite.end(), [](float p) { return p > 0.0f; }));
  fs::remove_all(dir);

  CHECK(check_optional_key("episode", "same_direction_coef", "2.0").same_direction_coef == 2.0);
}

TEST_CASE("neighbour_ttc: each neighbour's relative velocity and 1 / (1 + time to contact), by hand") {
  ObsSpec spec = every_option_spec();
  spec.neighbour_ttc = true;
  CHECK(spec.neighbour_dim() == 7);
  CHECK(spec.state_dim() == 5 + 7 * 2);
  // The agent at (0, 0) walks toward its goal (4, 0) at 1 m/s (the goal frame is the world's).
  // A, 2 m ahead, comes at it at 1 m/s: they close at 2 m/s, touch at (2 - 0.6) / 2 = 0.7 s.
  // B, 2.5 m to its right, walks away: never.
  const std::vector<HistoryPoint> h{{0.0, {-0.25, 0}}, {0.25, {0, 0}}};
  const std::vector<Vec2> others{{0, -2.5}, {2, 0}}, vel{{0, -1}, {-1, 0}};
  const std::vector<double> radius{0.3, 0.3};
  std::vector<float> o(static_cast<size_t>(spec.dim()));
  build_observation(spec, h, {4, 0}, others, o, vel, {{1, 0}, 0.3, radius});
  const std::vector<float> a(o.begin() + 5, o.begin() + 12), b(o.begin() + 12, o.begin() + 19);
  const std::vector<float> want_a{2, 0, -1, 0, -2, 0, static_cast<float>(1 / 1.7)}, want_b{0, -2.5, 0, -1, -1, -1, 0};
  for (size_t k = 0; k < 7; ++k) {
    CHECK(a[k] == doctest::Approx(want_a[k]));
    CHECK(b[k] == doctest::Approx(want_b[k]));
  }
  // Overlapping: 1. And the mirrored world's observation is the mirror (closeness keeps its sign).
  build_observation(spec, h, {4, 0}, std::vector<Vec2>{{0.5, 0.2}, {2, 0}}, o, vel, {{1, 0}, 0.3, radius});
  CHECK(o[11] == 1.0f);
  const std::vector<Vec2> om{{0, 2.5}, {2, 0}}, vm{{0, 1}, {-1, 0}};
  std::vector<float> x(o.size()), y(o.size());
  build_observation(spec, h, {4, 0}, others, x, vel, {{1, 0.2}, 0.3, radius});
  build_observation(spec, h, {4, 0}, om, y, vm, {{1, -0.2}, 0.3, radius});
  mirror_observation(spec, x);
  for (size_t r = 0; r < x.size(); ++r) CHECK(x[r] == doctest::Approx(y[r]));

  // Off (the defaults of every variant but CrowdGAIL's on scenes with generators, and of
  // CrowdGAIL by GAIL): the resolved config and the checkpoint leave it out (the files of
  // earlier models read the same); on, both carry it and the policy reads it back.
  TrainConfig def = default_config(Algo::CrowdGail);
  CHECK(def.neighbour_ttc);
  CHECK(to_toml(def).find("neighbour_ttc = true") != std::string::npos);
  without_teacher(def);
  CHECK_FALSE(def.neighbour_ttc);
  CHECK(to_toml(def).find("neighbour_ttc") == std::string::npos);
  CHECK_FALSE(default_config(Algo::MemoryGail).neighbour_ttc);
  const fs::path dir = fresh_dir("neighbour_ttc");
  const std::string demos = make_demos(dir, 2, 0);
  TrainRequest r = tiny_request(demos, dir / "m", Algo::CrowdGail);
  r.config.neighbour_ttc = true;
  CHECK(to_toml(r.config).find("neighbour_ttc = true") != std::string::npos);
  const NavPolicy p = train_and_load(r);
  CHECK(p.spec().neighbour_ttc);
  CHECK(p.spec().dim() == 5 + 7 * 4 + 25);
  CHECK(nn::load_checkpoint(r.out_dir + "/model.ckpt").find("obs.neighbour_ttc") != nullptr);
  fs::remove_all(dir);
}

TEST_CASE("[disc] neighbours = false: the discriminator's reward ignores the neighbour columns") {
  TrainConfig cfg = tiny_config(Algo::CrowdGail);
  const ObsSpec spec = cfg.obs_spec();
  const int own = ObsSpec::kTuple, nb = spec.neighbour_dim() * spec.neighbours;
  auto rewards = [&](bool neighbours, int changed_row) {
    cfg.disc_neighbours = neighbours;
    nn::Discriminator<float> disc(disc_def(cfg), 3);
    Batch b;
    nn::Rng rng(5);
    b.obs.resize(spec.dim(), 16);
    for (Eigen::Index k = 0; k < b.obs.size(); ++k) b.obs.data()[k] = static_cast<float>(rng.uniform() - 0.5);
    if (changed_row >= 0) b.obs.row(changed_row).array() += 1.5f;
    b.act = b.obs.topRows(2);
    b.env_act = b.act;
    b.penalty = Eigen::RowVectorXf::Zero(16);
    compute_rewards(disc, cfg, b);
    return b.rewards;
  };
  cfg.disc_neighbours = false;
  CHECK(disc_def(cfg).obs.state_dim == own + 1);  // the own tuple and the absorbing flag
  cfg.disc_neighbours = true;
  CHECK(disc_def(cfg).obs.state_dim == own + nb + 1);
  const Eigen::RowVectorXf base = rewards(false, -1);
  CHECK((rewards(false, own + 1) == base));                   // a neighbour's y moved: same rewards
  CHECK_FALSE((rewards(false, spec.state_dim() + 3) == base));  // a window tuple moved: they change
  CHECK_FALSE((rewards(true, own + 1) == rewards(true, -1)));   // the default sees the neighbour

  TrainConfig c = default_config(Algo::CrowdGail);
  CHECK(c.disc_neighbours);
  CHECK(to_toml(c).find("neighbours = false") == std::string::npos);  // no [disc] neighbours key by default
  apply_config_text("[disc]\nneighbours = false\n", "cfg.toml", c);
  CHECK_FALSE(c.disc_neighbours);
  TrainConfig back = default_config(Algo::CrowdGail);
  apply_config_text(to_toml(c), "resolved.toml", back);
  CHECK_FALSE(back.disc_neighbours);
  // A short training with it runs to a finite model.
  const fs::path dir = fresh_dir("disc_neighbours");
  TrainRequest r = tiny_request(make_demos(dir, 2, 0), dir / "m", Algo::CrowdGail);
  r.config.disc_neighbours = false;
  const NavPolicy p = train_and_load(r);
  CHECK(p.net().params().allFinite());
  fs::remove_all(dir);
}
