// The goal protocol (sim/eval/goal_protocol.h) on a tiny hand-made dataset with known answers,
// calibration improving its objective, the parameter file, and the CLI end to end.
#include <doctest/doctest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include <nlohmann/json.hpp>

#include "temp_dir.h"
#include "sim/eval/goal_protocol.h"
#include "sim/util/atomic_file.h"
#include "sim/util/errors.h"

namespace fs = std::filesystem;

namespace {

using cg::test::fresh_dir;

/// Rows `frame ped x y` of a pedestrian walking from `from` at `v` m/s from frame `f0`, `n`
/// annotations 0.4 s apart, then (if n2 > 0) n2 more at `v2` m/s.
std::string walk(int ped, int f0, int n, double x0, double y0, double vx, double vy, int n2 = 0, double v2x = 0,
                 double v2y = 0) {
  std::string s;
  double x = x0, y = y0;
  for (int k = 0; k < n + n2; ++k) {
    if (k > 0) {
      x += 0.4 * (k < n ? vx : v2x);
      y += 0.4 * (k < n ? vy : v2y);
    }
    s += std::to_string(f0 + 10 * k) + "\t" + std::to_string(ped) + "\t" + std::to_string(x) + "\t" +
         std::to_string(y) + "\n";
  }
  return s;
}

/// A: along y = 0 at 1 m/s, 20 annotations (frames 0..190): evaluated.
/// B: alongside at y = 0.7 (0.1 m between the two bodies of radius 0.3): evaluated.
/// C: stands at (5.2, 0) on A's path, but only from frame 300 to 400, after A has passed it
///    there at frame 130: 11 annotations, not evaluated, and (lifetimes) never in A's way.
/// D: 19 annotations: too short to be evaluated.
std::string tiny_recording() {
  return walk(1, 0, 20, 0.0, 0.0, 1.0, 0.0) + walk(2, 0, 20, 0.0, 0.7, 1.0, 0.0) +
         walk(3, 300, 11, 5.2, 0.0, 0.0, 0.0) + walk(4, 0, 19, 20.0, 20.0, 0.0, 1.0);
}

void write(const fs::path& p, const std::string& text) {
  fs::create_directories(p.parent_path());
  std::ofstream(p) << text;
}

}  // namespace

TEST_CASE("goal protocol on a hand-made recording: the known answers") {
  const fs::path dir = fresh_dir("goal_tiny");
  write(dir / "test" / "tiny.txt", tiny_recording());
  const cg::GoalProtocolOptions protocol;
  const auto cases = cg::load_goal_cases((dir / "test").string(), protocol);
  REQUIRE(cases.size() == 2);  // A and B; C and D are too short
  CHECK(cases[0].agent == 0);
  CHECK(cases[0].start_step == 7);
  CHECK(cases[0].v_pref == doctest::Approx(1.0));  // from the observed steps
  CHECK(cases[0].goal.x == doctest::Approx(7.6));
  CHECK(cases[0].max_steps == 29 - 7);  // ceil(1.5 x 19 steps) from the first point
  const cg::Scene scene = cg::goal_scene();
  for (const std::string rule : {"straight_line", "constant_velocity", "orca"}) {
    CAPTURE(rule);
    // ORCA's preferred velocity is (goal - x) clipped to v_pref: it slows over the last 0.4 m
    // and arrives (within its radius) 0.29 m short of the goal, one step late at most.
    const bool orca = rule == "orca";
    std::vector<cg::AgentTrajectory> rollouts;
    const auto items = cg::evaluate_goal_rule(scene, cases, rule, 2, &rollouts);
    REQUIRE(items.size() == 2);
    for (const cg::GoalMetrics& m : items) {
      // Walking straight at the observed 1 m/s to the true end is the truth itself.
      CHECK(m.ade < (orca ? 0.05 : 1e-4));
      CHECK(m.fde < (orca ? 0.3 : 1e-4));
      CHECK(m.arrived);
      CHECK(std::abs(m.arrival_time_error) < (orca ? 0.41 : 1e-9));  // both arrive 12 steps after x_7
      CHECK(m.speed_mean == doctest::Approx(1.0).epsilon(orca ? 0.07 : 1e-4));
      CHECK(m.real_speed_mean == doctest::Approx(1.0).epsilon(1e-4));
      CHECK(m.path_length_ratio == doctest::Approx(1.0).epsilon(orca ? 0.07 : 1e-4));
      CHECK(m.real_closest_approach == doctest::Approx(0.1).epsilon(1e-4));  // 0.7 - 2 x 0.3
      CHECK(m.closest_approach == doctest::Approx(0.1).epsilon(1e-3));
      CHECK_FALSE(m.contact);
      CHECK_FALSE(m.real_contact);
    }
    // The rollout file: observed rows (the truth) from the first step, then simulated ones.
    const cg::AgentTrajectory rows = cg::goal_rollout_rows(cases[0], rollouts[0], 0.4);
    CHECK(rows.points.front().step == 0);
    CHECK(rows.points.back().step == 19);
    CHECK(rows.points[5].position.x == doctest::Approx(2.0));
    const cg::GoalSceneSummary s = cg::summarize_goal(items, "tiny");
    CHECK(s.pedestrians == 2);
    CHECK(s.arrival_rate == 1.0);
    CHECK(s.contact_rate == 0.0);
    CHECK(s.real_contact_rate == 0.0);
    CHECK(s.closest_approach_w1 < 1e-3);
  }
  fs::remove_all(dir);
}

TEST_CASE("goal protocol: a pedestrian standing at its goal arrives at once, 4.8 s early") {
  const fs::path dir = fresh_dir("goal_stand");
  write(dir / "test" / "stand.txt", walk(1, 0, 20, 3.0, 3.0, 0.0, 0.0));
  const auto cases = cg::load_goal_cases((dir / "test").string(), {});
  REQUIRE(cases.size() == 1);
  CHECK(cases[0].v_pref == doctest::Approx(0.2));  // the observed 0 m/s, clamped
  const auto items = cg::evaluate_goal_rule(cg::goal_scene(), cases, "straight_line", 1);
  CHECK(items[0].ade < 1e-6);
  CHECK(items[0].arrived);
  CHECK(items[0].arrival_time_error == doctest::Approx(-12 * 0.4));
  CHECK(std::isinf(items[0].closest_approach));  // nobody else
  fs::remove_all(dir);
}

TEST_CASE("wasserstein1: the area between two empirical CDFs") {
  CHECK(cg::wasserstein1({0.0, 1.0}, {0.0, 1.0}) == doctest::Approx(0.0));
  CHECK(cg::wasserstein1({0.0}, {2.0}) == doctest::Approx(2.0));
  CHECK(cg::wasserstein1({0.0, 1.0}, {1.0, 2.0}) == doctest::Approx(1.0));
  CHECK(cg::wasserstein1({0.0, 2.0}, {1.0}) == doctest::Approx(1.0));
  CHECK(std::isnan(cg::wasserstein1({}, {1.0})));
}

TEST_CASE("calibration lowers its train objective and picks on val; the parameter file round-trips") {
  // People who walk 1 m/s while observed and 0.8 m/s after: a speed scale of 0.8 fits them.
  const fs::path dir = fresh_dir("goal_calibrate");
  std::string slow;
  for (int p = 0; p < 4; ++p) slow += walk(p + 1, 0, 8, 0.0, 3.0 * p, 1.0, 0.0, 12, 0.8, 0.0);
  write(dir / "train" / "a.txt", slow);
  write(dir / "val" / "a.txt", slow);
  const auto train = cg::load_goal_cases((dir / "train").string(), {});
  const auto val = cg::load_goal_cases((dir / "val").string(), {});
  REQUIRE(train.size() == 4);
  cg::CalibrationOptions co;
  co.threads = 2;
  const cg::CalibrationResult r = cg::calibrate_rule("orca", train, val, co);
  REQUIRE(r.candidates.size() >= 2);
  CHECK(r.candidates.back().train_ade < r.candidates.front().train_ade);  // the objective improved
  for (std::size_t i = 1; i < r.candidates.size(); ++i)
    CHECK(r.candidates[i].train_ade < r.candidates[i - 1].train_ade);
  CHECK(r.best.speed_scale == doctest::Approx(0.8));
  CHECK(r.candidates[static_cast<std::size_t>(r.chosen)].val_ade < r.candidates.front().val_ade);
  CHECK(r.candidates[static_cast<std::size_t>(r.chosen)].val_ade < 0.05);  // ORCA's slow last step

  const std::string text = cg::format_rule_params(r.best, "a comment\nover two lines");
  const cg::RuleParams back = cg::parse_rule_params(text, "P.toml");
  CHECK(back.baseline == "orca");
  CHECK(back.speed_scale == r.best.speed_scale);
  CHECK(back.orca.time_horizon == r.best.orca.time_horizon);
  CHECK(back.orca.radius_margin == r.best.orca.radius_margin);
  try {
    cg::parse_rule_params("baseline = \"orca\"\n[orca]\ntime_horizon = -1\n", "P.toml");
    FAIL("no error");
  } catch (const cg::InputError& e) {
    CHECK(std::string(e.what()).starts_with("P.toml:3:"));
  }
  CHECK_THROWS_AS(cg::parse_rule_params("baseline = \"orca\"\nhorizon = 2\n", "P.toml"), cg::InputError);
  CHECK_THROWS_AS(cg::parse_rule_params("speed_scale = 1\n", "P.toml"), cg::InputError);
  fs::remove_all(dir);
}

TEST_CASE("crowdgail eval --protocol goal and crowdgail calibrate end to end") {
  const fs::path dir = fresh_dir("goal_cli");
  write(dir / "tiny" / "test" / "tiny.txt", tiny_recording());
  std::string slow;
  for (int p = 0; p < 3; ++p) slow += walk(p + 1, 0, 8, 0.0, 3.0 * p, 1.0, 0.0, 12, 0.8, 0.0);
  write(dir / "tiny" / "train" / "a.txt", slow);
  write(dir / "tiny" / "val" / "a.txt", slow);
  const std::string bin = CROWDGAIL_BIN;
  const std::string ds = (dir / "tiny").string();
  const std::string p = (dir / "P.toml").string(), json = (dir / "m.json").string(), out = (dir / "r.csv").string();
  REQUIRE(std::system((bin + " calibrate --baseline orca --dataset " + ds + " --out " + p + " > /dev/null").c_str()) ==
          0);
  REQUIRE(std::system((bin + " eval --protocol goal --dataset " + ds + " --baseline orca --params " + p + " --out " +
                       out + " --json " + json + " > /dev/null")
                          .c_str()) == 0);
  const auto j = nlohmann::json::parse(cg::read_file(json));
  CHECK(j["protocol"] == "goal");
  CHECK(j["goal"].get<std::string>().starts_with("privileged"));
  CHECK(j["scenes"][0]["pedestrians"] == 2);
  CHECK(j["speed_scale"].get<double>() == doctest::Approx(0.8));  // fitted to the slow walkers
  // ...who are not the test's: at 0.8 x 1 m/s it falls 0.2 m behind per second.
  CHECK(j["scenes"][0]["ade"]["mean"].get<double>() > 0.3);
  CHECK(fs::exists(out));
  // --split val scores the val split (model selection): its 3 slow walkers.
  REQUIRE(std::system((bin + " eval --protocol goal --dataset " + ds + " --split val --baseline straight_line --json " +
                       json + " > /dev/null")
                          .c_str()) == 0);
  const auto v = nlohmann::json::parse(cg::read_file(json));
  CHECK(v["split"] == "val");
  CHECK(v["scenes"][0]["pedestrians"] == 3);
  CHECK(std::system((bin + " eval --protocol sgan --dataset " + ds + " --split val --baseline constant_velocity" +
                     " > /dev/null 2>&1")
                        .c_str()) == 2 * 256);
  // Bad input: exit 2 and no output.
  fs::remove(json);
  CHECK(std::system((bin + " eval --protocol goal --dataset " + ds + " --baseline straight_line --params " + p +
                     " --json " + json + " > /dev/null 2>&1")
                        .c_str()) == 2 * 256);
  CHECK_FALSE(fs::exists(json));
  fs::remove_all(dir);
}
