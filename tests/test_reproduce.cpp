// `crowdgail reproduce` end to end on a tiny budget (--budget-scale 0.01: one training
// iteration per model): every file is written and parses, the tables agree with the
// per-model eval JSONs (mean and std across test cases and across 2 training seeds), a
// rerun reuses every stage, a damaged output is redone alone, 1 and 2 threads give the
// same bytes, and bad flags exit 2.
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
#include "render/figure.h"
#include "sim/trajectory.h"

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

const fs::path kOut = fs::temp_directory_path() / "crowdgail_test_reproduce";
const std::string kArgs = "reproduce --out " + kOut.string() +
                          " --quick --seeds 2 --budget-scale 0.01 --eth-windows 1 --threads 2 --quiet";
const char* const kAlgos[] = {"gail-trpo", "gail-ppo", "gail-ppo-padding", "memorygail", "crowdgail", "bc"};
const char* const kBaselines[] = {"straight_line", "constant_velocity", "orca", "social_force"};

double population_std(double a, double b) { return std::abs(a - b) / 2.0; }

}  // namespace

TEST_CASE("reproduce: tiny budget end to end, every file written and parsing; rerun reuses; damage is redone") {
  fs::remove_all(kOut);
  const std::string log = (fs::temp_directory_path() / "crowdgail_test_reproduce.log").string();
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
  for (const char* b : kBaselines) evals[b].push_back(check_eval(kOut / "eval" / b, "baseline", test.trajectories.size()));
  for (const char* algo : kAlgos)
    for (int seed : {1, 2})
      evals[algo].push_back(check_eval(kOut / "eval" / algo, "seed_" + std::to_string(seed), test.trajectories.size()));
  for (int seed : {1, 2})
    evals["memorygail_joint"].push_back(
        check_eval(kOut / "eval/memorygail_joint", "seed_" + std::to_string(seed), test.trajectories.size()));
  const auto straight_joint = check_eval(kOut / "eval/straight_line_joint", "baseline", test.trajectories.size());

  // Table 1: the paper's value beside ours, ours = the mean over seeds of each eval's rate.
  const auto t1 = read_csv(kOut / "table1.csv");
  REQUIRE(t1.size() == 12);  // header, 6 learned, 4 baselines, Social-GAN
  CHECK(t1[0][0] == "method");
  CHECK(t1[0][1] == "paper_success_rate");
  CHECK(t1[0][2] == "success_rate");
  std::map<std::string, std::vector<std::string>> t1rows;
  for (std::size_t i = 1; i < t1.size(); ++i) t1rows[t1[i][0]] = t1[i];
  CHECK(t1rows.at("GAIL-TRPO")[1] == "0.11");
  CHECK(t1rows.at("GAIL-PPO")[1] == "0.48");
  CHECK(t1rows.at("GAIL-PPO-Padding")[1] == "0.55");
  CHECK(t1rows.at("MemoryGAIL")[1] == "0.82");
  CHECK(t1rows.at("Social-GAN")[1] == "0");
  CHECK(t1rows.at("Social-GAN")[2].empty());  // not run: no number is made up
  const double mg0 = evals["memorygail"][0]["success_rate"], mg1 = evals["memorygail"][1]["success_rate"];
  CHECK(std::stod(t1rows.at("MemoryGAIL")[2]) == doctest::Approx((mg0 + mg1) / 2).epsilon(1e-12));
  CHECK(std::stod(t1rows.at("MemoryGAIL")[3]) == doctest::Approx(population_std(mg0, mg1)).epsilon(1e-9));
  CHECK(std::stod(t1rows.at("ORCA (expert)")[2]) == doctest::Approx(evals["orca"][0]["success_rate"].get<double>()));
  CHECK(fs::file_size(kOut / "table1.md") > 100);

  // Figure CSVs in the renderer's chart format.
  const auto f3 = cg::render::read_chart_csv((kOut / "figure3.csv").string());
  CHECK(f3.size() == 12);  // GAIL-TRPO, GAIL-PPO, 4 baselines x ADE, FDE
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
  CHECK(social.size() == 18);  // with, without and straight line --joint x 6 metrics
  bool straight_row = false;
  for (const auto& bar : social)
    if (bar.method == "Straight line --joint (same condition)" && bar.metric == "ade") {
      straight_row = true;
      CHECK(bar.mean == doctest::Approx(straight_joint["ade"].get<double>()));
    }
  CHECK(straight_row);
  const auto f3rows = read_csv(kOut / "figure3.csv");
  CHECK(f3rows[0] == std::vector<std::string>{"method", "metric", "mean", "std", "std_seeds", "cases", "seeds"});

  // ETH/UCY, when the dataset is there (it ships in ../shared on the team's machine).
  if (fs::is_directory(fs::path(CROWDGAIL_SHARED_DIR) / "data/eth_ucy/zara1/test")) {
    const cg::TrajectorySet eth = cg::read_trajectory_csv((kOut / "eth_ucy/test.csv").string());
    CHECK(eth.episodes().size() == 1);
    CHECK(cg::read_trajectory_csv((kOut / "eth_ucy/test.csv").string()).time_step() == doctest::Approx(0.4));
    CHECK(cg::render::read_chart_csv((kOut / "eth_ucy.csv").string()).size() == 36);  // 6 methods x 6 metrics
    check_eval(kOut / "eth_ucy/eval/orca", "baseline", eth.trajectories.size());
    check_eval(kOut / "eth_ucy/eval/memorygail", "seed_2", eth.trajectories.size());
  }

  // Figures and the report.
  for (const char* png : {"figure3.png", "figure4.png", "social.png", "figure5.png", "figure6.png"}) {
    CAPTURE(png);
    CHECK(is_png(kOut / png));
  }
  const std::string report = slurp(kOut / "report.md");
  for (const char* s : {"## Table 1", "## Figure 3", "## Figure 4", "## Social awareness", "## Training budgets",
                        "## Wall time per stage", "## The equivalent commands", "crowdgail train --algo memorygail",
                        "crowdgail expert --scene", "seeds 100..109", "![Figure 5"}) {
    CAPTURE(s);
    CHECK(report.find(s) != std::string::npos);
  }

  // A rerun reuses every stage: no model, demo, eval or figure file is rewritten.
  auto before = mtimes(kOut);
  REQUIRE_MESSAGE(run_cli(kArgs, log) == 0, slurp(log));
  auto after = mtimes(kOut);
  for (const auto& [path, t] : before) {
    if (path.find("models/") == 0 || path.find("eval/") == 0 || path.find("demos/") == 0 ||
        path.find("eth_ucy/") == 0 || path.find(".png") != std::string::npos) {
      const std::string& file = path;  // clang 14 cannot capture a structured binding
      CAPTURE(file);
      CHECK(after.at(path) == t);
    }
  }
  CHECK(slurp(kOut / "report.md").find("| reused |") != std::string::npos);
  CHECK(slurp(kOut / "report.md").find("| ran |") == std::string::npos);

  // A damaged output is redone, and only its stage.
  const fs::path damaged = kOut / "eval/gail-ppo/seed_2_items.csv";
  { std::ofstream(damaged, std::ios::trunc) << "episode,agent\n1,2\n"; }
  before = mtimes(kOut);
  REQUIRE_MESSAGE(run_cli(kArgs, log) == 0, slurp(log));
  after = mtimes(kOut);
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
  CHECK(slurp(log).find((kOut / "plan.json").string() + ": \"mode\" must be \"quick\" or \"full\"") != std::string::npos);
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
}

TEST_CASE("reproduce: bit-identical models and evaluations with 1 and 2 threads") {
  const fs::path a = fs::temp_directory_path() / "crowdgail_test_reproduce_t1";
  const fs::path b = fs::temp_directory_path() / "crowdgail_test_reproduce_t2";
  const std::string log = (fs::temp_directory_path() / "crowdgail_test_reproduce_det.log").string();
  fs::remove_all(a);
  fs::remove_all(b);
  const std::string flags = " --quick --budget-scale 0.01 --no-eth-ucy --quiet";
  REQUIRE_MESSAGE(run_cli("reproduce --out " + a.string() + flags + " --threads 1", log) == 0, slurp(log));
  REQUIRE_MESSAGE(run_cli("reproduce --out " + b.string() + flags + " --threads 2", log) == 0, slurp(log));
  int compared = 0;
  for (const auto& e : fs::recursive_directory_iterator(a / "eval")) {
    if (!e.is_regular_file()) continue;
    const fs::path rel = fs::relative(e.path(), a);
    CAPTURE(rel);
    CHECK(slurp(e.path()) == slurp(b / rel));
    ++compared;
  }
  for (const char* algo : kAlgos) {
    CAPTURE(algo);
    const fs::path m = fs::path("models") / algo / "seed_1/model.ckpt";
    CHECK(slurp(a / m) == slurp(b / m));
  }
  CHECK(compared == 12 * 3);  // 4 baselines + 6 variants + memorygail and straight line --joint, 3 files each
  CHECK(slurp(a / "table1.csv") == slurp(b / "table1.csv"));
  fs::remove_all(a);
  fs::remove_all(b);
}

TEST_CASE("reproduce: bad flags exit 2 with a message") {
  const std::string log = (fs::temp_directory_path() / "crowdgail_test_reproduce_flags.log").string();
  CHECK(run_cli("reproduce --quick", log) == 2);  // --out is required
  CHECK(run_cli("reproduce --out /tmp/x --threads 0", log) == 2);
  CHECK(run_cli("reproduce --out /tmp/x --budget-scale -1", log) == 2);
  CHECK(run_cli("reproduce --out /tmp/x --scene /nonexistent.toml", log) == 2);
  CHECK_FALSE(slurp(log).empty());
}
