// Scenes: parsing of every shipped scene, every class of invalid input with its exact
// FILE:LINE:COLUMN, generator rules and determinism, CrowdNav's reference cases bit for
// bit, a no-crash fuzz over mutated scene files, and `crowdgail scene check/show` end to end.
#include <doctest/doctest.h>

#include <sys/wait.h>

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "sim/scene.h"
#include "sim/scene_geometry.h"
#include "sim/util/atomic_file.h"
#include "sim/util/errors.h"
#include "sim/util/numpy_random.h"
#include "temp_dir.h"

namespace fs = std::filesystem;

namespace {

const std::string kScenes = CROWDGAIL_SCENES_DIR;
const std::string kBad = std::string(CROWDGAIL_TESTS_DIR) + "/data/scenes";
const std::string kReference = std::string(CROWDGAIL_TESTS_DIR) + "/data/crowdnav_reference";

const std::vector<std::string> kShipped = {"circle_crossing",          "square_crossing", "group_crossing",
                                           "crowdnav_circle_crossing", "corridor",        "bottleneck"};

std::string scene_path(const std::string& name) { return kScenes + "/" + name + ".toml"; }

/// The message of the InputError thrown by `f`, or "" when none is thrown.
template <class F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const cg::InputError& e) {
    return e.what();
  }
  return "";
}

std::string parse_error(const std::string& text) {
  return error_of([&] { cg::parse_scene(text, "t.toml"); });
}

/// Splits one CSV line (no quoting in the reference files).
std::vector<std::string> split_csv(const std::string& line) {
  std::vector<std::string> out;
  std::stringstream ss(line);
  std::string cell;
  while (std::getline(ss, cell, ',')) out.push_back(cell);
  return out;
}

std::vector<std::map<std::string, std::string>> read_csv(const std::string& path) {
  std::ifstream in(path);
  REQUIRE(in.good());
  std::string line;
  std::getline(in, line);
  const auto header = split_csv(line);
  std::vector<std::map<std::string, std::string>> rows;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    const auto cells = split_csv(line);
    REQUIRE(cells.size() == header.size());
    std::map<std::string, std::string> row;
    for (std::size_t i = 0; i < cells.size(); ++i) row[header[i]] = cells[i];
    rows.push_back(row);
  }
  return rows;
}

double num(const std::string& s) { return std::strtod(s.c_str(), nullptr); }

/// Every placement invariant a resolved episode must satisfy.
void check_placement(const cg::Scene& scene, const std::vector<cg::AgentDef>& agents) {
  for (std::size_t i = 0; i < agents.size(); ++i) {
    const auto& a = agents[i];
    CHECK(a.id == static_cast<int>(i));
    CHECK(cg::is_finite(a.start));
    CHECK(cg::is_finite(a.goal));
    if (scene.bounds) {
      CHECK(cg::disc_in_bounds(*scene.bounds, a.start, a.radius));
      CHECK(cg::disc_in_bounds(*scene.bounds, a.goal, a.radius));
    }
    for (const auto& o : scene.obstacles) {
      CHECK_FALSE(cg::disc_hits_obstacle(o, a.start, a.radius));
      CHECK_FALSE(cg::disc_hits_obstacle(o, a.goal, a.radius));
    }
    for (std::size_t j = 0; j < i; ++j) CHECK(cg::norm(a.start - agents[j].start) >= a.radius + agents[j].radius);
  }
}

int run(const std::string& cmd) {
  const int status = std::system(cmd.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

}  // namespace

TEST_CASE("every shipped scene parses and places its agents") {
  const std::map<std::string, std::size_t> expected_agents = {{"circle_crossing", 5}, {"square_crossing", 5},
                                                              {"group_crossing", 10}, {"crowdnav_circle_crossing", 6},
                                                              {"corridor", 12},       {"bottleneck", 8}};
  for (const auto& name : kShipped) {
    CAPTURE(name);
    const cg::Scene scene = cg::load_scene(scene_path(name));
    CHECK(scene.name == name);
    CHECK(scene.time_step == 0.25);
    CHECK(scene.substeps == 4);
    CHECK(scene.comfort_distance == 0.2);
    for (std::uint64_t seed = 0; seed < 50; ++seed) {
      const auto agents = cg::resolve_agents(scene, seed);
      CHECK(agents.size() == expected_agents.at(name));
      check_placement(scene, agents);
    }
  }
  const cg::Scene corridor = cg::load_scene(scene_path("corridor"));
  REQUIRE(corridor.bounds);
  CHECK(corridor.bounds->xmax - corridor.bounds->xmin == 12.0);
  CHECK(corridor.bounds->ymax - corridor.bounds->ymin == 3.0);
  CHECK(corridor.obstacles.size() == 2);
  CHECK(corridor.generators.size() == 2);
  CHECK(cg::load_scene(scene_path("bottleneck")).obstacles.size() == 6);
}

TEST_CASE("defaults, overrides and obstacle geometry") {
  const cg::Scene s = cg::parse_scene(R"(
comfort_distance = 0.3
[orca]
time_horizon = 2.5
max_neighbors = 4
[social_force]
relaxation_time = 0.4
[agent_defaults]
radius = 0.25
controller = "social_force"
[[obstacles]]
type = "polygon"
vertices = [[0, 10], [0, 11], [1, 10]]  # clockwise: stored counter-clockwise
[[obstacles]]
type = "box"
center = [5, 5]
size = [2, 1]
angle = 90
[[obstacles]]
type = "segment"
from = [-3, 8]
to = [3, 8]
[[agents]]
start = [0, 0]
goal = [2, 0]
[[agents]]
start = [1, 1]
goal = [2, 2]
v_pref = 1.5
visible = false
group = 3
on_goal = "remove"
)",
                                      "dir/my_scene.toml");
  CHECK(s.name == "my_scene");
  CHECK(s.path == "dir/my_scene.toml");
  CHECK(s.time_step == 0.25);
  CHECK(s.time_limit == 25.0);
  CHECK(s.orca.time_horizon == 2.5);
  CHECK(s.orca.max_neighbors == 4);
  CHECK(s.orca.neighbor_dist == 10.0);
  CHECK(s.social_force.relaxation_time == 0.4);
  REQUIRE(s.agents.size() == 2);
  CHECK(s.agents[0].radius == 0.25);
  CHECK(s.agents[0].controller == "social_force");
  CHECK(s.agents[0].comfort_distance == 0.3);
  CHECK(s.agents[0].on_goal == cg::OnGoal::Stop);
  CHECK(s.agents[1].v_pref == 1.5);
  CHECK_FALSE(s.agents[1].visible);
  CHECK(s.agents[1].group == 3);
  CHECK(s.agents[1].on_goal == cg::OnGoal::Remove);
  REQUIRE(s.obstacles.size() == 3);
  const auto& tri = s.obstacles[0].vertices;
  REQUIRE(tri.size() == 3);
  double area2 = 0;
  for (std::size_t i = 0; i < 3; ++i) area2 += cg::det(tri[i], tri[(i + 1) % 3]);
  CHECK(area2 == doctest::Approx(1.0));  // positive: counter-clockwise
  const auto& box = s.obstacles[1];
  CHECK(box.kind == cg::Obstacle::Kind::Box);
  REQUIRE(box.vertices.size() == 4);
  // Rotated by 90 degrees the 2 x 1 box spans 1 m in x and 2 m in y.
  CHECK(cg::obstacle_signed_distance(box, {5.0, 5.0}) == doctest::Approx(-0.5));
  CHECK(cg::obstacle_signed_distance(box, {5.0, 7.0}) == doctest::Approx(1.0));
  CHECK(cg::obstacle_signed_distance(box, {7.0, 5.0}) == doctest::Approx(1.5));
  CHECK(cg::obstacle_signed_distance(s.obstacles[2], {0.0, 9.0}) == doctest::Approx(1.0));
  CHECK(std::string(cg::to_string(cg::OnGoal::Continue)) == "continue");
  const auto agents = cg::resolve_agents(s, 7);
  REQUIRE(agents.size() == 2);
  CHECK(agents[1].start == cg::Vec2{1, 1});
}

TEST_CASE("each class of invalid scene names its file, line and column") {
  struct Case {
    const char* file;
    const char* where;  // LINE:COLUMN
    const char* text;   // part of the message
  };
  const Case cases[] = {
      {"unknown_key", "7:1", "unknown key 'radus' in [[agents]]; did you mean 'radius'?"},
      {"wrong_type", "3:13", "time_step must be a number (s); got a string"},
      {"non_finite", "3:14", "time_limit must be a finite number; got nan"},
      {"negative_size", "7:14", "size[1] must be > 0 (m); got -0.5"},
      {"negative_radius", "6:10", "radius must be > 0 (m); got -0.3"},
      {"start_in_wall", "10:9", "start (0.5, 0.2) of agent 0 (radius 0.3 m) overlaps the obstacle defined at "},
      {"overlapping_starts", "10:9", "start (0.4, 0) of agent 1 overlaps the start of agent 0"},
      {"goal_out_of_bounds", "12:8", "goal (6, 0) of agent 0 (radius 0.3 m) is outside the bounds"},
      {"bad_enum", "5:14", "unknown controller 'orcaa'; did you mean 'orca'? allowed: orca, social_force"},
      {"bad_on_goal", "6:11", "unknown on_goal 'vanish'; did you mean 'stop'? allowed: stop, continue, remove"},
      {"bad_kind", "5:8", "unknown kind 'circle_crosing'; did you mean 'circle_crossing'?"},
      {"wrong_kind_key", "6:1", "key 'square_width' is not a parameter of circle_crossing"},
      {"concave_polygon", "6:49", "polygon is not strictly convex at vertex (2, 1)"},
      {"invalid_toml", "3:18", "invalid TOML: "},
  };
  for (const auto& c : cases) {
    CAPTURE(c.file);
    const std::string path = kBad + "/" + c.file + ".toml";
    const std::string msg = error_of([&] { cg::load_scene(path); });
    CHECK(msg.rfind(path + ":" + c.where + ": ", 0) == 0);
    CHECK(msg.find(c.text) != std::string::npos);
    if (msg.rfind(path + ":" + c.where + ": ", 0) != 0 || msg.find(c.text) == std::string::npos) MESSAGE(msg);
  }
  // Parses, but its agents cannot be placed: resolve_agents says where the generator is.
  const std::string impossible = kBad + "/impossible_placement.toml";
  const cg::Scene s = cg::load_scene(impossible);
  const std::string msg = error_of([&] { cg::resolve_agents(s, 0); });
  CHECK(msg.rfind(impossible + ":4:1: circle_crossing generator could not place agent", 0) == 0);
}

TEST_CASE("more invalid input, inline") {
  const auto agent = std::string("\n[[agents]]\nstart = [0, 0]\ngoal = [1, 0]\n");
  CHECK(parse_error("time_step = -0.25" + agent).rfind("t.toml:1:13: time_step must be > 0 (s); got -0.25", 0) == 0);
  CHECK(parse_error("time_step = 0" + agent).rfind("t.toml:1:13: time_step must be > 0", 0) == 0);
  CHECK(parse_error("substeps = 2.5" + agent).rfind("t.toml:1:12: substeps must be an integer; got a floating", 0) ==
        0);
  CHECK(parse_error("substeps = 0" + agent).rfind("t.toml:1:12: substeps = 0 is out of range; allowed: 1 to 1000", 0) ==
        0);
  CHECK(parse_error("time_limit = inf" + agent).rfind("t.toml:1:14: time_limit must be a finite number; got inf", 0) ==
        0);
  CHECK(parse_error("tme_step = 0.25" + agent)
            .rfind("t.toml:1:1: unknown key 'tme_step' in the top level; did you mean 'time_step'?", 0) == 0);
  CHECK(parse_error("[orca]\ntime_horizn = 5" + agent)
            .rfind("t.toml:2:1: unknown key 'time_horizn' in [orca]; did you mean 'time_horizon'?", 0) == 0);
  CHECK(parse_error("[bounds]\nxmin = 1\nymin = 0\nxmax = 0\nymax = 1" + agent)
            .rfind("t.toml:4:8: xmax must be > xmin", 0) == 0);
  CHECK(parse_error("[bounds]\nxmin = 0\nymin = 0\nxmax = 1" + agent)
            .rfind("t.toml:1:1: missing required key 'ymax' in [bounds]", 0) == 0);
  CHECK(parse_error("[[agents]]\nstart = [0, 0]\n").rfind("t.toml:1:1: missing required key 'goal' in [[agents]]", 0) ==
        0);
  CHECK(parse_error("[[agents]]\nstart = [0, 0, 1]\ngoal = [1, 0]\n")
            .rfind("t.toml:2:9: start must be an array of 2 numbers", 0) == 0);
  CHECK(
      parse_error("[[agents]]\nstart = [0, 'x']\ngoal = [1, 0]\n").rfind("t.toml:2:13: start[1] must be a number", 0) ==
      0);
  CHECK(parse_error("[[agents]]\nstart = [0, 0]\ngoal = [1, 0]\nv_pref = 0\n")
            .rfind("t.toml:4:10: v_pref must be > 0 (m/s)", 0) == 0);
  CHECK(parse_error("[[agents]]\nstart = [0, 0]\ngoal = [1, 0]\nvisible = 1\n")
            .rfind("t.toml:4:11: visible must be true or false", 0) == 0);
  CHECK(parse_error("[[agents]]\nstart = [0, 0]\ngoal = [1e300, 0]\n")
            .rfind("t.toml:3:9: goal[0] = 1e+300 is too large", 0) == 0);
  CHECK(parse_error("agents = 3").rfind("t.toml:1:10: agents must be an array of tables", 0) == 0);
  CHECK(parse_error("name = 'x'").rfind("t.toml:1:1: the scene has no agents", 0) == 0);
  CHECK(parse_error("[[obstacles]]\ntype = 'circle'" + agent)
            .rfind("t.toml:2:8: unknown type 'circle'; did you mean", 0) == 0);
  CHECK(parse_error("[[obstacles]]\ntype = 'box'\ncenter = [5, 5]\nsize = [1, 1]\nvertices = [[0, 0]]" + agent)
            .rfind("t.toml:5:1: key 'vertices' is not used by a box obstacle; allowed keys: type, center, size, angle",
                   0) == 0);
  CHECK(parse_error("[[obstacles]]\ntype = 'segment'\nfrom = [5, 5]\nto = [5, 5]" + agent)
            .rfind("t.toml:4:6: segment has length 0 m", 0) == 0);
  CHECK(parse_error("[[obstacles]]\ntype = 'polygon'\nvertices = [[0, 5], [1, 5], [2, 5]]" + agent)
            .rfind("t.toml:3:12: polygon has zero area", 0) == 0);
  CHECK(parse_error("[[obstacles]]\ntype = 'polygon'\nvertices = [[5, 5], [6, 5]]" + agent)
            .rfind("t.toml:3:12: vertices must be an array of 3 to 8 points", 0) == 0);
  // A pentagram turns left at every vertex but winds twice: not a simple polygon.
  CHECK(parse_error("[[obstacles]]\ntype = 'polygon'\nvertices = [[10, 0], [-8.09, 5.88], [3.09, -9.51], [3.09, 9.51], "
                    "[-8.09, -5.88]]\n"
                    "[[agents]]\nstart = [20, 20]\ngoal = [21, 20]\n")
            .rfind("t.toml:3:12: polygon edges cross each other", 0) == 0);
  CHECK(parse_error("[[obstacles]]\ntype = 'segment'\nfrom = [-1, 0.1]\nto = [1, 0.1]" + agent)
            .rfind("t.toml:6:9: start (0, 0) of agent 0 (radius 0.3 m) overlaps the obstacle defined at t.toml:1:1",
                   0) == 0);
  CHECK(parse_error("[[generators]]\nkind = 'group_crossing'\nnum_agents = 5\ngroup_size_min = 3\ngroup_size_max = 4\n")
            .rfind("t.toml:3:14: 5 people cannot be split into groups of 3 to 4", 0) == 0);
  CHECK(parse_error("[[generators]]\nkind = 'group_crossing'\ngroup_spacing = 0.5\n")
            .rfind("t.toml:3:17: group_spacing 0.5 m would make members", 0) == 0);
  CHECK(
      parse_error("[[generators]]\nkind = 'region_flow'\nregion_min = [0, 0]\nregion_max = [1, 1]\ngoal_min = [2, 0]\n")
          .rfind("t.toml:1:1: missing required key 'goal_max' in a region_flow generator", 0) == 0);
  CHECK(parse_error("[[generators]]\nkind = 'region_flow'\nregion_min = [0, 0]\nregion_max = [1, 0]\ngoal_min = [2, "
                    "0]\ngoal_max = [3, 1]\n")
            .rfind("t.toml:4:14: region_max (1, 0) must exceed region_min (0, 0)", 0) == 0);
  CHECK(
      parse_error("[[generators]]\nkind = 'crowdnav_circle_crossing'\nnum_agent = 5\n")
          .rfind(
              "t.toml:3:1: unknown key 'num_agent' in a crowdnav_circle_crossing generator; did you mean 'num_agents'?",
              0) == 0);
  CHECK(parse_error("[[generators]]\nkind = 'circle_crossing'\nnum_agents = 0\n")
            .rfind("t.toml:3:14: num_agents = 0 is out of range", 0) == 0);
  CHECK(parse_error("[[generators]]\nradius = 0.3\n")
            .rfind("t.toml:1:1: missing required key 'kind' in [[generators]]", 0) == 0);
}

TEST_CASE("hostile but valid scenes stop at a named limit before any work") {
  const auto agent = std::string("\n[[agents]]\nstart = [0, 0]\ngoal = [1, 0]\n");
  // 1e12 s would be 4e12 control steps; 1e6 substeps is out of range of its own.
  CHECK(parse_error("time_limit = 1e12" + agent) ==
        "t.toml:1:14: time_limit = 1e+12 is too large; allowed magnitude is at most 1e+06");
  CHECK(parse_error("time_limit = 1e6" + agent)
            .rfind("t.toml:1:14: time_limit / time_step = 4000000 control steps of 4 substeps is too long an episode; "
                   "allowed: at most 100000 control steps and 1000000 Box2D steps",
                   0) == 0);
  CHECK(parse_error("time_step = 1e-6\ntime_limit = 1" + agent)
            .rfind("t.toml:2:14: time_limit / time_step = 1000000 control steps", 0) == 0);
  CHECK(parse_error("time_limit = 25000\nsubsteps = 1000" + agent)
            .rfind("t.toml:1:14: time_limit / time_step = 100000 control steps of 1000 substeps is too long", 0) == 0);
  CHECK(parse_error("time_limit = 25000" + agent) == "");  // 100000 steps of 4 substeps: allowed
  CHECK(parse_error("substeps = 1000000" + agent)
            .rfind("t.toml:1:12: substeps = 1000000 is out of range; allowed: 1 to 1000", 0) == 0);
  // Agents: a billion in one generator, or 100001 over two.
  CHECK(parse_error("[[generators]]\nkind = 'circle_crossing'\nnum_agents = 1000000000\n")
            .rfind("t.toml:3:14: num_agents = 1000000000 is out of range; allowed: 1 to 100000", 0) == 0);
  CHECK(parse_error("[[generators]]\nkind = 'circle_crossing'\nnum_agents = 60000\n"
                    "[[generators]]\nkind = 'square_crossing'\nnum_agents = 40001\n")
            .rfind("t.toml:6:14: the scene would have up to 100001 agents; allowed: at most 100000 per scene", 0) == 0);
  CHECK(parse_error(
            "[[generators]]\nkind = 'group_crossing'\nnum_groups = 50000\ngroup_size_min = 1\ngroup_size_max = 3\n")
            .rfind("t.toml:3:14: the scene would have up to 150000 agents", 0) == 0);
}

TEST_CASE("numpy's legacy random_sample, bit for bit") {
  std::mt19937 g(1000);
  CHECK(g() == 2807145907u);
  CHECK(g() == 882709079u);
  cg::NumpyRandom r(1000);
  CHECK(r.random_sample() == 0.6535895854646095);
  // Every draw CrowdNav's generator consumed for cases 0..19, in order.
  const auto draws = read_csv(kReference + "/draws.csv");
  REQUIRE(draws.size() == 161);
  std::map<int, cg::NumpyRandom> streams;
  int checked = 0;
  for (const auto& d : draws) {
    const int seed = std::stoi(d.at("seed"));
    auto it = streams.try_emplace(seed, static_cast<std::uint32_t>(seed)).first;
    for (const char* col : {"u_angle", "u_px_noise", "u_py_noise"}) {
      const double u = it->second.random_sample();
      CHECK(u == num(d.at(col)));
      ++checked;
    }
  }
  CHECK(checked == 483);
}

TEST_CASE("crowdnav_circle_crossing reproduces every CrowdNav reference case bit for bit") {
  const cg::Scene scene = cg::load_scene(scene_path("crowdnav_circle_crossing"));
  cg::Scene no_robot = scene;
  no_robot.generators.at(0).include_robot = false;
  const auto rows = read_csv(kReference + "/cases.csv");
  REQUIRE(rows.size() == 120);
  std::map<int, std::vector<std::map<std::string, std::string>>> by_seed;
  for (const auto& row : rows) by_seed[std::stoi(row.at("seed"))].push_back(row);
  REQUIRE(by_seed.size() == 20);
  int agents_checked = 0;
  for (const auto& [seed, expected] : by_seed) {
    const int case_seed = seed;  // clang 14 cannot capture a structured binding
    CAPTURE(case_seed);
    const auto agents = cg::resolve_agents(scene, static_cast<std::uint64_t>(seed));
    REQUIRE(agents.size() == expected.size());
    for (const auto& row : expected) {
      const auto& a = agents.at(std::stoi(row.at("agent")));
      CHECK(a.role == row.at("role"));
      CHECK(a.start.x == num(row.at("px")));
      CHECK(a.start.y == num(row.at("py")));
      CHECK(a.goal.x == num(row.at("gx")));
      CHECK(a.goal.y == num(row.at("gy")));
      CHECK(a.radius == num(row.at("radius")));
      CHECK(a.v_pref == num(row.at("v_pref")));
      ++agents_checked;
    }
    CHECK(agents[0].role == "robot");
    CHECK_FALSE(agents[0].visible);
    CHECK(agents[1].visible);
    CHECK(agents[1].on_goal == cg::OnGoal::Continue);
    // Leaving the robot out keeps the humans identical: it still blocks their spawns.
    const auto humans = cg::resolve_agents(no_robot, static_cast<std::uint64_t>(seed));
    REQUIRE(humans.size() == agents.size() - 1);
    for (std::size_t i = 0; i < humans.size(); ++i) {
      CHECK(humans[i].id == static_cast<int>(i));
      CHECK(humans[i].role == "human");
      CHECK(humans[i].start == agents[i + 1].start);
      CHECK(humans[i].goal == agents[i + 1].goal);
    }
  }
  CHECK(agents_checked == 120);
  CHECK_THROWS_AS(cg::resolve_agents(scene, 1ull << 32), cg::InputError);
}

TEST_CASE("resolve_agents is deterministic in the seed") {
  for (const auto& name : kShipped) {
    CAPTURE(name);
    const cg::Scene scene = cg::load_scene(scene_path(name));
    const auto a = cg::resolve_agents(scene, 42);
    const auto b = cg::resolve_agents(cg::load_scene(scene_path(name)), 42);
    const auto c = cg::resolve_agents(scene, 43);
    REQUIRE(a.size() == b.size());
    bool differs = false;
    for (std::size_t i = 0; i < a.size(); ++i) {
      CHECK(std::memcmp(&a[i].start, &b[i].start, sizeof(cg::Vec2)) == 0);
      CHECK(std::memcmp(&a[i].goal, &b[i].goal, sizeof(cg::Vec2)) == 0);
      CHECK(a[i].group == b[i].group);
      if (i < c.size() && a[i].role == "human" && !(a[i].start == c[i].start)) differs = true;
    }
    CHECK(differs);
    // 64-bit seeds work too (numpy's 32-bit limit only binds CrowdNav's mode).
    if (name != "crowdnav_circle_crossing") CHECK(cg::resolve_agents(scene, 1ull << 40).size() == a.size());
  }
}

TEST_CASE("generator rules") {
  SUBCASE("circle_crossing: CrowdNav's draw order and spacing") {
    const cg::Scene scene = cg::load_scene(scene_path("circle_crossing"));
    for (std::uint32_t seed : {0u, 1u, 99u}) {
      const auto agents = cg::resolve_agents(scene, seed);
      // The first agent is never rejected: it is exactly the first three draws.
      cg::NumpyRandom r(seed);
      const double angle = r.random_sample() * 3.141592653589793 * 2;
      const double nx = (r.random_sample() - 0.5) * 1.0;
      const double ny = (r.random_sample() - 0.5) * 1.0;
      CHECK(agents[0].start == cg::Vec2{4.0 * std::cos(angle) + nx, 4.0 * std::sin(angle) + ny});
      for (std::size_t i = 0; i < agents.size(); ++i) {
        CHECK(agents[i].goal == -agents[i].start);
        CHECK(std::fabs(cg::norm(agents[i].start) - 4.0) <= std::sqrt(0.5) + 1e-12);
        for (std::size_t j = 0; j < i; ++j) {
          CHECK(cg::norm(agents[i].start - agents[j].start) >= 0.8);
          CHECK(cg::norm(agents[i].start - agents[j].goal) >= 0.8);
        }
      }
    }
  }
  SUBCASE("square_crossing: opposite sides, starts and goals apart") {
    const cg::Scene scene = cg::load_scene(scene_path("square_crossing"));
    for (std::uint32_t seed = 0; seed < 20; ++seed) {
      const auto agents = cg::resolve_agents(scene, seed);
      cg::NumpyRandom r(seed);
      const double sign = r.random_sample() > 0.5 ? -1.0 : 1.0;
      const double px = r.random_sample() * 10.0 * 0.5 * sign;
      const double py = (r.random_sample() - 0.5) * 10.0;
      CHECK(agents[0].start == cg::Vec2{px, py});
      for (std::size_t i = 0; i < agents.size(); ++i) {
        const auto& a = agents[i];
        CHECK(a.start.x * a.goal.x <= 0.0);
        CHECK(std::fabs(a.start.x) <= 5.0);
        CHECK(std::fabs(a.start.y) <= 5.0);
        CHECK(std::fabs(a.goal.x) <= 5.0);
        CHECK(std::fabs(a.goal.y) <= 5.0);
        for (std::size_t j = 0; j < i; ++j) {
          CHECK(cg::norm(a.start - agents[j].start) >= 0.8);
          CHECK(cg::norm(a.goal - agents[j].goal) >= 0.8);
        }
      }
    }
  }
  SUBCASE("group_crossing: groups of 2 to 4 keep their formation") {
    const cg::Scene scene = cg::load_scene(scene_path("group_crossing"));
    for (std::uint64_t seed = 0; seed < 30; ++seed) {
      const auto agents = cg::resolve_agents(scene, seed);
      REQUIRE(agents.size() == 10);
      std::map<int, std::vector<const cg::AgentDef*>> groups;
      for (const auto& a : agents) groups[a.group].push_back(&a);
      CHECK(groups.count(-1) == 0);
      for (const auto& [id, members] : groups) {
        CHECK(members.size() >= 2);
        CHECK(members.size() <= 4);
        const cg::Vec2 travel = members[0]->goal - members[0]->start;
        CHECK(cg::norm(travel) > 5.0);
        for (const auto* m : members) {
          // Same displacement for every member: the formation translates unchanged.
          CHECK(cg::norm((m->goal - m->start) - travel) < 1e-12);
          CHECK(cg::norm(m->start - members[0]->start) < 2.0);
        }
      }
    }
  }
  SUBCASE("region_flow: starts and goals in their regions") {
    const cg::Scene scene = cg::load_scene(scene_path("corridor"));
    for (std::uint64_t seed = 0; seed < 20; ++seed) {
      const auto agents = cg::resolve_agents(scene, seed);
      REQUIRE(agents.size() == 12);
      for (std::size_t i = 0; i < agents.size(); ++i) {
        const auto& a = agents[i];
        const bool east = i < 6;
        CHECK((east ? a.start.x <= -3.5 : a.start.x >= 3.5));
        CHECK((east ? a.goal.x >= 3.5 : a.goal.x <= -3.5));
        CHECK(std::fabs(a.start.y) <= 1.2);
        for (std::size_t j = 0; j < i; ++j) CHECK(cg::norm(a.goal - agents[j].goal) >= 0.8);
      }
    }
  }
  SUBCASE("explicit agents block generated spawns") {
    const cg::Scene s = cg::parse_scene(R"(
[[agents]]
start = [4, 0]
goal = [-4, 0]
radius = 1.0
group = 2
[[generators]]
kind = "group_crossing"
num_agents = 4
group_size_min = 2
group_size_max = 2
)",
                                        "g.toml");
    for (std::uint64_t seed = 0; seed < 20; ++seed) {
      const auto agents = cg::resolve_agents(s, seed);
      REQUIRE(agents.size() == 5);
      for (std::size_t i = 1; i < agents.size(); ++i) {
        CHECK(agents[i].group >= 3);  // ids after the explicit agents' groups
        CHECK(cg::norm(agents[i].start - agents[0].start) >= 1.0 + 0.3 + 0.2);
        CHECK(cg::norm(agents[i].start - agents[0].goal) >= 1.0 + 0.3 + 0.2);
      }
    }
  }
}

TEST_CASE("no input bytes crash the parser") {
  std::mt19937 rng(12345);
  int parsed = 0, rejected = 0;
  const auto feed = [&](const std::string& text) {
    try {
      const cg::Scene s = cg::parse_scene(text, "fuzz.toml");
      cg::resolve_agents(s, 0);
      ++parsed;
    } catch (const cg::InputError& e) {
      CHECK(std::string(e.what()).rfind("fuzz.toml", 0) == 0);
      ++rejected;
    }
    // Any other exception type escapes and fails the test.
  };
  for (const auto& name : kShipped) {
    const std::string text = cg::read_file(scene_path(name));
    for (std::size_t n = 0; n <= text.size(); n += 3) feed(text.substr(0, n));  // truncations
    for (int k = 0; k < 300; ++k) {                                             // byte flips, insertions and deletions
      std::string t = text;
      const int edits = 1 + static_cast<int>(rng() % 4);
      for (int e = 0; e < edits; ++e) {
        const std::size_t at = rng() % t.size();
        const char byte = static_cast<char>(rng() % 256);
        switch (rng() % 3) {
          case 0: t[at] = byte; break;
          case 1: t.insert(t.begin() + static_cast<std::ptrdiff_t>(at), byte); break;
          default: t.erase(at, 1 + rng() % 8); break;
        }
      }
      feed(t);
    }
  }
  for (int k = 0; k < 200; ++k) {  // binary garbage
    std::string t(rng() % 512, '\0');
    for (char& c : t) c = static_cast<char>(rng() % 256);
    feed(t);
  }
  feed(std::string(100000, '['));  // deep nesting
  feed("a = " + std::string(5000, '[') + std::string(5000, ']'));
  feed("x = \"\xff\xfe\"");
  feed(std::string("name = \"a\0b\"", 12));
  CHECK(parsed > 0);
  CHECK(rejected > 0);
}

TEST_CASE("crowdgail scene check and show, end to end") {
  const fs::path dir = cg::test::scratch_path("scene_cli");
  fs::create_directories(dir);
  const std::string out = (dir / "out.txt").string();
  const std::string bin = CROWDGAIL_BIN;
  const std::string bad = kBad + "/unknown_key.toml";
  CHECK(run(bin + " scene check " + scene_path("circle_crossing") + " " + bad + " > " + out + " 2>&1") == 2);
  std::string text = cg::read_file(out);
  CHECK(text.find(scene_path("circle_crossing") + ": ok (5 agents") != std::string::npos);
  CHECK(text.find(bad + ":7:1: unknown key 'radus' in [[agents]]; did you mean 'radius'?") != std::string::npos);

  // check also places the agents of seed 0, catching impossible placements.
  CHECK(run(bin + " scene check " + kBad + "/impossible_placement.toml > " + out + " 2>&1") == 2);
  CHECK(cg::read_file(out).find("impossible_placement.toml:4:1: circle_crossing generator could not place") !=
        std::string::npos);

  std::string all;
  for (const auto& name : kShipped) all.append(" ").append(scene_path(name));
  CHECK(run(bin + " scene check" + all + " > " + out + " 2>&1") == 0);

  CHECK(run(bin + " scene show " + scene_path("crowdnav_circle_crossing") + " --seed 1003 --json > " + out) == 0);
  const auto j = nlohmann::json::parse(cg::read_file(out));
  const auto agents = cg::resolve_agents(cg::load_scene(scene_path("crowdnav_circle_crossing")), 1003);
  CHECK(j.at("scene") == "crowdnav_circle_crossing");
  CHECK(j.at("seed") == 1003);
  CHECK(j.at("time_step") == 0.25);
  CHECK(j.at("physics") == "kinematic");  // the scene's own physics keys, as written in the file
  CHECK(j.at("episode_end") == "crowdnav_robot");
  CHECK(j.at("orca").at("arithmetic") == "float");
  CHECK(j.at("orca").at("stopped_as_obstacle") == false);
  REQUIRE(j.at("agents").size() == agents.size());
  for (std::size_t i = 0; i < agents.size(); ++i) {
    const auto& ja = j.at("agents")[i];
    CHECK(ja.size() == 8);  // exactly the keys of the schema
    CHECK(ja.at("id") == agents[i].id);
    CHECK(ja.at("start")[0].get<double>() == agents[i].start.x);  // round-trip exact
    CHECK(ja.at("start")[1].get<double>() == agents[i].start.y);
    CHECK(ja.at("goal")[0].get<double>() == agents[i].goal.x);
    CHECK(ja.at("goal")[1].get<double>() == agents[i].goal.y);
    CHECK(ja.at("radius") == agents[i].radius);
    CHECK(ja.at("v_pref") == agents[i].v_pref);
    CHECK(ja.at("controller") == agents[i].controller);
    CHECK(ja.at("visible") == agents[i].visible);
    CHECK(ja.at("group") == agents[i].group);
  }
  CHECK(run(bin + " scene show " + scene_path("group_crossing") + " --seed 5 > " + out) == 0);
  CHECK(cg::read_file(out).find("scene group_crossing") != std::string::npos);
  CHECK(run(bin + " scene show " + bad + " > " + out + " 2>&1") == 2);
  fs::remove_all(dir);
}

TEST_CASE("[orca] stopped_as_obstacle: on by default, off in the CrowdNav-compatible scene") {
  const std::string agent = "[[agents]]\nstart = [0.0, 0.0]\ngoal = [1.0, 0.0]\n";
  CHECK(cg::parse_scene(agent, "t.toml").orca.stopped_as_obstacle);
  CHECK_FALSE(cg::parse_scene("[orca]\nstopped_as_obstacle = false\n" + agent, "t.toml").orca.stopped_as_obstacle);
  CHECK(parse_error("[orca]\nstopped_as_obstacle = 1\n" + agent).find("stopped_as_obstacle must be true or false") !=
        std::string::npos);
  CHECK(cg::load_scene(scene_path("circle_crossing")).orca.stopped_as_obstacle);
  CHECK_FALSE(cg::load_scene(scene_path("crowdnav_circle_crossing")).orca.stopped_as_obstacle);
}
