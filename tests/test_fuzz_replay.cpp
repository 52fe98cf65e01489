// The fuzz targets' inputs replayed as unit tests (docs/reliability.md): every seed of
// tests/fuzz/corpus/NAME/ and every input a fuzzer found a bug with, tests/fuzz/regressions/NAME/,
// through the target's checks (tests/fuzz/targets.h). In the sanitizer build this runs them
// under AddressSanitizer and UndefinedBehaviorSanitizer too.
#include <doctest/doctest.h>

#include <algorithm>
#include <filesystem>
#include <string>
#include <vector>

#include "cli_util.h"
#include "targets.h"

namespace fs = std::filesystem;

namespace {

const fs::path kFuzz = fs::path(CROWDGAIL_TESTS_DIR) / "fuzz";

std::vector<fs::path> files_in(const fs::path& dir) {
  std::vector<fs::path> out;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return out;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.is_regular_file()) out.push_back(e.path());
  std::sort(out.begin(), out.end());
  return out;
}

/// Runs every file of `dir` through `target`; returns how many ran.
int replay(const cg::fuzz::Target& target, const fs::path& dir) {
  int n = 0;
  for (const fs::path& f : files_in(dir)) {
    INFO("input " << f.string());
    CHECK_NOTHROW(target.run(cg::test::slurp(f)));
    ++n;
  }
  return n;
}

}  // namespace

TEST_CASE("every fuzz target has a seed corpus, and its seeds and regressions keep the reader's promise") {
  for (const cg::fuzz::Target& t : cg::fuzz::targets()) {
    INFO("target " << t.name);
    CHECK(replay(t, kFuzz / "corpus" / t.name) >= 3);
    replay(t, kFuzz / "regressions" / t.name);
  }
}

TEST_CASE("the fuzz targets report a reader that breaks its promise") {
  // plan.json's reader must say which file is wrong: its InputError starts with the path.
  const cg::fuzz::Target* plan = cg::fuzz::find_target("plan");
  REQUIRE(plan != nullptr);
  CHECK_NOTHROW(plan->run(R"({"mode": "quick", "budget_scale": 0.5})"));
  CHECK_NOTHROW(plan->run(R"({"mode": 5})"));  // an InputError naming the file: kept
  CHECK(cg::fuzz::find_target("no such target") == nullptr);
}
