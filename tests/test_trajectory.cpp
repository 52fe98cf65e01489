// Trajectory CSV files: bit-exact round trip, column order, every class of malformed
// input with its exact FILE:LINE:COLUMN, and garbage bytes that must never crash.
#include <doctest/doctest.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <limits>
#include <random>
#include <string>

#include "sim/trajectory.h"
#include "sim/util/atomic_file.h"
#include "sim/util/errors.h"
#include "temp_dir.h"

namespace fs = std::filesystem;

namespace {

const std::string kHeader = "episode,agent,step,t,x,y,vx,vy,goal_x,goal_y,radius";
const std::string kRow = "0,0,0,0,1,2,0,0,3,4,0.3";

/// The InputError message for `text`, or "" when it parses.
std::string error_of(const std::string& text) {
  try {
    cg::parse_trajectory_csv(text, "t.csv");
  } catch (const cg::InputError& e) {
    return e.what();
  }
  return "";
}

/// A random double among the awkward ones: ordinary, tiny, huge, subnormal, signed zero.
double awkward(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-10.0, 10.0);
  switch (rng() % 8) {
    case 0: return -0.0;
    case 1: return std::numeric_limits<double>::denorm_min() * static_cast<double>(rng() % 1000 + 1);
    case 2: return std::numeric_limits<double>::max() / static_cast<double>(rng() % 7 + 1);
    case 3: return 1.0 / 3.0 * u(rng);
    case 4: return std::ldexp(u(rng), static_cast<int>(rng() % 600) - 300);
    default: return u(rng);
  }
}

cg::TrajectorySet random_set(std::uint64_t seed, bool with_group) {
  std::mt19937_64 rng(seed);
  cg::TrajectorySet set;
  set.has_group = with_group;
  for (int ep : {0, 2, 7}) {
    for (int agent : {0, 1, 4}) {
      cg::AgentTrajectory tr;
      tr.episode = ep;
      tr.agent = agent;
      tr.goal = {awkward(rng), awkward(rng)};
      tr.radius = std::abs(awkward(rng)) + 1e-3;
      tr.group = with_group ? static_cast<int>(rng() % 4) - 1 : -1;
      const int steps = 1 + static_cast<int>(rng() % 30);
      for (int s = 0; s < steps; ++s) {
        tr.points.push_back({s, awkward(rng), {awkward(rng), awkward(rng)}, {awkward(rng), awkward(rng)}});
      }
      set.trajectories.push_back(tr);
    }
  }
  return set;
}

bool same_bits(double a, double b) { return std::bit_cast<std::uint64_t>(a) == std::bit_cast<std::uint64_t>(b); }

void check_identical(const cg::TrajectorySet& a, const cg::TrajectorySet& b) {
  CHECK(a.has_group == b.has_group);
  REQUIRE(a.trajectories.size() == b.trajectories.size());
  for (std::size_t i = 0; i < a.trajectories.size(); ++i) {
    const auto& x = a.trajectories[i];
    const auto& y = b.trajectories[i];
    CHECK(x.episode == y.episode);
    CHECK(x.agent == y.agent);
    CHECK(x.group == y.group);
    CHECK(same_bits(x.radius, y.radius));
    CHECK(same_bits(x.goal.x, y.goal.x));
    CHECK(same_bits(x.goal.y, y.goal.y));
    REQUIRE(x.points.size() == y.points.size());
    for (std::size_t k = 0; k < x.points.size(); ++k) {
      const auto& p = x.points[k];
      const auto& q = y.points[k];
      CHECK(p.step == q.step);
      CHECK(same_bits(p.t, q.t));
      CHECK(same_bits(p.position.x, q.position.x));
      CHECK(same_bits(p.position.y, q.position.y));
      CHECK(same_bits(p.velocity.x, q.velocity.x));
      CHECK(same_bits(p.velocity.y, q.velocity.y));
    }
  }
}

}  // namespace

TEST_CASE("CSV round trip is bit-exact, with and without groups, through a file") {
  for (bool group : {false, true}) {
    const cg::TrajectorySet set = random_set(group ? 11 : 12, group);
    const std::string text = cg::format_trajectory_csv(set);
    const cg::TrajectorySet back = cg::parse_trajectory_csv(text, "mem.csv");
    check_identical(set, back);
    CHECK(cg::format_trajectory_csv(back) == text);
  }
  const fs::path dir = cg::test::fresh_dir("trajectory");
  const std::string path = (dir / "traj.csv").string();
  const cg::TrajectorySet set = random_set(5, true);
  cg::write_trajectory_csv(path, set);
  check_identical(set, cg::read_trajectory_csv(path));
  int files = 0;
  for (const auto& e : fs::directory_iterator(dir)) files += e.is_regular_file();
  CHECK(files == 1);  // no temporary left behind
  fs::remove_all(dir);
}

TEST_CASE("writer: header, rows by (episode, step, agent), shortest round-trip numbers") {
  cg::TrajectorySet set;
  cg::AgentTrajectory a;
  a.episode = 0;
  a.agent = 1;
  a.goal = {0.1, -4};
  a.radius = 0.3;
  a.points = {{0, 0.0, {1.0 / 3.0, 0}, {0, 0}}, {1, 0.25, {0.5, -0.0}, {1e-300, 2}}};
  cg::AgentTrajectory b = a;
  b.agent = 0;
  set.trajectories = {b, a};
  CHECK(cg::format_trajectory_csv(set) == kHeader + "\n"
                                                    "0,0,0,0,0.3333333333333333,0,0,0,0.1,-4,0.3\n"
                                                    "0,1,0,0,0.3333333333333333,0,0,0,0.1,-4,0.3\n"
                                                    "0,0,1,0.25,0.5,-0,1e-300,2,0.1,-4,0.3\n"
                                                    "0,1,1,0.25,0.5,-0,1e-300,2,0.1,-4,0.3\n");
}

TEST_CASE("reader accepts any column order, ignores unknown columns, sorts by episode, agent, step") {
  const std::string canonical = kHeader + ",group\n" +
                                "1,2,1,0.25,1.5,2.5,0.1,0.2,9,8,0.35,3\n"
                                "1,2,0,0,1,2,0,0,9,8,0.35,3\n"
                                "0,7,0,0,-1,-2,0,0,5,6,0.3,-1\n";
  const std::string shuffled = "radius, note ,y,group,x,vy,step,goal_y,agent,vx,t,goal_x,episode\n"
                               "0.35,hello,2.5,3,1.5,0.2,1,8,2,0.1,0.25,9,1\n"
                               "  0.35 ,,2,3,1,0,0,8,2,0,0,9,1\r\n"
                               "\n"
                               "0.3,x,-2,-1,-1,0,0,6,7,0,0,5,0\n";
  const cg::TrajectorySet a = cg::parse_trajectory_csv(canonical, "a.csv");
  const cg::TrajectorySet b = cg::parse_trajectory_csv(shuffled, "b.csv");
  check_identical(a, b);
  REQUIRE(a.trajectories.size() == 2);
  CHECK(a.trajectories[0].episode == 0);
  CHECK(a.trajectories[0].agent == 7);
  CHECK(a.trajectories[1].points[0].step == 0);
  CHECK(a.trajectories[1].points[1].position == cg::Vec2{1.5, 2.5});
  CHECK(a.trajectories[1].group == 3);
  CHECK(a.episodes() == std::vector<int>{0, 1});
  CHECK(a.episode(1).size() == 1);
  CHECK(a.episode(1)[0]->agent == 2);
  CHECK(a.episode(5).empty());
  CHECK(a.time_step() == 0.25);
  // A UTF-8 byte-order mark before the header is skipped; integer-valued reals are integers.
  const cg::TrajectorySet c =
      cg::parse_trajectory_csv("\xEF\xBB\xBF" + kHeader + "\n0,1.0,2e0,0,1,2,0,0,3,4,0.3\n", "c");
  CHECK(c.trajectories[0].agent == 1);
  CHECK(c.trajectories[0].points[0].step == 2);
  CHECK_FALSE(c.has_group);
  CHECK(c.trajectories[0].group == -1);
}

TEST_CASE("every malformed CSV class is reported at its exact line and column") {
  const std::string H = kHeader + "\n";
  // Empty input.
  CHECK(error_of("") == "t.csv:1:1: empty file; expected the header "
                        "episode,agent,step,t,x,y,vx,vy,goal_x,goal_y,radius[,group]");
  CHECK(error_of(" \n\t\r\n").rfind("t.csv:1:1: empty file", 0) == 0);
  // Header problems.
  CHECK(error_of("episode,agent,step,t,x,y,vy,goal_x,goal_y,radius\n0,0,0,0,1,2,0,3,4,0.3\n") ==
        "t.csv:1:1: missing column 'vx'; required columns: episode,agent,step,t,x,y,vx,vy,goal_x,goal_y,radius "
        "(any order), optional: group");
  CHECK(error_of(kHeader + ",x\n" + kRow + ",1\n") ==
        "t.csv:1:53: duplicate column 'x' (also column 22); each column may appear once");
  CHECK(error_of(H) == "t.csv:2:1: no data rows; expected one row per agent per step after the header");
  // Values.
  CHECK(error_of(H + "0,0,0,0,1,abc,0,0,3,4,0.3\n") == "t.csv:2:11: 'abc' in column 'y' is not a number");
  CHECK(error_of(H + "0,0,0,0,1,2,nan,0,3,4,0.3\n") ==
        "t.csv:2:13: 'nan' in column 'vx' is not finite; expected a finite number");
  CHECK(error_of(H + "0,0,0,0,1,2,0,-inf,3,4,0.3\n") ==
        "t.csv:2:15: '-inf' in column 'vy' is not finite; expected a finite number");
  CHECK(error_of(H + "0,0,0,0,1e999,2,0,0,3,4,0.3\n") ==
        "t.csv:2:9: '1e999' in column 'x' is out of range; expected a finite number");
  CHECK(error_of(H + "0,0,0,0,,2,0,0,3,4,0.3\n") == "t.csv:2:9: empty value in column 'x'; expected a number");
  CHECK(error_of(H + "0,0,0,0,1,2,0,0,3,4,0.3x\n") == "t.csv:2:21: '0.3x' in column 'radius' is not a number");
  CHECK(error_of(H + "0,0,1.5,0,1,2,0,0,3,4,0.3\n") ==
        "t.csv:2:5: '1.5' in column 'step' is not allowed; expected an integer >= 0");
  CHECK(error_of(H + "0,-1,0,0,1,2,0,0,3,4,0.3\n") ==
        "t.csv:2:3: '-1' in column 'agent' is not allowed; expected an integer >= 0");
  CHECK(error_of(H + "9e9,0,0,0,1,2,0,0,3,4,0.3\n") ==
        "t.csv:2:1: '9e9' in column 'episode' is not allowed; expected an integer >= 0");
  CHECK(error_of(H + "0,0,0,0,1,2,0,0,3,4,0\n") ==
        "t.csv:2:21: '0' in column 'radius' is not allowed; expected a radius > 0 (m)");
  CHECK(error_of(kHeader + ",group\n" + kRow + ",-2\n") ==
        "t.csv:2:25: '-2' in column 'group' is not allowed; expected an integer >= -1");
  // Field counts: too few points past the end of the line, too many at the first extra field.
  CHECK(error_of(H + "0,0,0,0,1,2,0,0,3,4\n") == "t.csv:2:20: row has 10 fields; the header has 11");
  CHECK(error_of(H + kRow + ",7\n") == "t.csv:2:25: row has 12 fields; the header has 11");
  // Duplicate (episode, agent, step): the later row, at its step field.
  CHECK(error_of(H + kRow + "\n0,1,0,0,1,2,0,0,3,4,0.3\n" + kRow + "\n") ==
        "t.csv:4:5: duplicate row for episode 0, agent 0, step 0 (first at line 2); "
        "each (episode, agent, step) may appear once");
  // Line numbers count blank lines and CRLF endings; columns point at the first non-blank byte.
  CHECK(error_of(kHeader + "\r\n\r\n" + kRow + "\r\n0,0,1,0, zz ,2,0,0,3,4,0.3\r\n") ==
        "t.csv:4:10: 'zz' in column 'x' is not a number");
  // Unprintable bytes are escaped in messages.
  CHECK(error_of(H + "0,0,0,0,\x01\xff,2,0,0,3,4,0.3\n") == "t.csv:2:9: '\\x01\\xff' in column 'x' is not a number");
  // A missing file names the file.
  CHECK_THROWS_AS(cg::read_trajectory_csv("/nonexistent/dir/t.csv"), cg::InputError);
}

TEST_CASE("a header of too many columns is refused at the limit") {
  // A million columns: the line is past sim/util/csv.h's line limit before it is split.
  std::string huge = kHeader;
  for (int i = 0; i < 1000000; ++i) huge += ",c";
  CHECK(error_of(huge + "\n") == "t.csv:1:1048577: line is 2000051 bytes long; at most 1048576 are allowed");
  // 2000 columns fit the line limit; the header's own limit refuses them at column 1025.
  std::string wide = kHeader;
  for (int i = 0; i < 2000 - 11; ++i) wide += ",c";
  CHECK(error_of(wide + "\n") == "t.csv:1:" + std::to_string(kHeader.size() + 2 + 2 * (1024 - 11)) +
                                     ": the header has 2000 columns; allowed: at most 1024");
}

TEST_CASE("garbage bytes never crash the reader: it parses or throws InputError") {
  const std::string valid = cg::read_file(std::string(CROWDGAIL_TESTS_DIR) + "/data/traj/known_events.csv");
  std::mt19937_64 rng(20240601);
  const std::string alphabet = "0123456789.,-+eE \t\r\nnaifx";
  int parsed = 0, rejected = 0;
  for (int iter = 0; iter < 3000; ++iter) {
    std::string text;
    switch (iter % 3) {
      case 0: {  // random bytes
        const int len = static_cast<int>(rng() % 300);
        for (int k = 0; k < len; ++k) text += static_cast<char>(rng() & 0xff);
        break;
      }
      case 1: {  // CSV-like characters after a valid header
        text = kHeader + "\n";
        const int len = static_cast<int>(rng() % 300);
        for (int k = 0; k < len; ++k) text += alphabet[rng() % alphabet.size()];
        break;
      }
      default: {  // mutations of a valid file
        text = valid;
        const int edits = 1 + static_cast<int>(rng() % 4);
        for (int k = 0; k < edits && !text.empty(); ++k) {
          const std::size_t at = rng() % text.size();
          switch (rng() % 3) {
            case 0: text[at] = static_cast<char>(rng() & 0xff); break;
            case 1: text.erase(at, 1 + rng() % 8); break;
            default: text.insert(at, 1, alphabet[rng() % alphabet.size()]); break;
          }
        }
      }
    }
    try {
      cg::parse_trajectory_csv(text, "g.csv");
      ++parsed;
    } catch (const cg::InputError& e) {
      ++rejected;
      CHECK(e.where().file == "g.csv");
      CHECK(e.where().line >= 1);
      CHECK(e.where().column >= 1);
    }
  }
  CHECK(parsed > 0);
  CHECK(rejected > 0);
}

TEST_CASE("writer: rows formatted in pieces on several threads give the same bytes as one thread") {
  // 300 episodes of 3 agents, 1-30 steps each: about 14,000 rows, several pieces of whole episodes.
  std::mt19937_64 rng(21);
  cg::TrajectorySet set;
  for (int ep = 0; ep < 300; ++ep) {
    for (int agent = 0; agent < 3; ++agent) {
      cg::AgentTrajectory tr;
      tr.episode = ep;
      tr.agent = agent;
      tr.goal = {awkward(rng), awkward(rng)};
      tr.radius = 0.3;
      const int steps = 1 + static_cast<int>(rng() % 30);
      for (int s = 0; s < steps; ++s)
        tr.points.push_back({s, 0.25 * s, {awkward(rng), awkward(rng)}, {awkward(rng), awkward(rng)}});
      set.trajectories.push_back(tr);
    }
  }
  const std::string one = cg::format_trajectory_csv(set, 1);
  for (int threads : {2, 3, 8}) CHECK(cg::format_trajectory_csv(set, threads) == one);
  check_identical(set, cg::parse_trajectory_csv(one, "mem.csv"));
  const fs::path dir = cg::test::fresh_dir("trajectory_pieces");
  const std::string path = (dir / "traj.csv").string();
  cg::write_trajectory_csv(path, set, 2);
  CHECK(cg::read_file(path) == one);
  fs::remove_all(dir);
}
