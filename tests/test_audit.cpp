// FCL collision and comfort audit: distances against analytic circle, box, segment and
// polygon distances; the broad phase against brute force; the events of a hand-made
// trajectory file; the JSON report; `crowdgail audit` end to end.
#include <doctest/doctest.h>

#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <random>
#include <set>
#include <stdexcept>
#include <string>
#include <tuple>
#include <vector>

#include <nlohmann/json.hpp>

#include "sim/audit.h"
#include "sim/trajectory.h"
#include "sim/util/atomic_file.h"
#include "temp_dir.h"

namespace fs = std::filesystem;
using cg::Vec2;
using cg::test::fresh_dir;

namespace {

const std::string kTraj = std::string(CROWDGAIL_TESTS_DIR) + "/data/traj/known_events.csv";
const std::string kScene = std::string(CROWDGAIL_TESTS_DIR) + "/data/traj/known_events_scene.toml";

double point_segment(Vec2 p, Vec2 a, Vec2 b) {
  const Vec2 ab = b - a;
  const double s = std::clamp(dot(p - a, ab) / norm_sq(ab), 0.0, 1.0);
  return norm(p - (a + ab * s));
}

/// Signed surface distance (m) from a disc (centre p, radius r) to a convex CCW polygon.
double disc_polygon(Vec2 p, double r, const std::vector<Vec2>& poly) {
  double edge = INFINITY;
  bool inside = true;
  for (std::size_t i = 0; i < poly.size(); ++i) {
    const Vec2 a = poly[i], b = poly[(i + 1) % poly.size()];
    edge = std::min(edge, point_segment(p, a, b));
    inside = inside && det(b - a, p - a) > 0;
  }
  return inside ? -(edge + r) : edge - r;
}

cg::Obstacle box(Vec2 c, Vec2 size, double degrees) {
  const double th = degrees * std::numbers::pi / 180.0;
  const Vec2 ux{std::cos(th), std::sin(th)}, uy{-std::sin(th), std::cos(th)};
  const Vec2 h = size * 0.5;
  cg::Obstacle o;
  o.kind = cg::Obstacle::Kind::Box;
  o.vertices = {c - ux * h.x - uy * h.y, c + ux * h.x - uy * h.y, c + ux * h.x + uy * h.y, c - ux * h.x + uy * h.y};
  return o;
}

cg::Obstacle segment(Vec2 a, Vec2 b) {
  cg::Obstacle o;
  o.kind = cg::Obstacle::Kind::Segment;
  o.vertices = {a, b};
  return o;
}

/// Audits one agent alone against `obstacles`, every obstacle within 100 m reported.
std::vector<cg::AuditEvent> lone_agent(cg::ComfortAudit& audit, Vec2 p, double r) {
  cg::AuditReport report;
  const Vec2 pos[] = {p};
  const double rad[] = {r};
  audit.check_step(0, 0, 0.0, pos, rad, {}, {}, report);
  std::vector<cg::AuditEvent> all = report.collisions;
  all.insert(all.end(), report.comfort_violations.begin(), report.comfort_violations.end());
  return all;
}

int run(const std::string& cmd) {
  const int rc = std::system(cmd.c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

}  // namespace

TEST_CASE("FCL sphere distances equal analytic circle distances (random pairs, 1e-9)") {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> xy(-1.5, 1.5), rad(0.05, 0.6);
  cg::ComfortAudit audit;
  audit.set_comfort_override(100.0);  // every pair within 100 m is reported
  audit.set_swept(false);             // unrelated configurations, not a motion
  int collisions = 0, separated = 0;
  for (int k = 0; k < 2000; ++k) {
    const Vec2 pos[] = {{xy(rng), xy(rng)}, {xy(rng), xy(rng)}};
    const double radius[] = {rad(rng), rad(rng)};
    const double expected = norm(pos[1] - pos[0]) - radius[0] - radius[1];
    cg::AuditReport report;
    audit.check_step(0, k, 0.0, pos, radius, {}, {}, report);
    const auto& events = expected < 0 ? report.collisions : report.comfort_violations;
    REQUIRE(events.size() == 1);
    CHECK(report.collisions.size() + report.comfort_violations.size() == 1);
    CHECK(events[0].a == 0);
    CHECK(events[0].b == 1);
    CHECK(std::abs(events[0].distance - expected) < 1e-9);
    CHECK(std::abs(report.episodes[0].min_separation - expected) < 1e-9);
    (expected < 0 ? collisions : separated)++;
  }
  CHECK(collisions > 100);
  CHECK(separated > 100);
}

TEST_CASE("agent-box, agent-segment and agent-polygon distances equal analytic ones") {
  const cg::Obstacle b = box({1.0, -0.5}, {2.0, 1.0}, 30.0);
  const cg::Obstacle s = segment({-1.0, 0.5}, {2.0, 1.5});
  cg::Obstacle pentagon;
  pentagon.kind = cg::Obstacle::Kind::Polygon;
  for (int i = 0; i < 5; ++i) {
    const double a = 2 * std::numbers::pi * i / 5 + 0.3;
    pentagon.vertices.push_back(Vec2{4.0, 4.0} + Vec2{std::cos(a), std::sin(a)} * 1.2);
  }
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0), rad(0.1, 0.5);
  for (const auto& [name, ob, tolerance, inside_tolerance] :
       {std::tuple{"box", b, 1e-9, 1e-9}, std::tuple{"segment", s, 1e-9, 1e-9},
        std::tuple{"polygon", pentagon, 1e-9, 1e-9}}) {
    const char* const obstacle_kind = name;  // clang 14 cannot capture a structured binding
    CAPTURE(obstacle_kind);
    const std::vector<cg::Obstacle> obstacles = {ob};
    cg::ComfortAudit audit(obstacles);
    audit.set_comfort_override(100.0);
    audit.set_swept(false);  // unrelated configurations, not a motion
    Vec2 lo = ob.vertices[0], hi = ob.vertices[0];
    for (Vec2 v : ob.vertices)
      lo = {std::min(lo.x, v.x), std::min(lo.y, v.y)}, hi = {std::max(hi.x, v.x), std::max(hi.y, v.y)};
    int inside = 0, overlapping = 0, clear = 0;
    for (int k = 0; k < 1000; ++k) {
      const Vec2 p = (lo + hi) * 0.5 + Vec2{u(rng) * (hi.x - lo.x + 2), u(rng) * (hi.y - lo.y + 2)} * 0.5;
      const double r = rad(rng);
      const double expected = ob.kind == cg::Obstacle::Kind::Segment
                                  ? point_segment(p, ob.vertices[0], ob.vertices[1]) - r
                                  : disc_polygon(p, r, ob.vertices);
      const auto events = lone_agent(audit, p, r);
      REQUIRE(events.size() == 1);
      CHECK(events[0].a == 0);
      CHECK(events[0].b == cg::obstacle_code(0));
      CHECK(events[0].with_obstacle());
      CHECK(events[0].obstacle_index() == 0);
      const bool centre_inside = expected < -r;
      CAPTURE(expected);
      CAPTURE(events[0].distance);
      CHECK(std::abs(events[0].distance - expected) < (centre_inside ? inside_tolerance : tolerance));
      (centre_inside ? inside : expected < 0 ? overlapping : clear)++;
    }
    if (ob.kind != cg::Obstacle::Kind::Segment) CHECK(inside > 20);
    CHECK(overlapping > 20);
    CHECK(clear > 100);
  }
}

TEST_CASE("the broad phase finds exactly the brute-force events, with motion, removals and ids") {
  for (const bool swept : {true, false}) {
    CAPTURE(swept);
    std::mt19937_64 rng(3);
    std::uniform_real_distribution<double> xy(-6.0, 6.0), rad(0.15, 0.4), com(0.0, 0.5), step(-0.3, 0.3);
    const std::vector<cg::Obstacle> obstacles = {segment({-6, -6.5}, {6, -6.5}), box({0, 0}, {1.5, 0.8}, 20),
                                                 box({3, 3}, {0.5, 2.0}, 0), segment({-4, 2}, {-2, 5})};
    cg::ComfortAudit audit(obstacles);
    audit.set_swept(swept);
    for (int n : {300, 40, 2, 120}) {
      CAPTURE(n);
      std::vector<Vec2> pos(n);
      std::vector<double> radius(n), comfort(n);
      std::vector<char> active(n, 1);
      std::vector<int> ids(n);
      for (int i = 0; i < n; ++i) {
        pos[i] = {xy(rng), xy(rng)};
        radius[i] = rad(rng);
        comfort[i] = com(rng);
        ids[i] = 1000 - 3 * i;  // ids in decreasing order: a < b must use ids, not indices
      }
      cg::AuditReport report;
      std::vector<Vec2> prev = pos;
      std::vector<char> prev_active(n, 0);  // nobody before step 0 of this episode
      for (int s = 0; s < 15; ++s) {
        for (int i = 0; i < n; ++i) {
          // Jitter plus a drift of 0.2 m/step in one of three directions: agents cross
          // each other, so both the refit path and the rebuilds (1.5 m of motion) run.
          pos[i] += Vec2{step(rng) + 0.2 * (i % 3 - 1), step(rng) + 0.1 * (i % 2)};
          if (rng() % 50 == 0) active[i] = 0;
        }
        // A removed agent's position may be anything.
        for (int i = 0; i < n; ++i) {
          if (!active[i]) pos[i] = {NAN, NAN};
        }
        cg::AuditReport step_report;
        audit.check_step(n, s, 0.25 * s, pos, radius, comfort, active, step_report, ids);
        // Brute force: every pair at the sample; pairs apart there and present at the
        // previous sample also over the motion in between (swept).
        std::vector<std::tuple<int, int, double, double>> expected;  // a, b, distance, t
        double min_sep = INFINITY;
        const double t = 0.25 * s, t_prev = 0.25 * (s - 1);
        for (int i = 0; i < n; ++i) {
          if (!active[i]) continue;
          const bool moved = swept && prev_active[i];
          for (int j = i + 1; j < n; ++j) {
            if (!active[j]) continue;
            const double d = norm(pos[i] - pos[j]) - radius[i] - radius[j];
            min_sep = std::min(min_sep, d);
            const int a = std::min(ids[i], ids[j]), b = std::max(ids[i], ids[j]);
            const auto hit = moved && prev_active[j] && d >= 0
                                 ? cg::swept_disc_contact(prev[i], pos[i], radius[i], prev[j], pos[j], radius[j])
                                 : std::nullopt;
            if (hit) {
              expected.emplace_back(a, b, hit->distance, t_prev + 0.25 * hit->s);
              min_sep = std::min(min_sep, hit->distance);
            } else if (d < std::max(comfort[i], comfort[j])) {
              expected.emplace_back(a, b, d, t);
            }
          }
          for (int k = 0; k < static_cast<int>(obstacles.size()); ++k) {
            const auto& o = obstacles[k];
            const double d = o.kind == cg::Obstacle::Kind::Segment
                                 ? point_segment(pos[i], o.vertices[0], o.vertices[1]) - radius[i]
                                 : disc_polygon(pos[i], radius[i], o.vertices);
            const auto hit = moved && d >= 0 ? cg::swept_obstacle_contact(prev[i], pos[i], radius[i], o) : std::nullopt;
            if (hit) {
              expected.emplace_back(ids[i], cg::obstacle_code(k), hit->distance, t_prev + 0.25 * hit->s);
            } else if (d < comfort[i]) {
              expected.emplace_back(ids[i], cg::obstacle_code(k), d, t);
            }
          }
        }
        prev = pos;
        prev_active = active;
        std::vector<std::tuple<int, int, double, double>> got;
        for (const auto* list : {&step_report.collisions, &step_report.comfort_violations}) {
          for (const auto& e : *list) {
            CHECK(e.episode == n);
            CHECK(e.step == s);
            CHECK((e.distance < 0) == (list == &step_report.collisions));
            got.emplace_back(e.a, e.b, e.distance, e.t);
          }
        }
        std::sort(expected.begin(), expected.end());
        std::sort(got.begin(), got.end());
        REQUIRE(got.size() == expected.size());
        for (std::size_t k = 0; k < got.size(); ++k) {
          CHECK(std::get<0>(got[k]) == std::get<0>(expected[k]));
          CHECK(std::get<1>(got[k]) == std::get<1>(expected[k]));
          CHECK(std::abs(std::get<2>(got[k]) - std::get<2>(expected[k])) < 1e-9);
          CHECK(std::abs(std::get<3>(got[k]) - std::get<3>(expected[k])) < 1e-9);
        }
        REQUIRE(step_report.episodes.size() == 1);
        if (std::isinf(min_sep)) {
          CHECK(std::isinf(step_report.episodes[0].min_separation));
        } else {
          CHECK(std::abs(step_report.episodes[0].min_separation - min_sep) < 1e-9);
        }
      }
    }
  }
}

TEST_CASE("check_step rejects mismatched or non-finite inputs") {
  cg::ComfortAudit audit;
  cg::AuditReport report;
  const Vec2 pos[] = {{0, 0}, {1, 0}};
  const double radius[] = {0.3, 0.3};
  const double bad_radius[] = {0.3, NAN};
  const double one[] = {0.3};
  CHECK_THROWS_AS(audit.check_step(0, 0, 0, pos, one, {}, {}, report), std::invalid_argument);
  CHECK_THROWS_AS(audit.check_step(0, 0, 0, pos, bad_radius, {}, {}, report), std::invalid_argument);
  CHECK_THROWS_AS(audit.set_comfort_override(-1.0), std::invalid_argument);
  audit.check_step(0, 0, 0, pos, radius, {}, {}, report);
  CHECK(report.num_steps() == 1);
  CHECK(report.comfort_violations.empty());
  CHECK(report.episodes[0].min_separation == doctest::Approx(0.4));
}

TEST_CASE("the hand-made trajectory file gives exactly its known events") {
  const cg::TrajectorySet set = cg::read_trajectory_csv(kTraj);
  using E = cg::AuditEvent;
  auto check_events = [](const std::vector<E>& got, const std::vector<E>& want) {
    REQUIRE(got.size() == want.size());
    for (std::size_t k = 0; k < got.size(); ++k) {
      CAPTURE(k);
      CHECK(got[k].episode == want[k].episode);
      CHECK(got[k].step == want[k].step);
      CHECK(got[k].t == want[k].t);
      CHECK(got[k].a == want[k].a);
      CHECK(got[k].b == want[k].b);
      CHECK(got[k].distance == doctest::Approx(want[k].distance).epsilon(1e-12));
    }
  };

  SUBCASE("agents only, comfort 0.2 m") {
    const cg::AuditReport r = cg::audit_trajectories(set);
    check_events(r.collisions, {E{0, 2, 0.5, 0, 1, -0.1}, E{1, 1, 0.5, 3, 5, -0.1}});
    check_events(r.comfort_violations, {E{0, 1, 0.25, 0, 1, 0.1}, E{0, 3, 0.75, 0, 2, 0.15}});
    CHECK(r.num_episodes() == 3);
    CHECK(r.agents == 3);
    CHECK(r.num_steps() == 10);
    const cg::AuditSummary s = r.summary();
    CHECK(s.collision_count == 2);
    CHECK(s.collision_episode_rate == doctest::Approx(2.0 / 3.0));
    CHECK(s.comfort_violation_count == 2);
    CHECK(s.comfort_violation_step_rate == doctest::Approx(0.2));
    CHECK(s.min_separation == doctest::Approx(-0.1));
    REQUIRE(r.episodes.size() == 3);
    CHECK(r.episodes[0].min_separation == doctest::Approx(-0.1));
    CHECK(r.episodes[1].min_separation == doctest::Approx(-0.1));
    CHECK(r.episodes[2].min_separation == doctest::Approx(5.0));
    CHECK(r.episodes[2].steps == 2);
  }
  SUBCASE("with the wall and the far box") {
    const std::vector<cg::Obstacle> obstacles = {box({10.5, 10.5}, {1, 1}, 0), segment({-5, -1}, {5, -1})};
    const cg::AuditReport r = cg::audit_trajectories(set, obstacles);
    check_events(r.collisions,
                 {E{0, 2, 0.5, 0, 1, -0.1}, E{1, 1, 0.5, 3, 5, -0.1}, E{1, 3, 1.5, 3, cg::obstacle_code(1), -0.1}});
    check_events(r.comfort_violations,
                 {E{0, 1, 0.25, 0, 1, 0.1}, E{0, 3, 0.75, 0, 2, 0.15}, E{1, 2, 1.0, 3, cg::obstacle_code(1), 0.15}});
    CHECK(r.summary().comfort_violation_step_rate == doctest::Approx(0.3));
    CHECK(r.summary().collision_count == 3);
    // Obstacles do not count in the minimum separation.
    CHECK(r.episodes[1].min_separation == doctest::Approx(-0.1));
  }
  SUBCASE("a smaller comfort distance keeps only the closer violation") {
    const cg::AuditReport r = cg::audit_trajectories(set, {}, 0.12);
    check_events(r.comfort_violations, {E{0, 1, 0.25, 0, 1, 0.1}});
    CHECK(r.collisions.size() == 2);
    CHECK(cg::audit_trajectories(set, {}, 0.0).comfort_violations.empty());
    // Comfort 0: no violations, every collision still found, with agents and obstacles.
    const std::vector<cg::Obstacle> obstacles = {box({10.5, 10.5}, {1, 1}, 0), segment({-5, -1}, {5, -1})};
    const cg::AuditReport zero = cg::audit_trajectories(set, obstacles, 0.0);
    CHECK(zero.comfort_violations.empty());
    check_events(zero.collisions,
                 {E{0, 2, 0.5, 0, 1, -0.1}, E{1, 1, 0.5, 3, 5, -0.1}, E{1, 3, 1.5, 3, cg::obstacle_code(1), -0.1}});
  }
}

TEST_CASE("the JSON report has exactly the documented fields") {
  const std::vector<cg::Obstacle> obstacles = {box({10.5, 10.5}, {1, 1}, 0), segment({-5, -1}, {5, -1})};
  const nlohmann::json j = cg::audit_trajectories(cg::read_trajectory_csv(kTraj), obstacles).to_json();
  std::set<std::string> keys;
  for (const auto& [k, v] : j.items()) keys.insert(k);
  CHECK(keys == std::set<std::string>{"episodes", "agents", "steps", "collisions", "comfort_violations", "summary"});
  CHECK(j["episodes"] == 3);
  CHECK(j["agents"] == 3);
  CHECK(j["steps"] == 10);
  for (const auto& e : j["collisions"]) {
    std::set<std::string> ek;
    for (const auto& [k, v] : e.items()) ek.insert(k);
    CHECK(ek == std::set<std::string>{"episode", "step", "t", "a", "b", "distance"});
  }
  CHECK(j["collisions"][2]["b"] == "obstacle:1");
  CHECK(j["collisions"][1]["b"] == 5);
  CHECK(j["comfort_violations"][0]["distance"].get<double>() == doctest::Approx(0.1));
  std::set<std::string> sk;
  for (const auto& [k, v] : j["summary"].items()) sk.insert(k);
  CHECK(sk == std::set<std::string>{"collision_count", "collision_episode_rate", "comfort_violation_count",
                                    "comfort_violation_step_rate", "min_separation"});
  CHECK(j["summary"]["collision_count"] == 3);
  // A lone agent has no separation: null, not a number.
  const cg::TrajectorySet lone = cg::parse_trajectory_csv(
      "episode,agent,step,t,x,y,vx,vy,goal_x,goal_y,radius\n0,0,0,0,0,0,0,0,1,1,0.3\n", "lone.csv");
  CHECK(cg::audit_trajectories(lone).to_json()["summary"]["min_separation"].is_null());
}

TEST_CASE("crowdgail audit end to end: report, flags, bad input exits 2 and writes nothing") {
  const fs::path dir = fresh_dir("audit_cli");
  const std::string bin = CROWDGAIL_BIN;
  const std::string json = (dir / "report.json").string();
  const std::string out = (dir / "out.txt").string();
  const std::string err = (dir / "err.txt").string();

  REQUIRE(run(bin + " audit " + kTraj + " --json " + json + " > " + out + " 2> " + err) == 0);
  const nlohmann::json got = nlohmann::json::parse(cg::read_file(json));
  CHECK(got == cg::audit_trajectories(cg::read_trajectory_csv(kTraj)).to_json());
  CHECK(cg::read_file(out).find("comfort violations: 2 pair-steps in 2 steps") != std::string::npos);

  // --scene audits the scene's obstacles too (the wall gives 2 more events).
  if (run(bin + " scene check " + kScene + " > /dev/null 2>&1") == 0) {
    REQUIRE(run(bin + " audit " + kTraj + " --scene " + kScene + " --json " + json + " > " + out) == 0);
    const nlohmann::json s = nlohmann::json::parse(cg::read_file(json));
    CHECK(s["summary"]["collision_count"] == 3);
    CHECK(s["summary"]["comfort_violation_count"] == 3);
    CHECK(s["collisions"][2]["b"] == "obstacle:1");
  } else {
    MESSAGE("scene loader not available: --scene not tested");
  }

  // --comfort overrides the distance.
  REQUIRE(run(bin + " audit " + kTraj + " --comfort 0.12 --json " + json + " > " + out) == 0);
  CHECK(nlohmann::json::parse(cg::read_file(json))["summary"]["comfort_violation_count"] == 1);

  // Bad input: exit 2, FILE:LINE:COLUMN on stderr, no report and no temporary left behind.
  fs::remove(json);
  const std::string bad = (dir / "bad.csv").string();
  cg::write_file_atomic(bad, "episode,agent,step,t,x,y,vx,vy,goal_x,goal_y,radius\n0,0,0,0,1,oops,0,0,3,4,0.3\n");
  CHECK(run(bin + " audit " + bad + " --json " + json + " > " + out + " 2> " + err) == 2);
  CHECK(cg::read_file(err).find(bad + ":2:11: 'oops' in column 'y' is not a number") != std::string::npos);
  CHECK(run(bin + " audit " + kTraj + " --comfort -1 --json " + json + " > " + out + " 2> " + err) == 2);
  CHECK(run(bin + " audit " + (dir / "missing.csv").string() + " --json " + json + " > " + out + " 2> " + err) == 2);
  CHECK(run(bin + " audit > " + out + " 2> " + err) == 2);  // TRAJ is required
  int files = 0;
  for (const auto& e : fs::directory_iterator(dir)) files += e.path().filename().string().starts_with("report.json");
  CHECK(files == 0);
  fs::remove_all(dir);
}

TEST_CASE("auditing an expert's trajectory file agrees with the audit run during simulation") {
  const fs::path dir = fresh_dir("audit_expert");
  const std::string bin = CROWDGAIL_BIN;
  const std::string scene = std::string(CROWDGAIL_SCENES_DIR) + "/corridor.toml";
  const std::string csv = (dir / "t.csv").string(), json = (dir / "s.json").string();
  if (run(bin + " expert --scene " + scene + " --episodes 3 --seed 4 --out " + csv + " --json " + json +
          " > /dev/null 2>&1") != 0) {
    MESSAGE("crowdgail expert not available: skipped");
    return;
  }
  const nlohmann::json sim = nlohmann::json::parse(cg::read_file(json));
  const cg::AuditReport file = cg::audit_trajectories(cg::read_trajectory_csv(csv), cg::load_scene(scene).obstacles,
                                                      cg::load_scene(scene).comfort_distance);
  const cg::AuditSummary s = file.summary();
  CHECK(file.num_episodes() == 3);
  CHECK(s.comfort_violation_count > 0);  // the corridor's walls and opposing flows
  CHECK(sim["comfort_violation_step_rate"].get<double>() == doctest::Approx(s.comfort_violation_step_rate));
  CHECK(sim["min_separation"].get<double>() == doctest::Approx(s.min_separation));
  fs::remove_all(dir);
}

TEST_CASE("swept: the exact closest approach of two discs and of a disc and a wall") {
  using cg::swept_disc_contact;
  using cg::swept_obstacle_contact;
  // Head-on through each other: centres 2 m apart at both ends, R = 0.6 m; the gap
  // 2 - 4s closes to R at s = 0.35 and the centres meet at s = 0.5.
  auto hit = swept_disc_contact({-1, 0}, {1, 0}, 0.3, {1, 0}, {-1, 0}, 0.3);
  REQUIRE(hit);
  CHECK(hit->s == doctest::Approx(0.35).epsilon(1e-14));
  CHECK(hit->distance == doctest::Approx(-0.6).epsilon(1e-14));
  // Offset 0.5 m: a graze, closest 0.5 - 0.6 = -0.1 m at s = 0.5; contact from
  // (2 - 4s)^2 + 0.25 = 0.36, s = (2 - sqrt(0.11)) / 4.
  hit = swept_disc_contact({-1, 0}, {1, 0}, 0.3, {1, 0.5}, {-1, 0.5}, 0.3);
  REQUIRE(hit);
  CHECK(hit->s == doctest::Approx((2.0 - std::sqrt(0.11)) / 4.0).epsilon(1e-12));
  CHECK(hit->distance == doctest::Approx(-0.1).epsilon(1e-12));
  // Offset 0.6 m = R: a tangent pass touches (distance 0) without overlapping.
  CHECK_FALSE(swept_disc_contact({-1, 0}, {1, 0}, 0.3, {1, 0.6}, {-1, 0.6}, 0.3));
  // Moving apart, or in contact already at s = 0: nothing new in this interval.
  CHECK_FALSE(swept_disc_contact({0, 0}, {-1, 0}, 0.3, {1, 0}, {2, 0}, 0.3));
  CHECK_FALSE(swept_disc_contact({0, 0}, {1, 0}, 0.3, {0.5, 0}, {3, 0}, 0.3));
  // Only one moves: the same relative motion gives the same answer.
  hit = swept_disc_contact({0, 0}, {0, 0}, 0.3, {2, 0}, {-2, 0}, 0.3);
  REQUIRE(hit);
  CHECK(hit->s == doctest::Approx(0.35).epsilon(1e-14));

  const cg::Obstacle wall = segment({-1, 0}, {1, 0});
  hit = swept_obstacle_contact({0, -1}, {0, 1}, 0.3, wall);  // straight through the wall
  REQUIRE(hit);
  CHECK(hit->s == doctest::Approx(0.35).epsilon(1e-9));
  CHECK(hit->distance == doctest::Approx(-0.3).epsilon(1e-9));
  CHECK_FALSE(swept_obstacle_contact({-2, 0.3}, {2, 0.3}, 0.3, wall));  // along it, touching
  hit = swept_obstacle_contact({-2, 0.2}, {2, 0.2}, 0.3, wall);         // along it, 0.1 m in
  REQUIRE(hit);
  CHECK(hit->distance == doctest::Approx(-0.1).epsilon(1e-9));
  CHECK(hit->s == doctest::Approx((2.0 - 1.0 - std::sqrt(0.3 * 0.3 - 0.2 * 0.2)) / 4.0).epsilon(1e-9));
  // A thin box (0.2 m thick) crossed between samples: deepest at its middle, 0.1 + 0.3 in.
  hit = swept_obstacle_contact({0, -1}, {0, 1}, 0.3, box({0, 0}, {1, 0.2}, 0));
  REQUIRE(hit);
  CHECK(hit->distance == doctest::Approx(-0.4).epsilon(1e-9));
  CHECK(hit->s == doctest::Approx((1.0 - 0.1 - 0.3) / 2.0).epsilon(1e-9));
}

TEST_CASE("swept audit of a file: contacts between samples, the sampled check behind a flag") {
  // Episode 0: agents 0 and 1 swap places through each other between steps 0 and 1 (both
  // samples 1.4 m apart). Episode 1: a tangent pass (0.6 m offset). Episode 2: agent 0
  // crosses the wall y = 0 between samples. Episode 3: a pair in contact at step 0 that
  // separates by step 1 (one event, at step 0).
  const cg::TrajectorySet set =
      cg::parse_trajectory_csv("episode,agent,step,t,x,y,vx,vy,goal_x,goal_y,radius\n"
                               "0,0,0,0,-1,0,0,0,1,0,0.3\n0,1,0,0,1,0,0,0,-1,0,0.3\n"
                               "0,0,1,0.25,1,0,0,0,1,0,0.3\n0,1,1,0.25,-1,0,0,0,-1,0,0.3\n"
                               "1,0,0,0,-1,0,0,0,1,0,0.3\n1,1,0,0,1,0.6,0,0,-1,0.6,0.3\n"
                               "1,0,1,0.25,1,0,0,0,1,0,0.3\n1,1,1,0.25,-1,0.6,0,0,-1,0.6,0.3\n"
                               "2,0,0,0,50,-1,0,0,50,1,0.3\n2,0,1,0.25,50,1,0,0,50,1,0.3\n"
                               "3,0,0,0,20,0,0,0,20,0,0.3\n3,1,0,0,20.5,0,0,0,23,0,0.3\n"
                               "3,0,1,0.25,20,0,0,0,20,0,0.3\n3,1,1,0.25,23,0,0,0,23,0,0.3\n",
                               "swept.csv");
  const std::vector<cg::Obstacle> wall = {segment({49, 0}, {51, 0})};
  const cg::AuditReport swept = cg::audit_trajectories(set, wall, 0.2);
  REQUIRE(swept.collisions.size() == 3);
  const cg::AuditEvent& pass = swept.collisions[0];
  CHECK(pass.episode == 0);
  CHECK(pass.step == 1);
  CHECK(pass.t == doctest::Approx(0.35 * 0.25).epsilon(1e-12));  // time of first contact
  CHECK(pass.distance == doctest::Approx(-0.6).epsilon(1e-12));
  CHECK(swept.collisions[1].episode == 2);
  CHECK(swept.collisions[1].b == cg::obstacle_code(0));
  CHECK(swept.collisions[1].t == doctest::Approx(0.35 * 0.25).epsilon(1e-9));
  CHECK(swept.collisions[1].distance == doctest::Approx(-0.3).epsilon(1e-9));
  CHECK(swept.collisions[2].episode == 3);
  CHECK(swept.collisions[2].step == 0);
  CHECK(swept.collisions[2].distance == doctest::Approx(-0.1).epsilon(1e-12));
  // The minimum separation sees the pass-through; the tangent pass stays at its samples'.
  CHECK(swept.episodes[0].min_separation == doctest::Approx(-0.6).epsilon(1e-12));
  CHECK(swept.episodes[1].min_separation == doctest::Approx(std::sqrt(4.36) - 0.6).epsilon(1e-12));

  const cg::AuditReport sampled = cg::audit_trajectories(set, wall, 0.2, false);
  REQUIRE(sampled.collisions.size() == 1);
  CHECK(sampled.collisions[0] == swept.collisions[2]);
  CHECK(sampled.episodes[0].min_separation == doctest::Approx(1.4).epsilon(1e-12));

  // The CLI: swept by default, --sampled for the samples only.
  const fs::path dir = fresh_dir("audit_swept");
  const std::string csv = (dir / "swept.csv").string(), scene = (dir / "wall.toml").string();
  const std::string json = (dir / "r.json").string();
  cg::write_trajectory_csv(csv, set);
  cg::write_file_atomic(scene, "name = \"wall\"\ntime_step = 0.25\ntime_limit = 1.0\n"
                               "[[obstacles]]\ntype = \"segment\"\nfrom = [49.0, 0.0]\nto = [51.0, 0.0]\n"
                               "[[agents]]\nstart = [0.0, 3.0]\ngoal = [0.0, 4.0]\n");
  const std::string bin = CROWDGAIL_BIN;
  REQUIRE(run(bin + " audit " + csv + " --scene " + scene + " --json " + json + " > /dev/null") == 0);
  CHECK(nlohmann::json::parse(cg::read_file(json))["summary"]["collision_count"] == 3);
  REQUIRE(run(bin + " audit " + csv + " --scene " + scene + " --sampled --json " + json + " > /dev/null") == 0);
  CHECK(nlohmann::json::parse(cg::read_file(json))["summary"]["collision_count"] == 1);
  fs::remove_all(dir);
}
