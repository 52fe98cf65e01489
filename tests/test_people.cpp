// Learning from recorded people (docs/learning.md, "Learning from real people"): the
// policy's clock starts when a pedestrian enters, its actions are in units of its own
// observed speed, and its training rollouts run in its own episode among the people around it.
#include <doctest/doctest.h>

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

#include "learning/config.h"
#include "learning/demo_buffer.h"
#include "learning/goal_report.h"
#include "learning/policy.h"
#include "learning/rollout.h"
#include "learning/trainer.h"
#include "sim/eval/goal_protocol.h"
#include "sim/scene.h"
#include "sim/util/atomic_file.h"
#include "sim/util/errors.h"
#include "recorded_track.h"
#include "temp_dir.h"

namespace {

using cg::AgentTrajectory;
using cg::TrajectorySet;
using cg::Vec2;

constexpr double kDt = 0.4;  // s, ETH/UCY's annotation step

/// A recorded pedestrian at ETH/UCY's step.
AgentTrajectory walker(int agent, int first, int last, Vec2 from, Vec2 v) {
  return cg::test::track(agent, first, last, from, v, kDt);
}

/// Two people of one imported file: agent 0 from file step 0, agent 1 enters at step 250
/// (file time 100 s), 4 m away from agent 0's path.
TrajectorySet recording() {
  TrajectorySet set;
  set.trajectories.push_back(walker(0, 0, 300, {0, 0}, {0.5, 0}));
  set.trajectories.push_back(walker(1, 250, 270, {0, 4}, {2.0, 0}));
  return set;
}

cg::Scene eth_ucy_scene() { return cg::load_scene(std::string(CROWDGAIL_SCENES_DIR) + "/eth_ucy_open.toml"); }

/// Open ground at ETH/UCY's step, `time_limit` s long.
cg::Scene open_scene(const char* name, double time_limit) {
  cg::Scene scene;
  scene.name = name;
  scene.time_step = kDt;
  scene.time_limit = time_limit;
  return scene;
}

/// Runs agent 0 of `demos` at v_pref 0.5 m/s with `policy`: its learned path.
cg::learn::LearnedPath run_agent0(const cg::Scene& scene, const TrajectorySet& demos, cg::learn::NavPolicy& policy,
                                  cg::learn::RolloutOptions::Mode mode, std::uint64_t seed) {
  cg::learn::RolloutTask task;
  task.learned = {0};
  task.v_pref = {0.5};
  cg::learn::RolloutOptions ro;
  ro.mode = mode;
  cg::nn::Rng rng(seed);
  return cg::learn::run_task(scene, demos, task, policy, ro, rng).paths.at(0);
}

/// Agent 0 walks 0.5 m/s (its v_pref) for 3.2 s, then 0.25 m/s, its goal its last point
/// (7.15 m from the start); agent 1 walks far away.
TrajectorySet slowing_walker() {
  TrajectorySet demos;
  AgentTrajectory t = walker(0, 0, 7, {0, 0}, {0.5, 0});
  for (int k = 8; k <= 30; ++k) t.points.push_back({k, k * kDt, {2.8 * 0.5 + (k - 7) * kDt * 0.25, 0}, {0.25, 0}});
  t.goal = t.points.back().position;
  demos.trajectories.push_back(t);
  demos.trajectories.push_back(walker(1, 0, 30, {0, 9}, {1.0, 0}));
  return demos;
}

}  // namespace

TEST_CASE("the DemoBuffer's clock starts at each trajectory's first row, not at the file's") {
  const TrajectorySet demos = recording();
  cg::learn::ObsSpec spec;  // stage 1: <t, x, y, x_g, y_g>
  spec.goal_relative = true;
  const cg::learn::SequentialDemoBuffer buffer(demos, spec, [](int, int) { return cg::learn::DemoAgentInfo{}; });
  // Agent 0's track is cut at its first row within 0.3 m of its goal (row 299), agent 1's at its last.
  REQUIRE(buffer.size() == 299 + 20);
  // Agent 0's samples come first (file order): its clock reads k 0.4 s at its k-th row.
  CHECK(buffer.observations()(0, 0) == doctest::Approx(0.0));
  CHECK(buffer.observations()(0, 10) == doctest::Approx(4.0));
  // Agent 1 entered at file time 100 s: its first sample reads t = 0 (was 100 s), as the goal
  // protocol's and the rollouts' clocks do.
  CHECK(buffer.observations()(0, 299) == doctest::Approx(0.0));
  CHECK(buffer.observations()(0, 300) == doctest::Approx(kDt));
}

TEST_CASE("recorded people: v_pref is the speed of their first 3.2 s, and their demo actions have unit length") {
  const TrajectorySet demos = recording();
  const cg::Scene scene = eth_ucy_scene();  // its template agent has v_pref 1.3 m/s
  CHECK(cg::learn::recorded_people(scene, demos));
  CHECK(cg::recorded_v_pref(demos.trajectories[0]) == doctest::Approx(0.5));
  CHECK(cg::recorded_v_pref(demos.trajectories[1]) == doctest::Approx(2.0));
  const cg::learn::DemoAgentLookup info = cg::learn::demo_agent_lookup(scene, demos);
  CHECK(info(0, 0).v_pref == doctest::Approx(0.5));
  CHECK(info(0, 1).v_pref == doctest::Approx(2.0));
  cg::learn::ObsSpec spec;
  spec.goal_relative = spec.goal_frame = true;
  const cg::learn::SequentialDemoBuffer buffer(demos, spec, info);
  // Walking straight at their own speed, both walk at action (1, 0) in the goal frame (with
  // the scene's 1.3 m/s: 0.38 for the slow one, clipped from 1.54 for the fast one).
  CHECK(buffer.actions()(0, 0) == doctest::Approx(1.0));
  CHECK(buffer.actions()(0, 299) == doctest::Approx(1.0));
  CHECK(buffer.actions()(1, 0) == doctest::Approx(0.0));

  // A recording of the scene's own agents keeps the scene's v_pref.
  const cg::Scene circle = cg::load_scene(std::string(CROWDGAIL_SCENES_DIR) + "/circle_crossing.toml");
  const auto agents = cg::resolve_agents(circle, 0);
  TrajectorySet own;
  for (const cg::AgentDef& a : agents) {
    AgentTrajectory t = walker(a.id, 0, 3, a.start, {0.1, 0});
    t.goal = a.goal;
    own.trajectories.push_back(t);
  }
  CHECK_FALSE(cg::learn::recorded_people(circle, own));
  CHECK(cg::learn::demo_agent_lookup(circle, own)(0, 0).v_pref == doctest::Approx(agents.front().v_pref));
}

TEST_CASE("speed headroom: demo actions in units of headroom x v_pref, so a person may be taught to speed up") {
  TrajectorySet demos;  // 0.5 m/s for its first 3.2 s (its v_pref), then 1.0 m/s
  AgentTrajectory t = walker(0, 0, 7, {0, 0}, {0.5, 0});
  for (int k = 8; k <= 30; ++k) t.points.push_back({k, k * kDt, {2.8 * 0.5 + (k - 7) * kDt * 1.0, 0}, {1.0, 0}});
  t.goal = t.points.back().position;
  demos.trajectories.push_back(t);
  demos.trajectories.push_back(walker(1, 0, 30, {0, 9}, {1.0, 0}));  // one person alone would be the scene's template agent
  const cg::learn::DemoAgentLookup info = cg::learn::demo_agent_lookup(eth_ucy_scene(), demos);
  REQUIRE(info(0, 0).v_pref == doctest::Approx(0.5));
  cg::learn::ObsSpec spec;
  spec.goal_relative = spec.goal_frame = true;
  const cg::learn::SequentialDemoBuffer unit(demos, spec, info);
  spec.speed_headroom = 2.0;
  const cg::learn::SequentialDemoBuffer room(demos, spec, info);
  REQUIRE(unit.size() == room.size());  // agent 0's samples first
  CHECK(unit.actions()(0, 0) == doctest::Approx(1.0));   // at v_pref
  CHECK(room.actions()(0, 0) == doctest::Approx(0.5));   // half the top speed
  CHECK(unit.actions()(0, 10) == doctest::Approx(1.0));  // 2 v_pref, clipped to v_pref
  CHECK(room.actions()(0, 10) == doctest::Approx(1.0));  // 2 v_pref, the top speed
}

TEST_CASE("own speed: the state holds v_pref after the current tuple, in the demos and the rollouts alike") {
  const TrajectorySet demos = recording();  // agent 0 at 0.5 m/s, agent 1 at 2.0 m/s
  cg::learn::ObsSpec spec;
  spec.stage = 2;
  spec.recurrent = true;
  spec.goal_relative = spec.goal_frame = true;
  spec.own_speed = true;
  spec.speed_headroom = 1.5;
  REQUIRE(spec.state_dim() == cg::learn::ObsSpec::kTuple + 1);
  const cg::learn::SequentialDemoBuffer buffer(demos, spec, cg::learn::demo_agent_lookup(eth_ucy_scene(), demos));
  CHECK(buffer.observations()(5, 0) == doctest::Approx(0.5));    // v_pref, not the action unit 0.75
  CHECK(buffer.observations()(5, 299) == doctest::Approx(2.0));
  std::vector<float> o(buffer.observations().col(0).data(), buffer.observations().col(0).data() + spec.dim());
  cg::learn::mirror_observation(spec, o);
  CHECK(o[5] == doctest::Approx(0.5));  // a speed: the mirror keeps it

  const cg::Scene scene = open_scene("open", 2.0);
  cg::learn::TrainConfig cfg = cg::learn::default_config(cg::learn::Algo::MemoryGail);
  cfg.own_speed = true;
  cfg.speed_headroom = 1.5;
  cg::learn::NavPolicy policy(cfg);
  const cg::learn::LearnedPath p = run_agent0(scene, demos, policy, cg::learn::RolloutOptions::Mode::Mean, 1);
  REQUIRE(p.steps >= 1);
  CHECK(p.obs[5] == doctest::Approx(0.5));  // the body's top speed is 0.75; it sees its v_pref
}

TEST_CASE("speed headroom: the learned body's top speed is headroom x v_pref, and the model keeps it") {
  const cg::Scene scene = open_scene("open", 4.0);
  TrajectorySet demos;
  demos.trajectories.push_back(walker(0, 0, 40, {0, 0}, {1.0, 0}));  // goal 16 m away, never reached
  auto step_lengths = [&](double headroom) {
    cg::learn::TrainConfig cfg = cg::learn::default_config(cg::learn::Algo::GailPpo);
    cfg.speed_headroom = headroom;
    cg::learn::NavPolicy policy(cfg);
    policy.net().params().setZero();  // mean action 0: every sampled action is the noise alone
    policy.net().log_std().setConstant(-1.0f);
    cg::learn::RolloutTask task;
    task.learned = {0};
    task.v_pref = {0.8};
    cg::learn::RolloutOptions ro;
    ro.record_training = false;
    cg::nn::Rng rng(3);
    const cg::learn::TaskResult r = cg::learn::run_task(scene, demos, task, policy, ro, rng);
    std::vector<double> v;
    const auto& pts = r.paths.at(0).path.points;
    for (std::size_t k = 1; k < pts.size(); ++k) v.push_back(cg::norm(pts[k].position - pts[k - 1].position));
    return v;
  };
  const std::vector<double> one = step_lengths(1.0), two = step_lengths(2.0);
  REQUIRE(one.size() == 10);
  REQUIRE(two.size() == one.size());
  for (std::size_t k = 0; k < one.size(); ++k) {
    CHECK(one[k] <= 0.8 * kDt + 1e-6);
    CHECK(two[k] == doctest::Approx(2.0 * one[k]).epsilon(1e-4));  // the same sampled actions, twice the unit
  }

  const std::filesystem::path dir = cg::test::fresh_dir("people_headroom");
  cg::learn::TrainConfig cfg = cg::learn::default_config(cg::learn::Algo::MemoryGail);
  CHECK(cg::learn::to_toml(cfg).find("speed_headroom") == std::string::npos);  // absent at 1
  cfg.speed_headroom = 1.5;
  CHECK(cg::learn::to_toml(cfg).find("speed_headroom = 1.5") != std::string::npos);
  cg::learn::NavPolicy(cfg).save((dir / "m.ckpt").string());
  CHECK(cg::learn::NavPolicy::load((dir / "m.ckpt").string()).spec().speed_headroom == 1.5);
  std::filesystem::remove_all(dir);
}

TEST_CASE("an ensemble walker takes the mean of its members' mean actions") {
  const cg::Scene scene = open_scene("open", 0.8);
  TrajectorySet demos;
  demos.trajectories.push_back(walker(0, 0, 40, {0, 0}, {1.0, 0}));  // goal 16 m away, never reached
  cg::learn::TrainConfig cfg = cg::learn::default_config(cg::learn::Algo::MemoryGail);
  std::vector<cg::learn::NavPolicy> members;
  for (std::uint64_t seed : {1, 2, 3}) {
    cfg.seed = seed;
    members.emplace_back(cfg);  // different initial weights: different mean actions
  }
  auto first_step = [&](cg::learn::NavPolicy& policy, std::span<cg::learn::NavPolicy> ensemble) {
    cg::learn::RolloutTask task;
    task.learned = {0};
    task.v_pref = {1.0};
    cg::learn::RolloutOptions ro;
    ro.mode = cg::learn::RolloutOptions::Mode::Mean;
    ro.record_training = false;
    ro.ensemble = ensemble;
    cg::nn::Rng rng(1);
    const cg::learn::TaskResult result = cg::learn::run_task(scene, demos, task, policy, ro, rng);
    const auto& pts = result.paths.at(0).path.points;  // a reference into result, which outlives it
    REQUIRE(pts.size() >= 2);
    return pts[1].position - pts[0].position;  // m: the first action x v_pref x dt, in the world frame
  };
  const Vec2 a = first_step(members[0], {}), b = first_step(members[1], {}), c = first_step(members[2], {});
  REQUIRE(cg::norm(a - b) > 1e-3);
  const Vec2 mean = (a + b + c) / 3.0;
  const Vec2 all = first_step(members[0], std::span<cg::learn::NavPolicy>(members).subspan(1));
  CHECK(all.x == doctest::Approx(mean.x).epsilon(1e-4));
  CHECK(all.y == doctest::Approx(mean.y).epsilon(1e-4));
}

TEST_CASE("eval --protocol goal --ensemble: members of one observation only, named in the report") {
  const std::filesystem::path dir = cg::test::fresh_dir("people_ensemble");
  std::filesystem::create_directories(dir / "tiny" / "test");
  std::string rows;  // one pedestrian of 21 annotated steps at 1 m/s: frame, ped, x, y
  for (int k = 0; k <= 20; ++k) rows += std::to_string(10 * k) + "\t1\t" + std::to_string(0.4 * k) + "\t0\n";
  cg::write_file_atomic((dir / "tiny" / "test" / "tiny.txt").string(), rows);
  auto save = [&](cg::learn::Algo algo, std::uint64_t seed, const char* name) {
    cg::learn::TrainConfig cfg = cg::learn::default_config(algo);
    cfg.seed = seed;
    std::filesystem::create_directories(dir / name);
    cg::learn::NavPolicy(cfg).save((dir / name / "model.ckpt").string());
    return (dir / name).string();
  };
  const std::string a = save(cg::learn::Algo::MemoryGail, 1, "a"), b = save(cg::learn::Algo::MemoryGail, 2, "b");
  const std::string ppo = save(cg::learn::Algo::GailPpo, 1, "ppo");
  cg::learn::GoalEvalRequest r;
  r.dataset = (dir / "tiny").string();
  r.scene_dirs = {r.dataset};
  r.model = a;
  r.ensemble = {b};
  const cg::learn::GoalEvalResult e = cg::learn::evaluate_goal_protocol(r);
  CHECK(e.method == "memorygail (ensemble of 2)");
  CHECK(e.report["ensemble"].size() == 1);
  CHECK(e.summaries.at(0).pedestrians == 1);
  r.ensemble = {ppo};  // another observation layout
  CHECK_THROWS_AS(cg::learn::evaluate_goal_protocol(r), cg::InputError);
  r.model.clear();
  r.baseline = "straight_line";
  r.ensemble = {b};
  CHECK_THROWS_AS(cg::learn::evaluate_goal_protocol(r), cg::InputError);
  std::filesystem::remove_all(dir);
}

TEST_CASE("pedestrian episodes: each person from its first row, the others cut to its span") {
  TrajectorySet set = recording();
  set.trajectories.push_back(walker(2, 0, 5, {9, 9}, {0, 0}));  // gone before agent 1 enters
  const cg::PedestrianEpisodes pe = cg::pedestrian_episodes(set, 30);
  REQUIRE(pe.origin == std::vector<std::size_t>{0, 1, 2});
  const auto first = pe.set.episode(1);  // agent 1's episode
  REQUIRE(first.size() == 2);            // itself and agent 0 (agent 2 left at step 5)
  CHECK(first[0]->agent == 0);
  CHECK(first[0]->points.front().step == 0);
  CHECK(first[0]->points.size() == 21);
  CHECK(first[0]->goal.x == doctest::Approx(16.0));
  CHECK(first[1]->points.front().step == 0);  // agent 0 at file step 250
  CHECK(first[1]->points.front().position.x == doctest::Approx(50.0));
  CHECK(first[1]->points.back().step == 30);  // cut at max_steps
  const auto zero = pe.set.episode(0);
  CHECK(zero.size() == 2);  // agent 0 with agent 2 (agent 1 enters after step 30)
}

TEST_CASE("a learner who enters late reads its clock from its entry") {
  const cg::Scene scene = open_scene("late_learner", 20.0);
  TrajectorySet demos;
  demos.trajectories.push_back(walker(0, 0, 40, {0, 5}, {0.5, 0}));
  demos.trajectories.push_back(walker(1, 6, 20, {0, 0}, {1.0, 0}));  // enters at step 6 (2.4 s)
  cg::learn::TrainConfig cfg = cg::learn::default_config(cg::learn::Algo::GailPpo);
  cg::learn::NavPolicy policy(cfg);
  cg::learn::RolloutTask task;
  task.learned = {1};
  cg::learn::RolloutOptions ro;
  ro.mode = cg::learn::RolloutOptions::Mode::Mean;
  cg::nn::Rng rng(1);
  const cg::learn::TaskResult r = cg::learn::run_task(scene, demos, task, policy, ro, rng);
  const cg::learn::LearnedPath& p = r.paths.at(0);
  REQUIRE(p.steps >= 2);
  const int dim = policy.spec().dim();
  CHECK(p.obs[0] == doctest::Approx(0.0));  // the state tuple's t at its first decision (was 2.4 s)
  CHECK(p.obs[static_cast<size_t>(dim)] == doctest::Approx(kDt));
  CHECK(p.path.points.front().step == 6);
}

TEST_CASE("scene-adaptive defaults: recorded people get their budget; a scene with generators the plain defaults") {
  const cg::Scene scene = eth_ucy_scene();
  const auto adapted = cg::learn::default_config(cg::learn::Algo::CrowdGail, scene);
  CHECK(adapted.scene_episodes == 0);
  CHECK(adapted.bc_epochs == 10);  // the GAIL variants' warm start
  CHECK(adapted.total_steps == 200000);
  // No DAgger teacher among recorded people: CrowdGAIL is GAIL there, with its GAIL
  // observation (no times to contact) and reward.
  CHECK(adapted.dagger_rounds == 0);
  CHECK_FALSE(adapted.neighbour_ttc);
  CHECK(adapted.gamma == 0.99);
  CHECK(adapted.dagger_noise_scale == 1.0);
  CHECK(cg::learn::default_config(cg::learn::Algo::CrowdGail).dagger_rounds == 20);
  CHECK(cg::learn::default_config(cg::learn::Algo::CrowdGail).dagger_noise_scale == 0.5);
  CHECK(adapted.dagger_validation == 0);
  CHECK(cg::learn::default_config(cg::learn::Algo::CrowdGail).dagger_validation == 40);
  CHECK(cg::learn::default_config(cg::learn::Algo::CrowdGail).dagger_epochs == 5);
  // without_teacher undoes the whole recipe and nothing else: CrowdGAIL by GAIL, no DAgger key
  // left in its config.toml, every other key as default_config set it.
  auto plain = cg::learn::default_config(cg::learn::Algo::CrowdGail);
  cg::learn::without_teacher(plain);
  CHECK(plain.total_steps == 1200000);
  CHECK(plain.scene_episodes == 10);
  CHECK(plain.gamma == 0.99);
  CHECK(plain.ttc_coef == 0.0);
  CHECK(plain.same_direction_coef == 0.0);
  CHECK(plain.comfort_coef == 0.3);
  CHECK(cg::learn::to_toml(plain).find("dagger") == std::string::npos);
  auto memory = cg::learn::default_config(cg::learn::Algo::MemoryGail);
  cg::learn::without_teacher(memory);
  CHECK(cg::learn::to_toml(memory) == cg::learn::to_toml(cg::learn::default_config(cg::learn::Algo::MemoryGail)));
  const auto bc = cg::learn::default_config(cg::learn::Algo::Bc, scene);
  CHECK(bc.total_steps == 0);  // BC runs no GAIL steps
  CHECK(bc.bc_epochs == 50);
  const cg::Scene circle = cg::load_scene(std::string(CROWDGAIL_SCENES_DIR) + "/circle_crossing.toml");
  CHECK(cg::learn::to_toml(cg::learn::default_config(cg::learn::Algo::CrowdGail, circle)) ==
        cg::learn::to_toml(cg::learn::default_config(cg::learn::Algo::CrowdGail)));
}

TEST_CASE("training among recorded people: per-pedestrian rollouts, the same model on 1 and 2 threads") {
  const std::filesystem::path dir = cg::test::fresh_dir("people_train");
  TrajectorySet set;  // six people of one file, entering over 60 s, two of them side by side
  for (int k = 0; k < 6; ++k)
    set.trajectories.push_back(walker(k, 25 * k, 25 * k + 20 + k, {0.0, 1.5 * (k % 2)}, {1.0 + 0.1 * k, 0.2}));
  const std::string demos = (dir / "people.csv").string();
  cg::write_trajectory_csv(demos, set);
  auto run = [&](int threads) {
    cg::learn::TrainRequest r;
    r.scene_path = std::string(CROWDGAIL_SCENES_DIR) + "/eth_ucy_open.toml";
    r.demos_path = demos;
    r.out_dir = (dir / (threads == 1 ? "t1" : "t2")).string();
    r.config = cg::learn::default_config(cg::learn::Algo::MemoryGail, cg::load_scene(r.scene_path));
    r.config.total_steps = 600;
    r.config.steps_per_iter = 64;  // a block of 3 pedestrians (at most 100 steps each) per iteration
    r.config.bc_epochs = 2;
    r.config.policy_hidden = {16, 16};
    r.config.lstm_hidden = 8;
    r.config.disc_hidden = {16, 16};
    r.threads = threads;
    r.progress = false;
    const cg::learn::TrainSummary sum = cg::learn::train(r);
    CHECK(sum.env_steps >= 600);
    CHECK(sum.iterations >= 2);  // blocks, not every pedestrian each iteration
    return cg::learn::NavPolicy::load(r.out_dir + "/model.ckpt");
  };
  const cg::learn::NavPolicy a = run(1);
  const cg::learn::NavPolicy b = run(2);
  CHECK((a.net().params().array() == b.net().params().array()).all());
  std::filesystem::remove_all(dir);
}

TEST_CASE("residual actions: a zero output walks the straight line, the demos hold the expert's correction") {
  const TrajectorySet demos = slowing_walker();
  const Vec2 goal = demos.trajectories[0].goal;
  const cg::learn::DemoAgentLookup info = cg::learn::demo_agent_lookup(eth_ucy_scene(), demos);
  cg::learn::ObsSpec spec;
  spec.goal_relative = spec.goal_frame = true;
  spec.residual = true;
  const cg::learn::SequentialDemoBuffer buffer(demos, spec, info);
  CHECK(buffer.actions()(0, 0) == doctest::Approx(0.0));    // at v_pref toward the goal: nothing to correct
  CHECK(buffer.actions()(0, 10) == doctest::Approx(-0.5));  // at half of it: half the reference taken off
  CHECK(buffer.actions()(1, 10) == doctest::Approx(0.0));
  // The reference slows to stop on the goal: 0.1 m short of it at v_pref 0.5 m/s, dt 0.4 s.
  const Vec2 ref = cg::learn::residual_reference(spec, {1.9, 0}, {2.0, 0}, 0.5, kDt, {1, 0});
  CHECK(ref.x == doctest::Approx(0.5));
  spec.speed_headroom = 2.0;  // in units of the top speed
  CHECK(cg::learn::residual_reference(spec, {0, 0}, {2.0, 0}, 0.5, kDt, {1, 0}).x == doctest::Approx(0.5));
  spec.residual = false;
  CHECK(cg::learn::residual_reference(spec, {0, 0}, {2.0, 0}, 0.5, kDt, {1, 0}).x == 0.0);

  // A network whose every parameter is 0 (mean output 0) walks at v_pref straight to its goal
  // and stops on it with the residual; without it, it stands still.
  const cg::Scene scene = open_scene("open", 12.0);
  auto walk = [&](bool residual) {
    cg::learn::TrainConfig cfg = cg::learn::default_config(cg::learn::Algo::GailPpo);
    cfg.residual = residual;
    cg::learn::NavPolicy policy(cfg);
    policy.net().params().setZero();
    return run_agent0(scene, demos, policy, cg::learn::RolloutOptions::Mode::Mean, 1);
  };
  const cg::learn::LearnedPath straight = walk(true);
  CHECK(straight.reached);
  REQUIRE(straight.path.points.size() >= 3);
  CHECK(straight.path.points[1].position.x == doctest::Approx(0.5 * kDt).epsilon(1e-6));
  CHECK(straight.path.points[2].position.x == doctest::Approx(2 * 0.5 * kDt).epsilon(1e-6));
  CHECK(std::abs(straight.path.points.back().position.x - goal.x) < 0.3);
  const cg::learn::LearnedPath still = walk(false);
  CHECK_FALSE(still.reached);
  CHECK(cg::norm(still.path.points.back().position) < 1e-9);

  // In training the discriminator reads the correction as applied: clip(reference + a, 1) - reference.
  {
    cg::learn::TrainConfig cfg = cg::learn::default_config(cg::learn::Algo::GailPpo);
    cfg.residual = true;
    cg::learn::NavPolicy policy(cfg);
    policy.net().params().setZero();
    policy.net().log_std().setConstant(-1.0f);
    const cg::learn::LearnedPath p =  // sampled, recorded for training
        run_agent0(scene, demos, policy, cg::learn::RolloutOptions::Mode::Sample, 5);
    REQUIRE(p.applied.size() == p.actions.size());
    REQUIRE(p.steps >= 4);
    int clipped = 0;
    for (int k = 0; k < 4; ++k) {  // > 0.2 m from the goal: the reference is (1, 0)
      const Vec2 a{p.actions[2 * k], p.actions[2 * k + 1]};
      const Vec2 want = cg::clip_length(a + Vec2{1, 0}, 1.0) - Vec2{1, 0};
      CHECK(p.applied[2 * k] == doctest::Approx(want.x).epsilon(1e-6));
      CHECK(p.applied[2 * k + 1] == doctest::Approx(want.y).epsilon(1e-6));
      if (cg::norm(want - a) > 1e-3) ++clipped;
    }
    CHECK(clipped > 0);  // the unit disc cut some sampled corrections
  }

  // The key and the checkpoint keep it (absent when off).
  const std::filesystem::path dir = cg::test::fresh_dir("people_residual");
  cg::learn::TrainConfig cfg = cg::learn::default_config(cg::learn::Algo::MemoryGail);
  CHECK(cg::learn::to_toml(cfg).find("residual") == std::string::npos);
  cfg.residual = true;
  CHECK(cg::learn::to_toml(cfg).find("residual = true") != std::string::npos);
  cg::learn::NavPolicy(cfg).save((dir / "m.ckpt").string());
  CHECK(cg::learn::NavPolicy::load((dir / "m.ckpt").string()).spec().residual);
  std::filesystem::remove_all(dir);
}

TEST_CASE("residual steering: the correction's part along the goal direction is dropped, in the demos too") {
  cg::learn::ObsSpec spec;
  spec.goal_relative = spec.goal_frame = spec.residual = true;
  spec.residual_steer = true;
  Vec2 applied;
  const Vec2 v = cg::learn::world_action(spec, {-0.5, 0.3}, {1.0, 0.0}, {0.0, 1.0}, &applied);
  const Vec2 total = cg::clip_length({1.0, 0.3}, 1.0);  // the reference at full speed, turned
  CHECK(applied.x == doctest::Approx(total.x - 1.0));
  CHECK(applied.y == doctest::Approx(total.y));
  CHECK(v.x == doctest::Approx(-total.y));  // out of the frame whose x-axis is (0, 1)
  CHECK(v.y == doctest::Approx(total.x));
  spec.residual_steer = false;
  cg::learn::world_action(spec, {-0.5, 0.3}, {1.0, 0.0}, {1.0, 0.0}, &applied);
  CHECK(applied.x == doctest::Approx(-0.5));  // both components

  // A demo that walks at half its v_pref keeps no slowing-down in its stored correction.
  const TrajectorySet demos = slowing_walker();
  const cg::learn::DemoAgentLookup info = cg::learn::demo_agent_lookup(eth_ucy_scene(), demos);
  spec.residual_steer = true;
  const cg::learn::SequentialDemoBuffer buffer(demos, spec, info);
  CHECK(buffer.actions()(0, 10) == doctest::Approx(0.0));

  // The key needs residual and the goal frame.
  cg::learn::TrainConfig cfg = cg::learn::default_config(cg::learn::Algo::GailPpo);
  CHECK_THROWS_AS(cg::learn::apply_config_text("[obs]\nresidual_steer = true\n", "c.toml", cfg), cg::InputError);
  cg::learn::apply_config_text("[obs]\nresidual = true\nresidual_steer = true\n", "c.toml", cfg);
  CHECK(cfg.obs_spec().residual_steer);
}
