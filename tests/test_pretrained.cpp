// The pretrained policies shipped in assets/models/circle_crossing/ (written by tools/pretrain):
// each still loads, is the algorithm its folder names, and, evaluated by the pinned commands
// of tools/pretrain, gives exactly the metrics.json written beside it. Any change to the
// simulator, the learner or the checkpoint format that moves them fails here: re-run
// tools/pretrain and commit the new models with the change.
#include <doctest/doctest.h>

#include "cli_util.h"

#include <filesystem>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>

#include "learning/config.h"
#include "learning/policy.h"
#include "temp_dir.h"

namespace fs = std::filesystem;
using cg::test::run_cli;
using cg::test::slurp;

namespace {

const fs::path kModels = fs::path(CROWDGAIL_ASSETS_DIR) / "models/circle_crossing";
const std::string kScene = std::string(CROWDGAIL_SCENES_DIR) + "/circle_crossing.toml";
const std::string kRerun = "; re-run tools/pretrain (and commit assets/models/) if the change is meant";

/// The keys whose values differ between two metric objects, with both values.
std::string differences(const nlohmann::json& shipped, const nlohmann::json& now) {
  std::ostringstream o;
  for (const auto& [key, value] : shipped.items())
    if (!now.contains(key) || now[key] != value)
      o << "  " << key << ": shipped " << value.dump() << ", now " << (now.contains(key) ? now[key].dump() : "absent")
        << "\n";
  for (const auto& [key, value] : now.items())
    if (!shipped.contains(key)) o << "  " << key << ": not shipped, now " << value.dump() << "\n";
  return o.str();
}

}  // namespace

TEST_CASE("pretrained models: each loads and gives exactly the metrics shipped beside it") {
  const fs::path tmp = cg::test::fresh_dir("pretrained");
  const std::string log = (tmp / "log.txt").string();
  // tools/pretrain's test cases: scene seeds 100..109.
  const std::string test_csv = (tmp / "test.csv").string();
  REQUIRE_MESSAGE(run_cli("expert --scene " + kScene + " --episodes 10 --seed 100 --out " + test_csv, log) == 0,
                  slurp(log));

  for (const std::string algo : {"memorygail", "crowdgail"}) {
    CAPTURE(algo);
    const fs::path dir = kModels / algo;
    const std::string ckpt = (dir / "model.ckpt").string(), metrics = (dir / "metrics.json").string();
    std::string problem;
    try {
      if (cg::learn::NavPolicy::load(ckpt).algo() != cg::learn::parse_algo(algo))
        problem = ckpt + " holds another algorithm";
    } catch (const std::exception& e) {
      problem = ckpt + " no longer loads: " + e.what();
    }
    const nlohmann::json shipped = nlohmann::json::parse(slurp(metrics), nullptr, false);
    if (problem.empty() && !shipped.is_object()) problem = metrics + " is missing or not JSON";
    if (!problem.empty()) {
      FAIL_CHECK((problem + kRerun));
      continue;
    }

    const std::string json = (tmp / (algo + ".json")).string();
    REQUIRE_MESSAGE(run_cli("eval --model " + dir.string() + " --scene " + kScene + " --demos " + test_csv +
                                " --json " + json + " --threads 2",
                            log) == 0,
                    slurp(log));
    const nlohmann::json now = nlohmann::json::parse(slurp(json));
    // Exact: evaluation is deterministic (same bytes for any thread count) on one build.
    CHECK_MESSAGE(now == shipped,
                  (metrics + " no longer matches the shipped model:\n" + differences(shipped, now) + kRerun));
  }
  fs::remove_all(tmp);
}
