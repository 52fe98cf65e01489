// Goal-conditioned prediction on ETH/UCY windows with the true endpoint as the goal
// (learning/prediction.h): the straight-line-to-the-endpoint baseline by hand, the present
// pedestrians of a window, the rollout hooks (pre-filled history, v_pref, start time), thread
// independence, and `crowdgail eval --protocol sgan|track --model/--baseline straight_line`
// end to end on a crafted dataset with a tiny untrained policy.
#include <doctest/doctest.h>

#include "cli_util.h"

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <sys/wait.h>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include "learning/config.h"
#include "learning/policy.h"
#include "learning/prediction.h"
#include "learning/rollout.h"
#include "sim/eval/eth_ucy.h"
#include "sim/scene.h"
#include "sim/trajectory.h"
#include "temp_dir.h"

namespace fs = std::filesystem;
using namespace cg;
using namespace cg::learn;

using cg::test::run_cli;
using cg::test::slurp;

namespace {

TrainConfig tiny_config(Algo algo) {
  TrainConfig c = default_config(algo);
  c.policy_hidden = {16, 16};
  c.lstm_hidden = 8;
  c.disc_hidden = {16, 16};
  return c;
}

/// A crafted scene file, 0.4 s (10 frame ids) per row block:
///   ped 1: frames 0..230, walks +x at 1 m/s along y = 0, from x = 0;
///   ped 2: frames 0..230, walks -x at 0.8 m/s along y = 1.5, from x = 12, drifting +y;
///   ped 3: frames 50..150, walks +y at x = 4 (a partial track: a replayed neighbour only);
///   ped 4: frames 0..300, stands at (6, -2) with 1 cm jitter.
std::string crafted_file() {
  std::string text;
  auto row = [&](int frame, int ped, double x, double y) {
    std::ostringstream s;
    s.precision(17);
    s << frame << "\t" << ped << ".0\t" << x << "\t" << y << "\n";
    text += s.str();
  };
  for (int k = 0; k <= 30; ++k) {
    const int f = 10 * k;
    if (k <= 23) row(f, 1, 0.4 * k, 0.0);
    if (k <= 23) row(f, 2, 12.0 - 0.32 * k, 1.5 + 0.02 * k);
    if (k >= 5 && k <= 15) row(f, 3, 4.0, -3.0 + 0.4 * (k - 5));
    row(f, 4, 6.0 + 0.01 * (k % 2), -2.0);
  }
  return text;
}

EthUcyFile crafted() { return parse_eth_ucy(crafted_file(), "crafted.txt"); }

/// A track of 20 points: 8 observed along +x at 0.4 m per step, then 12 future ones ending at `end`.
SganTrack observed_then(Vec2 end) {
  SganTrack t;
  for (int k = 0; k < 8; ++k) t.positions.push_back({0.4 * k, 0.0});
  const Vec2 last = t.positions.back();
  for (int k = 1; k <= 12; ++k) t.positions.push_back(last + (end - last) * (k / 12.0));
  return t;
}

}  // namespace

TEST_CASE("straight line to the true endpoint, by hand") {
  // Observed 0.4 m per 0.4 s: 1 m/s. Endpoint 5 m away along (0.6, 0.8) from x_7 = (2.8, 0).
  const SganTrack t = observed_then({2.8 + 3.0, 4.0});
  CHECK(observed_speed(t, 8) == doctest::Approx(1.0));
  CHECK(true_endpoint(t, 8, 12).x == doctest::Approx(5.8));
  const auto p = straight_line_prediction(t, 8, 12, 1.0);
  REQUIRE(p.size() == 12);
  CHECK(p[0].x == doctest::Approx(2.8 + 0.4 * 0.6));  // 0.4 m along the unit direction
  CHECK(p[0].y == doctest::Approx(0.4 * 0.8));
  CHECK(p[11].x == doctest::Approx(2.8 + 4.8 * 0.6));  // 4.8 m < 5 m: not there yet
  CHECK(p[11].y == doctest::Approx(4.8 * 0.8));
  // The future is the same line at 5/12 m per step: errors |0.4 k - 5 k / 12| = k / 60 m.
  const auto e = prediction_errors(p, t, 8, 12);
  CHECK(e.fde == doctest::Approx(12.0 / 60.0));
  CHECK(e.ade == doctest::Approx((12.0 * 13.0 / 2.0) / 60.0 / 12.0));
  // Fast enough to arrive: it stops on the endpoint (2 m/s, 0.8 m per step, 5 m: from k = 7).
  const auto q = straight_line_prediction(t, 8, 12, 2.0);
  CHECK(q[5].x == doctest::Approx(2.8 + 4.8 * 0.6));
  for (int k = 6; k < 12; ++k) {
    CHECK(q[static_cast<size_t>(k)].x == doctest::Approx(5.8));
    CHECK(q[static_cast<size_t>(k)].y == doctest::Approx(4.0));
  }
  // A standing pedestrian walks at the clamp's minimum; a jittery sprint is capped.
  SganTrack still = observed_then({2.8, 1.0});
  for (int k = 0; k < 8; ++k) still.positions[static_cast<size_t>(k)] = {2.8, 0.0};
  const PredictionSpeed speed;  // [0.2, 3.5] m/s
  CHECK(observed_speed(still, 8) == 0.0);
  CHECK(speed.of(still, 8) == doctest::Approx(0.2));
  CHECK(speed.of(t, 8) == doctest::Approx(1.0));
  SganTrack sprint = t;
  for (int k = 0; k < 8; ++k) sprint.positions[static_cast<size_t>(k)] = {2.0 * k, 0.0};  // 5 m/s
  CHECK(speed.of(sprint, 8) == doctest::Approx(3.5));
  const auto s = straight_line_prediction(still, 8, 12, speed.of(still, 8));
  CHECK(s[0].y == doctest::Approx(0.08));  // 0.2 m/s for 0.4 s, straight up
  CHECK(s[11].y == doctest::Approx(0.96));
  // A masked (track-protocol) window: the endpoint is the last point that exists.
  SganTrack short_track = t;
  short_track.positions.resize(11);  // 3 future steps
  CHECK(true_endpoint(short_track, 8, 12).x == doctest::Approx(short_track.positions[10].x));
}

TEST_CASE("pedestrians present at the last observed frame") {
  const EthUcyFile f = crafted();
  auto w = sgan_windows(f);
  REQUIRE(!w.empty());
  add_present_pedestrians(f, w, 7);
  // Window 0 (frames 0..190): at frame 70 peds 1, 2, 3 (entered at 50) and 4 are there.
  CHECK(w[0].present_from == 7);
  REQUIRE(w[0].present.size() == 4);
  CHECK(w[0].present[2].ped == 3.0);
  CHECK(w[0].present[2].positions.size() == 9);  // frames 70..150, then its track ends
  CHECK(w[0].present[2].positions[0].y == doctest::Approx(-2.2));
  CHECK(w[0].present[0].positions.size() == 13);  // 70..190
  CHECK(w[0].present[0].positions[0].x == doctest::Approx(2.8));
  // Windows start 0..4 (peds 1, 2 and 4 fully present); later ones hold only ped 4 in full.
  CHECK(w.size() == 5);
  CHECK(w[4].present.size() == 4);               // frame 110: ped 3 still there
  CHECK(w[4].present[2].positions.size() == 5);  // 110..150
  CHECK_THROWS_AS(add_present_pedestrians(f, w, 25), std::invalid_argument);
}

TEST_CASE("rollout hooks: a pre-filled history changes what a recurrent policy sees; v_pref bounds the speed") {
  const NavPolicy policy0(tiny_config(Algo::MemoryGail));
  NavPolicy policy = policy0;
  Scene scene;
  scene.time_step = 0.4;
  scene.time_limit = 4.8;
  TrajectorySet set;
  AgentTrajectory a;
  a.agent = 0;
  a.goal = {8.0, 0.0};
  a.points.push_back({0, 0.0, {2.8, 0.0}, {}});
  set.trajectories.push_back(a);
  RolloutOptions ro;
  ro.record_training = false;
  ro.mode = RolloutOptions::Mode::Mean;
  RolloutTask plain;
  plain.learned = {0};
  RolloutTask with_history = plain;  // only the history differs
  with_history.history.resize(1);
  for (int k = 0; k < 7; ++k) with_history.history[0].push_back({0.4 * (k - 7), {0.4 * k, 0.0}});
  RolloutTask slow = with_history;
  slow.v_pref = {0.5};
  slow.start_time = 2.8;
  nn::Rng rng(1);
  const auto r0 = run_task(scene, set, plain, policy, ro, rng);
  const auto r1 = run_task(scene, set, with_history, policy, ro, rng);
  const auto r2 = run_task(scene, set, slow, policy, ro, rng);
  REQUIRE(r0.paths.size() == 1);
  REQUIRE(r1.paths.size() == 1);
  const auto& p0 = r0.paths[0].path.points;
  const auto& p1 = r1.paths[0].path.points;
  const auto& p2 = r2.paths[0].path.points;
  REQUIRE(p1.size() >= 2);
  CHECK(p0[1].position.x != p1[1].position.x);  // the history is in the observation window
  CHECK(p2[1].position.x != p1[1].position.x);
  for (size_t k = 1; k < p2.size(); ++k)
    CHECK(norm(p2[k].position - p2[k - 1].position) <= 0.5 * 0.4 + 1e-4);  // v_pref 0.5 m/s
  // The default task is unchanged: the same result as before the hooks existed (step times from 0).
  CHECK(p0[1].t == doctest::Approx(0.4));
}

TEST_CASE("policy prediction: deterministic, seeded samples, identical whatever the thread count") {
  const EthUcyFile f = crafted();
  auto sgan = sgan_windows(f);
  add_present_pedestrians(f, sgan, 7);
  auto track = track_windows(f);
  add_present_pedestrians(f, track, 7);
  const NavPolicy policy(tiny_config(Algo::MemoryGail));
  PredictionOptions o;
  const SganSceneResult mean = evaluate_policy_prediction(sgan, policy, o, "c");
  CHECK(mean.windows == 5);
  CHECK(mean.trajectories == 15);
  CHECK(std::isfinite(mean.ade));
  CHECK(mean.ade == evaluate_policy_prediction(sgan, policy, o, "c").ade);
  o.samples = 4;
  o.seed = 3;
  for (auto* windows : {&sgan, &track}) {
    o.threads = 1;
    const SganSceneResult one = evaluate_policy_prediction(*windows, policy, o, "c");
    o.threads = 3;
    const SganSceneResult three = evaluate_policy_prediction(*windows, policy, o, "c");
    CHECK(one.ade == three.ade);  // bit-identical
    CHECK(one.fde == three.fde);
    CHECK(one.fde_independent_min == three.fde_independent_min);
  }
  // Samples move the prediction; best-of-K is no worse than one sample of the same stream.
  o.threads = 2;
  const SganSceneResult k4 = evaluate_policy_prediction(sgan, policy, o, "c");
  o.seed = 4;
  CHECK(evaluate_policy_prediction(sgan, policy, o, "c").ade != k4.ade);
  CHECK(k4.ade != mean.ade);
  // Every prediction starts from x_{obs-1} and moves at most v_pref per second.
  NavPolicy local = policy;
  o.samples = 1;
  const auto preds = predict_window(sgan[0], local, o, 0);
  REQUIRE(preds.size() == sgan[0].tracks.size());
  for (size_t i = 0; i < preds.size(); ++i) {
    const SganTrack& t = sgan[0].tracks[i];
    REQUIRE(preds[i].size() == 1);
    REQUIRE(preds[i][0].size() == 12);
    const double v = o.speed.of(t, 8);
    CHECK(norm(preds[i][0][0] - t.positions[7]) <= v * 0.4 + 1e-4);
  }
}

TEST_CASE("crowdgail eval --protocol sgan|track --model and --baseline straight_line end to end") {
  const fs::path dir = cg::test::scratch_path("prediction");
  fs::remove_all(dir);
  fs::create_directories(dir / "ds" / "a" / "test");
  fs::create_directories(dir / "model");
  std::ofstream(dir / "ds" / "a" / "test" / "crafted.txt") << crafted_file();
  NavPolicy(tiny_config(Algo::CrowdGail)).save((dir / "model" / "model.ckpt").string());
  const std::string ds = (dir / "ds").string(), log = (dir / "log.txt").string(), model = (dir / "model").string();
  const std::string j1 = (dir / "1.json").string(), j2 = (dir / "2.json").string();

  REQUIRE(run_cli("eval --protocol sgan --dataset " + ds + " --model " + model + " --json " + j1, log) == 0);
  CHECK(slurp(log).find("TRUE ENDPOINT") != std::string::npos);
  auto j = nlohmann::json::parse(slurp(j1));
  CHECK(j["protocol"] == "sgan");
  CHECK(j["method"] == "crowdgail");
  CHECK(j["goal"] == "true_endpoint");
  CHECK(j["samples"] == 1);
  CHECK(j["windows"] == 5);
  CHECK(j["trajectories"] == 15);
  REQUIRE(j["scenes"].size() == 1);
  CHECK(j["scenes"][0]["scene"] == "a");
  {  // the CLI reports what the library computes
    const EthUcyFile f = read_eth_ucy((dir / "ds" / "a" / "test" / "crafted.txt").string());
    auto w = sgan_windows(f);
    add_present_pedestrians(f, w, 7);
    const auto direct = evaluate_policy_prediction(w, NavPolicy::load(model + "/model.ckpt"), {}, "a");
    CHECK(j["ade"].get<double>() == doctest::Approx(direct.ade));
  }

  // Sampled rollouts on the track protocol: 1 and 2 threads write the same bytes.
  const std::string sampled = "eval --protocol track --dataset " + ds + " --model " + model + " --samples 3 --seed 9";
  REQUIRE(run_cli(sampled + " --threads 1 --json " + j1, log) == 0);
  REQUIRE(run_cli(sampled + " --threads 2 --json " + j2, log) == 0);
  CHECK(slurp(j1) == slurp(j2));
  j = nlohmann::json::parse(slurp(j1));
  CHECK(j["best_rule"] == "independent");
  CHECK(j["goal"] == "true_endpoint");
  CHECK(j["action"] == "sampled");
  CHECK_FALSE(j.contains("angle_std_deg"));

  // The straight line: same shape, labelled; and the CVM is not.
  REQUIRE(run_cli("eval --protocol sgan --dataset " + ds + " --baseline straight_line --json " + j1, log) == 0);
  j = nlohmann::json::parse(slurp(j1));
  CHECK(j["method"] == "straight_line");
  CHECK(j["goal"] == "true_endpoint");
  CHECK(j["windows"] == 5);
  REQUIRE(run_cli("eval --protocol sgan --dataset " + ds + " --baseline constant_velocity --json " + j1, log) == 0);
  CHECK_FALSE(nlohmann::json::parse(slurp(j1)).contains("goal"));

  // Bad flag combinations: exit 2, a message naming the flag, nothing written.
  const std::string none = (dir / "none.json").string();
  CHECK(run_cli("eval --protocol sgan --dataset " + ds + " --model " + model + " --rollouts 3 --json " + none, log) ==
        2);
  CHECK(slurp(log).find("--rollouts") != std::string::npos);
  CHECK(slurp(log).find("--samples") != std::string::npos);
  CHECK(run_cli("eval --protocol sgan --dataset " + ds + " --baseline straight_line --samples 5 --json " + none, log) ==
        2);
  CHECK(slurp(log).find("deterministic") != std::string::npos);
  CHECK(run_cli("eval --protocol sgan --dataset " + ds + " --model " + model + " --joint --json " + none, log) == 2);
  CHECK(run_cli("eval --protocol sgan --dataset " + ds + " --baseline orca --json " + none, log) == 2);
  CHECK(slurp(log).find("straight_line") != std::string::npos);
  CHECK(run_cli("eval --protocol sgan --dataset " + ds + " --model " + model + " --radius 0 --json " + none, log) == 2);
  CHECK_FALSE(fs::exists(none));
  fs::remove_all(dir);
}
