// ETH/UCY: reader errors, the importer on a crafted file, Social-GAN's and Schöller et al.'s
// windowing rules on crafted files, the constant-velocity predictors and their masked errors,
// `crowdgail eval --protocol track` on a crafted dataset, and the window/trajectory counts of
// the real test splits against assets/eth_ucy/SOURCE.md.
#include <doctest/doctest.h>

#include "cli_util.h"

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

#include <sys/wait.h>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include "sim/eval/eth_ucy.h"
#include "sim/trajectory.h"
#include "sim/util/atomic_file.h"
#include "sim/util/errors.h"
#include "temp_dir.h"

namespace fs = std::filesystem;

using cg::test::run_cli;
using cg::test::slurp;

namespace {
const std::string kData = std::string(CROWDGAIL_TESTS_DIR) + "/data/eth_ucy/";
const std::string kShipped = std::string(CROWDGAIL_ASSETS_DIR) + "/eth_ucy/";

std::string error_of(const std::string& file) {
  try {
    cg::read_eth_ucy(kData + file);
  } catch (const cg::InputError& e) {
    return e.what();
  }
  return "";
}

/// A file of one pedestrian walking +x at 0.4 m per 0.4 s step for `points` annotations.
std::string straight_track(int points) {
  std::string text;
  for (int k = 0; k < points; ++k) text += std::to_string(10 * k) + "\t1.0\t" + std::to_string(0.4 * k) + "\t0.0\n";
  return text;
}

std::string import_error_of(const std::string& file) {
  try {
    cg::import_eth_ucy({cg::read_eth_ucy(kData + file)}, {});
  } catch (const cg::InputError& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST_CASE("reader: rows in file order, blank lines skipped") {
  const auto f = cg::read_eth_ucy(kData + "small.txt");
  REQUIRE(f.rows.size() == 9);
  CHECK(f.rows[0].frame == 0);
  CHECK(f.rows[1].ped == 2);
  CHECK(f.rows[1].position == cg::Vec2{5.0, 5.0});
  CHECK(f.rows[6].line == 8);  // line 7 is blank
}

TEST_CASE("reader: FILE:LINE:COLUMN errors") {
  CHECK(error_of("bad_number.txt") == kData + "bad_number.txt:2:12: y 'abc' is not a number; "
                                              "each line is `frame_id ped_id x y` in decimal numbers");
  CHECK(error_of("bad_fields.txt").starts_with(kData + "bad_fields.txt:2:"));
  CHECK(error_of("bad_fields.txt").find("expected 4 fields, found 3") != std::string::npos);
  CHECK(error_of("duplicate.txt").starts_with(kData + "duplicate.txt:3:3: pedestrian 1 appears twice in frame 0"));
  CHECK(import_error_of("gap.txt").starts_with(kData + "gap.txt:3:1: pedestrian 1 goes from frame 10"));
  CHECK_THROWS_AS(cg::parse_eth_ucy("0\t1\tnan\t0\n", "x.txt"), cg::InputError);
  CHECK_THROWS_AS(cg::read_eth_ucy(kData + "missing.txt"), cg::InputError);
  CHECK_THROWS_AS(cg::eth_ucy_files(kData + "missing_folder"), cg::InputError);
}

TEST_CASE("reader: ids and coordinates beyond the limits are refused at their field") {
  const auto parse_error = [](const std::string& text) {
    try {
      cg::parse_eth_ucy(text, "x.txt");
    } catch (const cg::InputError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  CHECK(parse_error("0 1 0 0\n1e300 2 1 1\n") ==
        "x.txt:2:1: frame_id '1e300' is out of range; allowed: -1e+09 to 1e+09");
  CHECK(parse_error("10\t-2e9\t0\t0\n") == "x.txt:1:4: ped_id '-2e9' is out of range; allowed: -1e+09 to 1e+09");
  CHECK(parse_error("10 1 0 1e7\n") == "x.txt:1:8: y '1e7' is out of range; allowed: -1e+06 to 1e+06");
  CHECK(parse_error("1000000000 1 -1e6 1e6\n") == "");
}

TEST_CASE("importer: one episode per file") {
  const auto r = cg::import_eth_ucy({cg::read_eth_ucy(kData + "small.txt")}, {});
  REQUIRE(r.episodes.size() == 1);
  CHECK(r.episodes[0].agents == 3);
  CHECK(r.episodes[0].first_frame == 0);
  CHECK(r.episodes[0].last_frame == 40);
  const auto& tr = r.set.trajectories;
  REQUIRE(tr.size() == 3);
  // ped 1 -> agent 0: four points, steps 0..3, 0.4 s apart
  CHECK(tr[0].agent == 0);
  REQUIRE(tr[0].points.size() == 4);
  CHECK(tr[0].points[3].step == 3);
  CHECK(tr[0].points[3].t == doctest::Approx(1.2));
  CHECK(tr[0].goal == cg::Vec2{1.2, 0.3});
  CHECK(tr[0].radius == 0.3);
  // v_0 is the first observed displacement / 0.4 s, v_k the backward difference.
  CHECK(tr[0].points[0].velocity.x == doctest::Approx(1.0));
  CHECK(tr[0].points[1].velocity.x == doctest::Approx(1.0));
  CHECK(tr[0].points[3].velocity.x == doctest::Approx(1.0));
  CHECK(tr[0].points[3].velocity.y == doctest::Approx(0.75));
  // ped 2 -> agent 1 walks down at 1 m/s
  CHECK(tr[1].points[2].velocity.y == doctest::Approx(-1.0));
  // ped 3 -> agent 2 enters at frame 30 = step 3
  CHECK(tr[2].points.front().step == 3);
  CHECK(tr[2].points.back().step == 4);
  CHECK(tr[2].goal == cg::Vec2{1.0, 1.4});
}

TEST_CASE("importer: time windows cut tracks and renumber steps") {
  cg::ImportOptions o;
  o.window = 1.0;  // s: frames 0..20 (t < 1 s) and frames 30..40 (1 s <= t < 2 s)
  o.radius = 0.25;
  const auto r = cg::import_eth_ucy({cg::read_eth_ucy(kData + "small.txt")}, o, 7);
  REQUIRE(r.episodes.size() == 2);
  CHECK(r.episodes[0].episode == 7);
  CHECK(r.episodes[0].agents == 2);  // peds 1 and 2, 3 points each
  CHECK(r.episodes[1].episode == 8);
  CHECK(r.episodes[1].agents == 1);  // ped 1's lone point at frame 30 is dropped; ped 3 stays
  const auto& tr = r.set.trajectories;
  REQUIRE(tr.size() == 3);
  CHECK(tr[0].goal == cg::Vec2{0.8, 0.0});  // goal = last position inside the window
  CHECK(tr[2].episode == 8);
  CHECK(tr[2].points.front().step == 0);
  CHECK(tr[2].points.front().t == 0.0);
  CHECK(tr[2].radius == 0.25);
}

TEST_CASE("Social-GAN windowing rule on a crafted file") {
  // Distinct frames 0 10 20 30 40 200 210; windows of 3 (obs 2 + pred 1); a window is kept
  // when > 1 pedestrian has a row in each of its frames. See the comment per window.
  cg::SganOptions o;
  o.obs_len = 2;
  o.pred_len = 1;
  const auto w = cg::sgan_windows(cg::read_eth_ucy(kData + "windows.txt"), o);
  REQUIRE(w.size() == 3);
  // start 0 (0,10,20): only ped 1 is full -> dropped.
  CHECK(w[0].start == 1);  // 10,20,30: peds 1, 2
  REQUIRE(w[0].tracks.size() == 2);
  CHECK(w[0].tracks[0].ped == 1);
  CHECK(w[0].tracks[1].ped == 2);
  CHECK(w[0].tracks[1].positions[2] == cg::Vec2{0.8, 2.0});
  CHECK(w[1].start == 2);  // 20,30,40: peds 1, 3 (2 left at 30, 4 entered at 30)
  CHECK(w[1].tracks[0].ped == 1);
  CHECK(w[1].tracks[1].ped == 3);
  // start 3 (30,40,200): nobody full -> dropped.
  CHECK(w[2].start == 4);  // 40,200,210: peds 5, 6, across the frame-id jump like Social GAN
  CHECK(w[2].frames == std::vector<double>{40, 200, 210});
  CHECK(w[2].tracks.size() == 2);
  o.min_ped = 0;  // keep windows with one full pedestrian too: start 0 joins
  CHECK(cg::sgan_windows(cg::read_eth_ucy(kData + "windows.txt"), o).size() == 4);
}

TEST_CASE("Schöller's per-track windowing rules on a crafted file") {
  // tracks.txt: ped 1 has 9 points (frames 0..80), ped 2 10 (20..110), ped 3 15 (40..180),
  // ped 4 25 (0..240); 25 distinct frames 0, 10, ..., 240, so a frame's index is frame / 10.
  const auto file = cg::read_eth_ucy(kData + "tracks.txt");
  /// Checks the windows of one pedestrian: starts 0..count-1, min(20, L - i) points each.
  auto check_slides = [](const std::vector<cg::SganWindow>& w, std::size_t first, int count, double ped,
                         int first_frame_index, int length) {
    for (int i = 0; i < count; ++i) {
      CAPTURE(ped);
      CAPTURE(i);
      const auto& x = w.at(first + i);
      REQUIRE(x.tracks.size() == 1);
      CHECK(x.tracks[0].ped == ped);
      CHECK(x.start == first_frame_index + i);
      const int points = std::min(20, length - i);
      CHECK(x.tracks[0].positions.size() == static_cast<std::size_t>(points));
      CHECK(x.frames.size() == static_cast<std::size_t>(points));
      CHECK(cg::future_steps(x.tracks[0], 8, 12) == std::min(12, points - 8));  // the mask's length
    }
  };

  SUBCASE("fixed slicing (their current code): every track slides, windows of >= 10 points") {
    const auto w = cg::track_windows(file);
    // 9 < 10: nothing; 10: 1 window; 15: 6 (starts 0..5); 25: 16 (starts 0..15).
    REQUIRE(w.size() == 23);
    check_slides(w, 0, 1, 2, 2, 10);
    check_slides(w, 1, 6, 3, 4, 15);
    check_slides(w, 7, 16, 4, 0, 25);
    CHECK(cg::future_steps(w[0].tracks[0], 8, 12) == 2);  // 2 of 12 future steps exist
    CHECK(w.back().frames == std::vector<double>{150, 160, 170, 180, 190, 200, 210, 220, 230, 240});
    for (int i : {0, 5, 13, 15}) {  // ped 4's window at start i begins at its point i
      CHECK(w[7 + i].tracks[0].positions.front().x == doctest::Approx(0.4 * i));
      CHECK(w[7 + i].tracks[0].positions.front().y == doctest::Approx(i > 12 ? 4 + 0.3 * (i - 12) : 4.0));
    }
    CHECK(cg::track_windows(cg::parse_eth_ucy(straight_track(20), "t.txt")).size() == 11);
    CHECK(cg::track_windows(cg::parse_eth_ucy(straight_track(21), "t.txt")).size() == 12);
  }
  SUBCASE("initial slicing (their first commit): short tracks whole, windows of > 10 points") {
    cg::TrackWindowOptions o;
    o.slicing = cg::TrackSlicing::Initial;
    const auto w = cg::track_windows(file, o);
    // 9 < 10: nothing; 10 and 15 <= 20: the track itself; 25 > 20: 15 (starts 0..14; a start
    // of 15 leaves 10 points: not MORE than 10).
    REQUIRE(w.size() == 17);
    check_slides(w, 0, 1, 2, 2, 10);
    check_slides(w, 1, 1, 3, 4, 15);
    check_slides(w, 2, 15, 4, 0, 25);
    CHECK(cg::future_steps(w[1].tracks[0], 8, 12) == 7);
    CHECK(w.back().frames == std::vector<double>{140, 150, 160, 170, 180, 190, 200, 210, 220, 230, 240});
    CHECK(cg::future_steps(w.back().tracks[0], 8, 12) == 3);
    // the jump at 20 -> 21 points: a track of 20 is one window, of 21 it is 11 (starts 0..10)
    CHECK(cg::track_windows(cg::parse_eth_ucy(straight_track(20), "t.txt"), o).size() == 1);
    CHECK(cg::track_windows(cg::parse_eth_ucy(straight_track(21), "t.txt"), o).size() == 11);
    CHECK(cg::track_windows(cg::parse_eth_ucy(straight_track(10), "t.txt"), o).size() == 1);
    CHECK(cg::track_windows(cg::parse_eth_ucy(straight_track(9), "t.txt"), o).empty());
    o.min_length = 12;  // 21 points: starts 0..8
    CHECK(cg::track_windows(cg::parse_eth_ucy(straight_track(21), "t.txt"), o).size() == 9);
  }
  SUBCASE("bad options and bad files") {
    cg::TrackWindowOptions o;
    o.min_length = 8;  // no future point left in a window of 8: rejected
    CHECK_THROWS_AS(cg::track_windows(cg::parse_eth_ucy(straight_track(21), "t.txt"), o), std::invalid_argument);
    // A track that skips annotations is an input error at its line, as for the importer.
    try {
      cg::track_windows(cg::read_eth_ucy(kData + "gap.txt"));
      FAIL("no error for a gap");
    } catch (const cg::InputError& e) {
      CHECK(std::string(e.what()).starts_with(kData + "gap.txt:3:1: pedestrian 1 goes from frame 10"));
    }
  }
}

TEST_CASE("masked ADE/FDE: only the future steps that exist are scored") {
  // obs 2, pred up to 4, but only 2 future points: CVM predicts (2,0), (3,0), (4,0), (5,0);
  // errors 0 and |(3,0) - (3,1)| = 1 on the two existing steps.
  cg::SganTrack t;
  t.positions = {{0, 0}, {1, 0}, {2, 0}, {3, 1}};
  CHECK(cg::future_steps(t, 2, 4) == 2);
  const auto p = cg::constant_velocity_prediction(t, 2, 4);
  REQUIRE(p.size() == 4);
  auto e = cg::prediction_errors(p, t, 2, 4);
  CHECK(e.ade == doctest::Approx(0.5));  // (0 + 1) / 2, not / 4
  CHECK(e.fde == doctest::Approx(1.0));  // at the last existing step, not step 4
  // one future point: ADE = FDE = its error
  t.positions = {{0, 0}, {1, 0}, {2, 2}};
  e = cg::prediction_errors(cg::constant_velocity_prediction(t, 2, 12), t, 2, 12);
  CHECK(e.ade == doctest::Approx(2.0));
  CHECK(e.fde == doctest::Approx(2.0));
  // no future point: an internal error, not a silent 0
  t.positions = {{0, 0}, {1, 0}};
  CHECK_THROWS_AS(cg::prediction_errors(cg::constant_velocity_prediction(t, 2, 12), t, 2, 12), std::invalid_argument);

  // Per scene: the mean over windows of the per-window (masked) means. Two windows: the one
  // above with ADE 0.5 / FDE 1, and a straight walk predicted exactly (0 / 0).
  cg::SganWindow a, b;
  cg::SganTrack ta, tb;
  ta.positions = {{0, 0}, {1, 0}, {2, 0}, {3, 1}};
  tb.positions = {{0, 0}, {1, 0}, {2, 0}, {3, 0}, {4, 0}, {5, 0}};
  a.tracks = {ta};
  b.tracks = {tb};
  cg::SganOptions o;
  o.obs_len = 2;
  o.pred_len = 4;
  const auto r = cg::evaluate_cvm({a, b}, o, {}, "x");
  CHECK(r.trajectories == 2);
  CHECK(r.ade == doctest::Approx(0.25));
  CHECK(r.fde == doctest::Approx(0.5));
}

TEST_CASE("constant-velocity prediction and its errors, by hand") {
  cg::SganTrack t;
  t.positions = {{0, 0}, {1, 0}, {2, 0}, {3, 1}};
  const auto p = cg::constant_velocity_prediction(t, 2, 2);
  REQUIRE(p.size() == 2);
  CHECK(p[0] == cg::Vec2{2, 0});
  CHECK(p[1] == cg::Vec2{3, 0});
  auto e = cg::prediction_errors(p, t, 2, 2);
  CHECK(e.ade == doctest::Approx(0.5));
  CHECK(e.fde == doctest::Approx(1.0));
  // rotated a quarter turn: (1,1), (1,2)
  const auto q = cg::constant_velocity_prediction(t, 2, 2, std::numbers::pi / 2);
  CHECK(q[1].x == doctest::Approx(1.0));
  CHECK(q[1].y == doctest::Approx(2.0));
  e = cg::prediction_errors(q, t, 2, 2);
  CHECK(e.ade == doctest::Approx((std::sqrt(2.0) + std::sqrt(5.0)) / 2));
  CHECK(e.fde == doctest::Approx(std::sqrt(5.0)));
}

TEST_CASE("best-of-K picks the minimum-ADE sample, reproducibly") {
  cg::SganOptions o;
  o.obs_len = 2;
  o.pred_len = 2;
  cg::SganWindow w;
  cg::SganTrack turn;  // turns left after the observation: a rotated sample can do better
  turn.positions = {{0, 0}, {1, 0}, {1.7, 0.7}, {2.4, 1.4}};
  w.tracks = {turn};
  const auto det = cg::evaluate_cvm({w}, o, {}, "x");
  cg::CvmOptions s;
  s.samples = 20;
  s.seed = 3;
  const auto best = cg::evaluate_cvm({w}, o, s, "x");
  CHECK(best.trajectories == 1);
  CHECK(best.ade < det.ade);  // 20 headings with sigma 25 deg: one is near the 45 deg turn
  CHECK(best.fde_independent_min <= best.fde);
  const auto again = cg::evaluate_cvm({w}, o, s, "x");
  CHECK(again.ade == best.ade);  // bit-identical for one seed
  CHECK(again.fde == best.fde);
  s.seed = 4;
  CHECK(cg::evaluate_cvm({w}, o, s, "x").ade != best.ade);
  // Schöller's rule: min ADE and min FDE chosen separately; the ADE is the same either way.
  s.seed = 3;
  s.best = cg::BestOfK::Independent;
  const auto ind = cg::evaluate_cvm({w}, o, s, "x");
  CHECK(ind.ade == best.ade);
  CHECK(ind.fde == best.fde_independent_min);
  CHECK(ind.fde <= best.fde);
}

TEST_CASE("crowdgail eval --protocol track on a crafted dataset") {
  const fs::path dir = cg::test::scratch_path("track");
  fs::remove_all(dir);
  fs::create_directories(dir / "ds" / "a" / "test");
  fs::copy_file(kData + "tracks.txt", dir / "ds" / "a" / "test" / "tracks.txt");
  const std::string ds = (dir / "ds").string(), log = (dir / "log.txt").string(), json = (dir / "t.json").string();

  REQUIRE(run_cli("eval --protocol track --baseline constant_velocity --dataset " + ds + " --json " + json, log) == 0);
  auto j = nlohmann::json::parse(slurp(json));
  CHECK(j["protocol"] == "track");
  CHECK(j["obs_len"] == 8);
  CHECK(j["pred_len"] == 12);
  CHECK(j["min_length"] == 10);
  CHECK(j["slicing"] == "fixed");
  CHECK(j["windows"] == 23);
  CHECK(j["trajectories"] == 23);
  CHECK(j["samples"] == 1);
  REQUIRE(j["scenes"].size() == 1);
  CHECK(j["scenes"][0]["scene"] == "a");
  // the CLI reports what the library computes on the same windows
  cg::SganOptions lengths;
  const auto direct = cg::evaluate_cvm(cg::track_windows(cg::read_eth_ucy(kData + "tracks.txt")), lengths, {}, "a");
  CHECK(j["ade"].get<double>() == doctest::Approx(direct.ade));
  CHECK(j["fde"].get<double>() == doctest::Approx(direct.fde));
  CHECK(direct.ade > 0.0);  // ped 4 turns: some windows are mispredicted
  REQUIRE(run_cli("eval --protocol track --slicing initial --baseline constant_velocity --dataset " + ds + " --json " +
                      json,
                  log) == 0);
  j = nlohmann::json::parse(slurp(json));
  CHECK(j["slicing"] == "initial");
  CHECK(j["windows"] == 17);

  // sampled: Schöller's rule by default, named in the JSON; the same seed gives the same bytes
  const std::string js = (dir / "s.json").string(), js2 = (dir / "s2.json").string();
  const std::string sampled = "eval --protocol track --baseline constant_velocity --samples 5 --seed 7 --dataset " + ds;
  REQUIRE(run_cli(sampled + " --json " + js, log) == 0);
  REQUIRE(run_cli(sampled + " --json " + js2, log) == 0);
  CHECK(slurp(js) == slurp(js2));
  j = nlohmann::json::parse(slurp(js));
  CHECK(j["best_rule"] == "independent");
  CHECK(j["scenes"][0]["fde"] == j["scenes"][0]["fde_independent_min"]);
  REQUIRE(run_cli(sampled + " --best-rule min_ade --json " + js2, log) == 0);
  CHECK(nlohmann::json::parse(slurp(js2))["best_rule"] == "min_ade");

  // bad input: exit 2 with the allowed values or the file position, nothing written
  const std::string none = (dir / "none.json").string();
  CHECK(run_cli("eval --protocol tracks --baseline constant_velocity --dataset " + ds + " --json " + none, log) == 2);
  CHECK(slurp(log).find("sgan") != std::string::npos);
  CHECK(slurp(log).find("track") != std::string::npos);
  CHECK(run_cli("eval --protocol track --baseline constant_velocity --best-rule best --dataset " + ds, log) == 2);
  CHECK(slurp(log).find("independent") != std::string::npos);
  CHECK(run_cli("eval --protocol track --baseline orca --dataset " + ds + " --json " + none, log) == 2);
  CHECK(run_cli("eval --baseline constant_velocity --best-rule min_ade --dataset " + ds, log) == 2);
  CHECK(run_cli("eval --protocol sgan --slicing initial --baseline constant_velocity --dataset " + ds, log) == 2);
  CHECK(run_cli("eval --protocol track --slicing last --baseline constant_velocity --dataset " + ds, log) == 2);
  CHECK(slurp(log).find("initial") != std::string::npos);
  fs::copy_file(kData + "gap.txt", dir / "ds" / "a" / "test" / "zgap.txt");
  CHECK(run_cli("eval --protocol track --baseline constant_velocity --dataset " + ds + " --json " + none, log) == 2);
  CHECK(slurp(log).find("zgap.txt:3:1: pedestrian 1 goes from frame 10") != std::string::npos);
  CHECK_FALSE(fs::exists(none));
  fs::remove_all(dir);
}

TEST_CASE("Social-GAN counts of the real test splits match SOURCE.md") {
  // Counts from SOURCE.md; CVM errors (m) are our measured values (docs/evaluation.md), kept
  // as a regression guard: Schöller et al.'s published averages (0.39/0.83) use another
  // slicing of the tracks, so they are compared in the docs, not asserted here.
  struct Expect {
    const char* scene;
    int windows, trajectories;
    double ade, fde;
  };
  double ade_sum = 0, fde_sum = 0;
  for (const auto& e : {Expect{"eth", 70, 181, 0.995, 2.234}, Expect{"hotel", 301, 1053, 0.323, 0.617},
                        Expect{"univ", 947, 24334, 0.524, 1.165}, Expect{"zara1", 602, 2253, 0.431, 0.960},
                        Expect{"zara2", 921, 5833, 0.326, 0.728}}) {
    std::vector<cg::SganWindow> windows;
    int trajectories = 0;
    for (const auto& f : cg::eth_ucy_files(kShipped + e.scene + "/test")) {
      auto w = cg::sgan_windows(cg::read_eth_ucy(f));
      for (const auto& x : w) trajectories += static_cast<int>(x.tracks.size());
      windows.insert(windows.end(), w.begin(), w.end());
    }
    CAPTURE(e.scene);
    CHECK(static_cast<int>(windows.size()) == e.windows);
    CHECK(trajectories == e.trajectories);
    const auto r = cg::evaluate_cvm(windows, {}, {}, e.scene);
    CHECK(r.trajectories == e.trajectories);
    CHECK(r.ade == doctest::Approx(e.ade).epsilon(0.002));
    CHECK(r.fde == doctest::Approx(e.fde).epsilon(0.002));
    ade_sum += r.ade;
    fde_sum += r.fde;
  }
  CHECK(ade_sum / 5 == doctest::Approx(0.520).epsilon(0.002));
  CHECK(fde_sum / 5 == doctest::Approx(1.141).epsilon(0.002));
}

TEST_CASE("Schöller's per-track windows of the real test splits: counts and CVM errors") {
  // Our measured values (docs/evaluation.md), a regression guard. Fixed slicing averages
  // 0.398/0.831, Schöller et al.'s published OUR 0.39/0.83 (README); the initial slicing is
  // their first commit's rule. Window counts cross-checked with an independent script.
  struct Expect {
    const char* scene;
    int fixed_windows, initial_windows;
    double ade, fde;
  };
  double ade_sum = 0, fde_sum = 0;
  cg::TrackWindowOptions initial;
  initial.slicing = cg::TrackSlicing::Initial;
  for (const auto& e : {Expect{"eth", 2398, 921, 0.585, 1.159}, Expect{"hotel", 3376, 2252, 0.278, 0.512},
                        Expect{"univ", 32183, 30818, 0.466, 1.026}, Expect{"zara1", 3821, 3622, 0.346, 0.764},
                        Expect{"zara2", 7888, 7606, 0.314, 0.695}}) {
    std::vector<cg::SganWindow> windows;
    std::size_t initial_windows = 0;
    for (const auto& f : cg::eth_ucy_files(kShipped + e.scene + "/test")) {
      const auto file = cg::read_eth_ucy(f);
      auto w = cg::track_windows(file);
      windows.insert(windows.end(), w.begin(), w.end());
      initial_windows += cg::track_windows(file, initial).size();
    }
    CAPTURE(e.scene);
    CHECK(static_cast<int>(windows.size()) == e.fixed_windows);
    CHECK(static_cast<int>(initial_windows) == e.initial_windows);
    const auto r = cg::evaluate_cvm(windows, {}, {}, e.scene);
    CHECK(r.ade == doctest::Approx(e.ade).epsilon(0.002));
    CHECK(r.fde == doctest::Approx(e.fde).epsilon(0.002));
    ade_sum += r.ade;
    fde_sum += r.fde;
  }
  CHECK(ade_sum / 5 == doctest::Approx(0.398).epsilon(0.002));
  CHECK(fde_sum / 5 == doctest::Approx(0.831).epsilon(0.002));
}
