// `crowdgail reproduce` end to end on a tiny budget (--budget-scale 0.001: one or two training
// iterations per model): every file is written and parses, the tables agree with the
// per-model eval JSONs (mean and std across test cases and across 2 training seeds), a
// rerun reuses every stage, a damaged output is redone alone, the human-likeness stage gives
// the same bytes with 1 and 2 threads (called as a library with 1 thread against the CLI's 2),
// and bad flags exit 2 (that the other stages give the same bytes with 1 and 2 threads is
// checked by test_crash_safety's kill test, whose killed runs use 2 threads and its
// uninterrupted run 1). The library (tools/reproduce/) directly: the report's
// command lines come from the stages' request structs, and the tables' statistics and
// per-case files are checked on hand-made numbers.
#include <doctest/doctest.h>

#include "cli_util.h"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "learning/policy.h"
#include "learning/sgan/train.h"
#include "render/figure.h"
#include "sim/trajectory.h"
#include "temp_dir.h"
#include "tools/reproduce/folder_state.h"
#include "tools/reproduce/reproduce.h"
#include "tools/reproduce/stages.h"
#include "tools/reproduce/tables.h"

using cg::test::run_cli;
using cg::test::slurp;

namespace {

namespace fs = std::filesystem;

nlohmann::json read_json(const fs::path& p) {
  std::ifstream in(p);
  return nlohmann::json::parse(in);  // throws (test failure) when it does not parse
}

/// Rows of a simple CSV (no quoting), header included.
std::vector<std::vector<std::string>> read_csv(const fs::path& p) {
  std::vector<std::vector<std::string>> rows;
  std::istringstream in(slurp(p));
  std::string line;
  while (std::getline(in, line)) {
    std::vector<std::string> f;
    std::string cell;
    std::istringstream ls(line);
    while (std::getline(ls, cell, ',')) f.push_back(cell);
    if (!line.empty() && line.back() == ',') f.emplace_back();
    rows.push_back(f);
  }
  return rows;
}

bool is_png(const fs::path& p) {
  const std::string s = slurp(p);
  return s.size() > 33 && s.compare(1, 3, "PNG") == 0 && s.compare(12, 4, "IHDR") == 0;
}

/// Last-write times of every file under `dir`, by relative path.
std::map<std::string, fs::file_time_type> mtimes(const fs::path& dir) {
  std::map<std::string, fs::file_time_type> m;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file()) m[fs::relative(e.path(), dir).string()] = e.last_write_time();
  return m;
}

const fs::path kOut = cg::test::scratch_path("reproduce");
/// The shipped zara1 split, each file cut to its first kEthLines annotations (the CI time limit:
/// the human-likeness stage trains four variants on the train files and scores every method).
const fs::path kEth = cg::test::scratch_path("eth_ucy_small");
constexpr int kEthLines = 600;
const std::string kArgs = "reproduce --out " + kOut.string() + " --quick --seeds 2 --budget-scale 0.001 --eth-windows 1 " +
                          "--eth-ucy " + kEth.string() + " --threads 2 --quiet";

void write_small_eth_ucy() {
  fs::remove_all(kEth);
  for (const char* split : {"train", "val", "test"}) {
    const fs::path from = fs::path(CROWDGAIL_ASSETS_DIR) / "eth_ucy/zara1" / split;
    fs::create_directories(kEth / "zara1" / split);
    for (const auto& f : fs::directory_iterator(from)) {
      std::istringstream in(slurp(f.path()));
      std::ofstream out(kEth / "zara1" / split / f.path().filename());
      std::string line;
      for (int n = 0; n < kEthLines && std::getline(in, line); ++n) out << line << "\n";
    }
  }
}
const char* const kAlgos[] = {"gail-trpo", "gail-ppo", "gail-ppo-padding", "memorygail", "crowdgail", "bc"};
const char* const kBaselines[] = {"straight_line", "constant_velocity", "orca", "social_force"};

double population_std(double a, double b) { return std::abs(a - b) / 2.0; }

}  // namespace

TEST_CASE("reproduce: tiny budget end to end, every file written and parsing; rerun reuses; damage is redone") {
  fs::remove_all(kOut);
  write_small_eth_ucy();
  const std::string log = cg::test::scratch_path("reproduce.log").string();
  REQUIRE_MESSAGE(run_cli(kArgs, log) == 0, slurp(log));

  // Demonstrations with the recorded seeds.
  const cg::TrajectorySet train = cg::read_trajectory_csv((kOut / "demos/train.csv").string());
  const cg::TrajectorySet test = cg::read_trajectory_csv((kOut / "demos/test.csv").string());
  CHECK(train.episodes() == std::vector<int>{0, 1, 2, 3, 4, 5, 6, 7, 8, 9});
  CHECK(test.episodes() == std::vector<int>{100, 101, 102, 103, 104, 105, 106, 107, 108, 109});
  const nlohmann::json plan = read_json(kOut / "plan.json");
  CHECK(plan["mode"] == "quick");
  CHECK(plan["training_seeds"] == nlohmann::json::array({1, 2}));
  CHECK(plan["eval_rollouts"] == 3);

  // Every model of every seed loads, with its training files.
  for (const char* algo : kAlgos)
    for (int seed : {1, 2}) {
      const fs::path m = kOut / "models" / algo / ("seed_" + std::to_string(seed));
      CAPTURE(m);
      CHECK(std::string(cg::learn::to_string(cg::learn::NavPolicy::load((m / "model.ckpt").string()).algo())) == algo);
      CHECK(fs::is_regular_file(m / "config.toml"));
      CHECK(fs::is_regular_file(m / "train_log.csv"));
      CHECK(read_json(m / "done.json")["seed"] == seed);
    }

  // Every evaluation: JSON, per-case metrics, rollouts, all 50 test trajectories.
  std::map<std::string, std::vector<nlohmann::json>> evals;
  auto check_eval = [&](const fs::path& folder, const std::string& stem, std::size_t cases) {
    CAPTURE(folder);
    const nlohmann::json j = read_json(folder / (stem + ".json"));
    CHECK(j["trajectories"] == cases);
    CHECK(read_csv(folder / (stem + "_items.csv")).size() == cases + 1);
    CHECK_FALSE(cg::read_trajectory_csv((folder / (stem + "_rollout.csv")).string()).trajectories.empty());
    return j;
  };
  for (const char* b : kBaselines)
    evals[b].push_back(check_eval(kOut / "eval" / b, "baseline", test.trajectories.size()));
  for (const char* algo : kAlgos)
    for (int seed : {1, 2})
      evals[algo].push_back(check_eval(kOut / "eval" / algo, "seed_" + std::to_string(seed), test.trajectories.size()));
  for (int seed : {1, 2})
    evals["memorygail_joint"].push_back(
        check_eval(kOut / "eval/memorygail_joint", "seed_" + std::to_string(seed), test.trajectories.size()));
  const auto straight_joint = check_eval(kOut / "eval/straight_line_joint", "baseline", test.trajectories.size());

  // Table 1: the paper's value beside ours, ours = the mean over seeds of each eval's rate.
  const auto t1 = read_csv(kOut / "table1.csv");
  REQUIRE(t1.size() == 13);  // header, 6 learned, 4 baselines, Social-GAN open loop and receding horizon
  CHECK(t1[0][0] == "method");
  CHECK(t1[0][1] == "paper_success_rate");
  CHECK(t1[0][2] == "success_rate");
  CHECK(t1[0][6] == "goal_reach_rate");  // the paper's success definition, beside ours
  std::map<std::string, std::vector<std::string>> t1rows;
  for (std::size_t i = 1; i < t1.size(); ++i) t1rows[t1[i][0]] = t1[i];
  CHECK(t1rows.at("GAIL-TRPO")[1] == "0.11");
  CHECK(t1rows.at("GAIL-PPO")[1] == "0.48");
  CHECK(t1rows.at("GAIL-PPO-Padding")[1] == "0.55");
  CHECK(t1rows.at("MemoryGAIL")[1] == "0.82");
  // Social-GAN: the paper's 0 beside its open-loop protocol only; both rows measured.
  const std::string sgan_open = "Social-GAN (paper's protocol: 8 observed + 12 predicted)";
  CHECK(t1rows.count("Social-GAN") == 0);
  CHECK(t1rows.at(sgan_open)[1] == "0");
  CHECK(t1rows.at("Social-GAN (receding horizon)")[1].empty());
  for (int seed : {1, 2}) {
    evals["social_gan_open_loop"].push_back(
        check_eval(kOut / "eval/social_gan_open_loop", "seed_" + std::to_string(seed), test.trajectories.size()));
    evals["social_gan_receding"].push_back(
        check_eval(kOut / "eval/social_gan_receding", "seed_" + std::to_string(seed), test.trajectories.size()));
    const fs::path m = kOut / "models/social_gan" / ("seed_" + std::to_string(seed));
    CHECK_NOTHROW(cg::sgan::load_generator((m / "model.ckpt").string()));
    CHECK(read_json(m / "done.json")["seed"] == seed);
  }
  const double so0 = evals["social_gan_open_loop"][0]["goal_reach_rate"],
               so1 = evals["social_gan_open_loop"][1]["goal_reach_rate"];
  CHECK(std::stod(t1rows.at(sgan_open)[6]) == doctest::Approx((so0 + so1) / 2).epsilon(1e-12));
  const double mg0 = evals["memorygail"][0]["success_rate"], mg1 = evals["memorygail"][1]["success_rate"];
  CHECK(std::stod(t1rows.at("MemoryGAIL")[2]) == doctest::Approx((mg0 + mg1) / 2).epsilon(1e-12));
  CHECK(std::stod(t1rows.at("MemoryGAIL")[3]) == doctest::Approx(population_std(mg0, mg1)).epsilon(1e-9));
  const double mg_reach0 = evals["memorygail"][0]["goal_reach_rate"], mg_reach1 = evals["memorygail"][1]["goal_reach_rate"];
  CHECK(std::stod(t1rows.at("MemoryGAIL")[6]) == doctest::Approx((mg_reach0 + mg_reach1) / 2).epsilon(1e-12));
  CHECK(mg_reach0 >= mg0);  // collisions are not subtracted from the paper's definition
  CHECK(std::stod(t1rows.at("ORCA (expert)")[2]) == doctest::Approx(evals["orca"][0]["success_rate"].get<double>()));
  CHECK(fs::file_size(kOut / "table1.md") > 100);

  // Figure CSVs in the renderer's chart format.
  const auto f3 = cg::render::read_chart_csv((kOut / "figure3.csv").string());
  CHECK(f3.size() == 16);  // GAIL-TRPO, GAIL-PPO, 4 baselines, Social-GAN open loop and receding x ADE, FDE
  for (const auto& bar : f3) {
    if (bar.method == "Straight line" && bar.metric == "ade") {
      // One run: the mean and the std across test cases are the eval JSON's.
      CHECK(bar.mean == doctest::Approx(evals["straight_line"][0]["ade"].get<double>()).epsilon(1e-12));
      CHECK(bar.std == doctest::Approx(evals["straight_line"][0]["ade_std"].get<double>()).epsilon(1e-12));
    }
    if (bar.method == "GAIL-PPO" && bar.metric == "fde") {
      const double a = evals["gail-ppo"][0]["fde"], b = evals["gail-ppo"][1]["fde"];
      CHECK(bar.mean == doctest::Approx((a + b) / 2).epsilon(1e-12));
    }
  }
  const auto f4 = cg::render::read_chart_csv((kOut / "figure4.csv").string());
  CHECK(f4.size() == 6);  // MemoryGAIL, GAIL-PPO-Padding, GAIL-PPO x ADE, FDE
  const auto social = cg::render::read_chart_csv((kOut / "social.csv").string());
  CHECK(social.size() == 21);  // with, without and straight line --joint x 7 metrics
  bool straight_row = false;
  for (const auto& bar : social)
    if (bar.method == "Straight line --joint (same condition)" && bar.metric == "ade") {
      straight_row = true;
      CHECK(bar.mean == doctest::Approx(straight_joint["ade"].get<double>()));
    }
  CHECK(straight_row);
  const auto f3rows = read_csv(kOut / "figure3.csv");
  CHECK(f3rows[0] == std::vector<std::string>{"method", "metric", "mean", "std", "std_seeds", "cases", "seeds"});

  // ETH/UCY (--eth-ucy: the cut copy of zara1).
  const cg::TrajectorySet eth = cg::read_trajectory_csv((kOut / "eth_ucy/test.csv").string());
  CHECK(eth.episodes().size() == 1);
  CHECK(cg::read_trajectory_csv((kOut / "eth_ucy/test.csv").string()).time_step() == doctest::Approx(0.4));
  CHECK(cg::render::read_chart_csv((kOut / "eth_ucy.csv").string()).size() == 36);  // 6 methods x 6 metrics
  check_eval(kOut / "eth_ucy/eval/orca", "baseline", eth.trajectories.size());
  check_eval(kOut / "eth_ucy/eval/memorygail", "seed_2", eth.trajectories.size());

  // Human-likeness (--quick: zara1): every method x scene x metric, the chosen variant is the
  // one with the lowest val ADE, the table's numbers are the eval JSONs'.
  {
    const fs::path h = kOut / "human/zara1";
    const auto rows = read_csv(kOut / "human_likeness.csv");
    CHECK(rows.size() == 1 + 2 * 11 * 14);  // header; zara1 and average x 11 methods x 14 metrics
    CHECK(rows[0] == std::vector<std::string>{"scene", "key", "method", "variant", "metric", "mean", "std", "n"});
    double best = 1e9;
    std::string chosen;
    for (const char* algo : {"bc", "gail-ppo", "memorygail", "crowdgail"}) {
      CAPTURE(algo);
      const fs::path m = h / "models" / algo / "seed_1";
      CHECK(std::string(cg::learn::to_string(cg::learn::NavPolicy::load((m / "model.ckpt").string()).algo())) == algo);
      const nlohmann::json val = read_json(h / "eval" / algo / "val.json");
      CHECK(val["split"] == "val");
      if (val["scenes"][0]["ade"]["mean"].get<double>() < best)
        best = val["scenes"][0]["ade"]["mean"].get<double>(), chosen = algo;
    }
    std::map<std::string, double> ade;
    for (const auto& r : rows)
      if (r.size() >= 6 && r[0] == "zara1" && r[4] == "ade") ade[r[1]] = std::stod(r[5]);
    CHECK(ade.size() == 11);
    for (const char* key : {"straight_line", "constant_velocity", "orca", "orca_calibrated", "social_force",
                            "social_force_calibrated", "bc", "gail-ppo", "memorygail", "crowdgail"}) {
      CAPTURE(key);
      const nlohmann::json j = read_json(h / "eval" / key / "test.json");
      CHECK(j["protocol"] == "goal");
      CHECK(ade[key] == j["scenes"][0]["ade"]["mean"].get<double>());
      const cg::TrajectorySet rollout = cg::read_trajectory_csv((h / "eval" / key / "test_rollout.csv").string());
      CHECK(rollout.trajectories.size() == j["scenes"][0]["pedestrians"].get<std::size_t>());
    }
    CHECK(ade["chosen_on_val"] == ade[chosen]);
    for (const auto& r : rows)
      if (r.size() >= 5 && r[0] == "zara1" && r[1] == "chosen_on_val") CHECK(r[3] == chosen);
    CHECK(read_json(h / "eval/orca_calibrated/test.json")["params"] == (h / "calibrated/orca.toml").string());
    CHECK(cg::render::read_chart_csv((kOut / "human_ade.csv").string()).size() == 4);
    CHECK(cg::read_trajectory_csv((h / "tracks/truth.csv").string()).trajectories.size() == 4);
    CHECK(slurp(kOut / "human_likeness.md").find("| Chosen on val |") != std::string::npos);

    // The stage called as a library with 1 thread gives the files the CLI made with 2.
    cg::reproduce::Options o;
    o.out = cg::test::scratch_path("human_t1").string();
    fs::remove_all(o.out);
    fs::create_directories(o.out);
    o.quick = true;
    o.budget_scale = 0.001;
    o.threads = 1;
    o.progress = false;
    o.eth_ucy = kEth.string();  // as the CLI got it (the same paths in the files)
    cg::reproduce::Run run(o);
    run.training_seeds = {1};
    cg::reproduce::human_likeness(run);
    REQUIRE(run.human.size() == 1);
    CHECK(run.human[0].test.size() == 11);  // 6 rules, 4 learned, the chosen one
    CHECK(run.human[0].chosen == chosen);
    int compared = 0;
    for (const auto& e : fs::recursive_directory_iterator(fs::path(o.out) / "human")) {
      const std::string name = e.path().filename().string();
      // wall times, and the resume state (the models themselves are compared)
      if (!e.is_regular_file() || name == "train_log.csv" || name == "done.json" || name == "state.ckpt") continue;
      const fs::path rel = fs::relative(e.path(), o.out);
      CAPTURE(rel);
      if (e.path().extension() == ".json") {  // eval reports name the model and parameter paths
        nlohmann::json x = read_json(e.path()), y = read_json(kOut / rel);
        for (const char* k : {"model", "params"}) x.erase(k), y.erase(k);
        CHECK(x == y);
      } else {
        CHECK(slurp(e.path()) == slurp(kOut / rel));
      }
      ++compared;
    }
    CHECK(compared > 30);
    fs::remove_all(o.out);
  }

  // Figures and the report.
  for (const char* png : {"figure3.png", "figure4.png", "social.png", "figure5.png", "figure6.png", "human_ade.png",
                          "human_tracks_zara1.png"}) {
    CAPTURE(png);
    CHECK(is_png(kOut / png));
  }
  const std::string report = slurp(kOut / "report.md");
  for (const char* s : {"## Table 1", "## Figure 3", "## Figure 4", "## Social awareness", "## Training budgets",
                        "## Wall time per stage", "## The equivalent commands", "crowdgail train --algo memorygail",
                        "crowdgail expert --scene", "seeds 100..109", "![Figure 5", "## Human-likeness",
                        "crowdgail calibrate --baseline orca", "crowdgail eval --protocol goal",
                        "- note: Plan: expected wall time on 2 idle cores about"}) {
    CAPTURE(s);
    CHECK(report.find(s) != std::string::npos);
  }

  // A rerun reuses every stage: no model, demo, eval or figure file is rewritten.
  auto before = mtimes(kOut);
  REQUIRE_MESSAGE(run_cli(kArgs, log) == 0, slurp(log));
  auto after = mtimes(kOut);
  for (const auto& [path, t] : before) {
    if (path.find("models/") == 0 || path.find("eval/") == 0 || path.find("demos/") == 0 ||
        path.find("eth_ucy/") == 0 || path.find("human/") == 0 || path.find(".png") != std::string::npos) {
      const std::string& file = path;  // clang 14 cannot capture a structured binding
      CAPTURE(file);
      CHECK(after.at(path) == t);
    }
  }
  CHECK(slurp(kOut / "report.md").find("| reused |") != std::string::npos);
  CHECK(slurp(kOut / "report.md").find("| ran |") == std::string::npos);

  // A damaged output is redone, and only its stage.
  // (JSON files edited to a field of another type count as damaged too, not as an error.)
  const fs::path damaged = kOut / "eval/gail-ppo/seed_2_items.csv";
  { std::ofstream(damaged, std::ios::trunc) << "episode,agent\n1,2\n"; }
  { std::ofstream(kOut / "eth_ucy/import.json", std::ios::trunc) << "{\"windows_requested\": \"1\", \"episodes\": 1}\n"; }
  { std::ofstream(kOut / "human/zara1/eval/orca/test.json", std::ios::trunc) << "{\"protocol\": 5}\n"; }
  { std::ofstream(kOut / "human/zara1/calibrated/orca.toml.json", std::ios::trunc) << "{\"max_cases\": \"4\"}\n"; }
  before = mtimes(kOut);
  REQUIRE_MESSAGE(run_cli(kArgs, log) == 0, slurp(log));
  after = mtimes(kOut);
  CHECK(read_json(kOut / "eth_ucy/import.json")["windows_requested"] == 1);
  CHECK(read_json(kOut / "human/zara1/eval/orca/test.json")["protocol"] == "goal");
  CHECK(read_json(kOut / "human/zara1/calibrated/orca.toml.json")["max_cases"].is_number_integer());
  CHECK(read_csv(damaged).size() == test.trajectories.size() + 1);
  CHECK(after.at("eval/gail-ppo/seed_2.json") != before.at("eval/gail-ppo/seed_2.json"));
  CHECK(after.at("eval/gail-ppo/seed_1.json") == before.at("eval/gail-ppo/seed_1.json"));
  CHECK(after.at("models/gail-ppo/seed_2/model.ckpt") == before.at("models/gail-ppo/seed_2/model.ckpt"));

  // Another budget in the same folder is refused (it would mix two protocols).
  CHECK(run_cli("reproduce --out " + kOut.string() + " --quick --budget-scale 0.02 --threads 2 --quiet", log) == 2);
  CHECK(slurp(log).find("plan.json") != std::string::npos);

  // A damaged plan.json is named, not read as another protocol.
  const std::string plan_text = slurp(kOut / "plan.json");
  { std::ofstream(kOut / "plan.json", std::ios::trunc) << "{\"mode\": 5}\n"; }
  CHECK(run_cli(kArgs, log) == 2);
  CHECK(slurp(log).find((kOut / "plan.json").string() + ": \"mode\" must be \"quick\" or \"full\"") !=
        std::string::npos);
  { std::ofstream(kOut / "plan.json", std::ios::trunc) << plan_text; }

  // A second run on the folder while one holds its lock stops before touching anything.
  {
    const int fd = ::open((kOut / ".lock").c_str(), O_RDWR | O_CREAT, 0644);
    REQUIRE(fd >= 0);
    REQUIRE(::flock(fd, LOCK_EX | LOCK_NB) == 0);
    before = mtimes(kOut);
    CHECK(run_cli(kArgs, log) == 2);
    CHECK(slurp(log).find((kOut / ".lock").string() + ": another crowdgail reproduce (pid ") != std::string::npos);
    CHECK(mtimes(kOut) == before);
    ::close(fd);
  }
  fs::remove_all(kOut);
  fs::remove_all(kEth);
}

TEST_CASE("reproduce: bad flags exit 2 with a message") {
  const std::string log = cg::test::scratch_path("reproduce_flags.log").string();
  CHECK(run_cli("reproduce --quick", log) == 2);  // --out is required
  const std::string out = cg::test::scratch_path("reproduce_bad_flags").string();
  CHECK(run_cli("reproduce --out " + out + " --threads 0", log) == 2);
  CHECK(run_cli("reproduce --out " + out + " --budget-scale -1", log) == 2);
  CHECK(run_cli("reproduce --out " + out + " --scene /nonexistent.toml", log) == 2);
  CHECK_FALSE(slurp(log).empty());
}

TEST_CASE("reproduce library: a Social-GAN done.json is read only with its fields' types") {
  using cg::reproduce::parse_sgan_done;
  const auto ok = parse_sgan_done(R"({"algo": "sgan", "iterations": 3, "wall_seconds": 0.41, "seed": 1})");
  REQUIRE(ok.has_value());
  CHECK(ok->value("iterations", 0L) == 3);
  // A hand-edited field of another type, a missing one, or not an object: absent (trained again).
  CHECK_FALSE(parse_sgan_done(R"({"iterations": "3", "wall_seconds": 0.41})").has_value());
  CHECK_FALSE(parse_sgan_done(R"({"iterations": 3, "wall_seconds": "x"})").has_value());
  CHECK_FALSE(parse_sgan_done(R"({"iterations": 3.5, "wall_seconds": 1})").has_value());
  CHECK_FALSE(parse_sgan_done(R"({"wall_seconds": 1})").has_value());
  CHECK_FALSE(parse_sgan_done("[3]").has_value());
  CHECK_FALSE(parse_sgan_done("{").has_value());
}

TEST_CASE("reproduce library: a model's done.json is read only with its fields' types") {
  using cg::reproduce::parse_done;
  const std::string base = R"("algo": "gail_ppo", "seed": 1, "steps_budget": 400, "iterations": 2, "env_steps": 410,
                               "wall_seconds": 1.5, "last_success_rate": 0.5, "resumed": false)";
  const auto with = [&](const std::string& extra) { return parse_done("{" + base + extra + "}"); };
  // bc_epochs is in every done.json; the other scaled counts may be absent (older folders).
  CHECK_FALSE(with("").has_value());
  REQUIRE(with(R"(, "bc_epochs": 3)").has_value());
  CHECK(with(R"(, "bc_epochs": 3, "scene_episodes": 2, "ppo_epochs": 1, "value_epochs": 1, "disc_updates": 1)"));
  // Each scaled count: an integer that fits an int when present.
  for (const char* key : cg::reproduce::kScaledCountKeys) {
    const std::string k = std::string(", \"") + key + "\": ";
    const std::string bc = std::string(key) == "bc_epochs" ? "" : R"(, "bc_epochs": 3)";
    CAPTURE(key);
    CHECK(with(bc + k + "7").has_value());
    CHECK_FALSE(with(bc + k + "7.5").has_value());
    CHECK_FALSE(with(bc + k + "\"7\"").has_value());
    CHECK_FALSE(with(bc + k + "4294967296").has_value());
    CHECK_FALSE(with(bc + k + "-4294967296").has_value());
  }
  CHECK_FALSE(parse_done("[1]").has_value());
}

TEST_CASE("reproduce library: the recorded command line keeps every flag that changes the run") {
  cg::reproduce::Options o;
  o.out = "out/my run";
  o.quick = true;
  o.threads = 2;
  CHECK(cg::reproduce::command_line(o) == "crowdgail reproduce --out 'out/my run' --quick --threads 2");
  o.seeds = 2;
  o.scene = "scenes/circle_crossing.toml";
  o.eth_ucy = "/data/eth_ucy";
  o.budget_scale = 0.01;
  o.eth_windows = 1;
  CHECK(cg::reproduce::command_line(o) ==
        "crowdgail reproduce --out 'out/my run' --quick --seeds 2 --threads 2 --scene scenes/circle_crossing.toml "
        "--eth-ucy /data/eth_ucy --budget-scale 0.01 --eth-windows 1");
  o.eth_ucy.clear();
  o.no_eth_ucy = true;
  CHECK(cg::reproduce::command_line(o).find("--scene scenes/circle_crossing.toml --no-eth-ucy") != std::string::npos);
}

TEST_CASE("reproduce library: each stage's equivalent command comes from the request that drives it") {
  using namespace cg::reproduce;
  EvalRequest e;
  e.key = "crowdgail";
  e.learned = true;
  e.seed = 2;
  e.model = "m/crowdgail/seed_2";
  e.scene_path = "s.toml";
  e.demos_path = "d.csv";
  e.folder = "ev";
  e.threads = 3;
  // A crowdgail model run with the others replayed must say so: the CLI runs it jointly.
  CHECK(command(e) ==
        "crowdgail eval --model m/crowdgail/seed_2 --rollouts 3 --seed 0 --no-joint --threads 3 --scene s.toml "
        "--demos d.csv --json ev/crowdgail/seed_2.json --out ev/crowdgail/seed_2_rollout.csv");
  e.joint = true;
  CHECK(command(e).find("--seed 0 --joint --threads 3") != std::string::npos);
  EvalRequest b = e;
  b.learned = false;
  b.key = "straight_line_joint";
  b.baseline = "straight_line";
  CHECK(command(b) == "crowdgail eval --baseline straight_line --joint --scene s.toml --demos d.csv "
                      "--json ev/straight_line_joint/baseline.json --out ev/straight_line_joint/baseline_rollout.csv");

  // Training: the same request learn::train() receives; the scaled BC epochs are named.
  Options o;
  o.out = cg::test::scratch_path("reproduce_requests").string();
  o.threads = 2;
  o.budget_scale = 0.01;
  Run run(o);
  run.scene_path = "s.toml";
  run.train_csv = "t.csv";
  const cg::learn::TrainRequest t = train_request(run, *find_variant("memorygail"), 1);
  CHECK(t.steps_override == 3000);  // 300,000 x 0.01
  CHECK(t.config.bc_epochs == 2);   // 200 x 0.01
  CHECK(t.config.epochs == 1);      // 10 x 0.01, rounded, at least 1: an update's passes scale too
  CHECK(t.config.disc_updates == 1);
  CHECK(t.config.minibatch == cg::learn::default_config(cg::learn::Algo::MemoryGail).minibatch);  // not a count of passes
  CHECK(t.config.seed == 1);
  CHECK(t.out_dir == o.out + "/models/memorygail/seed_1");
  CHECK(command(t) == "crowdgail train --algo memorygail --scene s.toml --demos t.csv --out " + t.out_dir +
                          " --steps 3000 --seed 1 --threads 2 --config " + t.out_dir +
                          "/config.toml   # bc.epochs = 2, ppo.epochs = 1, disc.updates = 1");
  // CrowdGAIL's iterations collect whole scene episodes: their number scales too (at least 1).
  const cg::learn::TrainRequest joint = train_request(run, *find_variant("crowdgail"), 1);
  CHECK(joint.config.scene_episodes == 2);  // 160 x 0.01, rounded, at least 1
  CHECK(joint.config.dagger_rounds == 1);   // and its DAgger rounds and passes per round: 20, 5 x 0.01
  CHECK(joint.config.dagger_epochs == 1);
  CHECK(command(joint).find("# bc.epochs = 2, episode.scene_episodes = 2, ppo.epochs = 1, disc.updates = 1, "
                            "bc.dagger_rounds = 1, bc.dagger_epochs = 1") != std::string::npos);
  CHECK(t.config.dagger_epochs == cg::learn::default_config(cg::learn::Algo::MemoryGail).dagger_epochs);  // no DAgger
  // TRPO's comment names its value epochs, not PPO's epochs it does not use.
  const std::string trpo = command(train_request(run, *find_variant("gail-trpo"), 1));
  CHECK(trpo.find("trpo.value_epochs = 1") != std::string::npos);
  CHECK(trpo.find("ppo.epochs") == std::string::npos);
  o.budget_scale = 1.0;
  const cg::learn::TrainRequest full = train_request(Run(o), *find_variant("crowdgail"), 3);
  CHECK(full.steps_override == 0);  // BC and DAgger, no GAIL steps (learning/config.cpp)
  CHECK(full.config.dagger_rounds == 20);
  CHECK(command(full).find("--config") == std::string::npos);  // the defaults need no file
  CHECK(full.config.scene_episodes == cg::learn::default_config(cg::learn::Algo::CrowdGail).scene_episodes);

  ImportRequest i;
  i.source = "eth ucy/zara1/test";
  i.out = "x.csv";
  CHECK(command(i) == "crowdgail import eth-ucy 'eth ucy/zara1/test' --out x.csv --window 20 --radius 0.25");
  StripRequest s;
  s.scene_path = "s.toml";
  s.trajs = {"a.csv", "b.csv"};
  s.labels = {"with (A)", "it's B"};
  s.episode = 100;
  s.out = "f.png";
  CHECK(command(s) == "crowdgail render strip --scene s.toml --traj a.csv --label 'with (A)' --traj b.csv "
                      "--label 'it'\\''s B' --episode 100 --frames 5 --cell 320 --out f.png");
}

TEST_CASE("reproduce library: statistics across test cases and seeds, per-case files round-trip") {
  using namespace cg::reproduce;
  auto item = [](int episode, double ade, cg::Outcome outcome) {
    cg::TrajectoryMetrics m;
    m.episode = episode;
    m.agent = 1;
    m.ade = ade;
    m.fde = 2 * ade;
    m.mse = ade * ade;
    m.path_length_ratio = 1.25;
    m.time_to_goal = outcome == cg::Outcome::Success ? 7.5 : -1.0;
    m.expert_time_to_goal = 7.0;
    m.outcome = outcome;
    m.separation = {40, 3, outcome == cg::Outcome::Collision ? 1 : 0, 0.1 * ade};
    return m;
  };
  MethodRuns m;
  m.key = "x";
  m.learned = true;
  SeedRun s1, s2;
  s1.seed = 1;
  s1.items = {item(100, 1.0, cg::Outcome::Success), item(101, 3.0, cg::Outcome::Collision)};
  s2.seed = 2;
  s2.items = {item(100, 2.0, cg::Outcome::Success), item(101, 2.0, cg::Outcome::Success)};
  for (SeedRun* s : {&s1, &s2}) s->summary = cg::summarize(s->items);
  m.runs = {s1, s2};
  const Stat ade = metric_stat(m, "ade");
  CHECK(ade.mean == doctest::Approx(2.0));
  CHECK(ade.std_seeds == doctest::Approx(0.0));             // both seeds average 2 m
  CHECK(ade.std_cases == doctest::Approx(std::sqrt(0.5)));  // 1, 3, 2, 2 about 2
  CHECK(ade.cases == 4);
  CHECK(ade.seeds == 2);
  const Stat success = metric_stat(m, "success_rate");
  CHECK(success.mean == doctest::Approx(0.75));
  CHECK(success.std_seeds == doctest::Approx(0.25));  // 0.5 and 1.0
  CHECK(success.std_cases == doctest::Approx(std::sqrt(0.1875)));
  CHECK(metric_stat(m, "min_separation").mean == doctest::Approx((0.1 + 0.2) / 2));  // each seed's minimum
  CHECK_THROWS_AS(metric_stat(m, "speed"), std::invalid_argument);

  const auto back = parse_items_csv(items_csv(s1.items));
  REQUIRE(back.has_value());
  REQUIRE(back->size() == 2);
  for (std::size_t k = 0; k < 2; ++k) {
    const auto &a = s1.items[k], &b = (*back)[k];
    CHECK(b.episode == a.episode);
    CHECK(b.outcome == a.outcome);
    CHECK(b.ade == a.ade);
    CHECK(b.fde == a.fde);
    CHECK(b.mse == a.mse);
    CHECK(b.time_to_goal == a.time_to_goal);
    CHECK(b.separation.violation_steps == a.separation.violation_steps);
    CHECK(b.separation.min_separation == a.separation.min_separation);
  }
  CHECK_FALSE(parse_items_csv("episode,agent\n1,2\n").has_value());
}
