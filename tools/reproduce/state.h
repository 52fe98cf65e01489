#pragma once
// The resumable stage machinery of `crowdgail reproduce`: the state every stage shares, the
// wall time of each stage kept across resumed runs, and `stage()`, which skips a stage whose
// outputs exist and parse. Internal to tools/reproduce/.
#include <chrono>
#include <filesystem>
#include <iostream>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "sim/scene.h"
#include "sim/trajectory.h"
#include "tools/reproduce/reproduce.h"
#include "tools/reproduce/tables.h"

namespace cg::reproduce {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
using json = nlohmann::json;

// ------------------------------------------------------------------ output checks

/// The file as a JSON object; nullopt when it is missing or does not parse.
std::optional<json> read_json(const fs::path& p);
/// A field of a JSON object read back from a file that may have been edited: its value when
/// present with that type, else nullopt (nlohmann's value() would throw out of reproduce).
std::optional<long long> int_field(const json& j, const char* key);
std::optional<std::string> string_field(const json& j, const char* key);
/// A number field as a table cell: its value, or NaN (an empty cell, fixed_cell/csv_num) when
/// `j` is no object, the key is missing or its value is no number.
double number_field(const json& j, const char* key);
/// The file's bytes; nullopt when it is missing or unreadable.
std::optional<std::string> read_text(const fs::path& p);
/// The trajectory file; nullopt when it is missing or does not parse.
std::optional<TrajectorySet> read_trajectories(const fs::path& p);
/// A PNG file whose signature and IHDR chunk are intact, newer than every input.
bool png_ok(const fs::path& p, const std::vector<fs::path>& inputs);
/// Tables are rebuilt from the stage outputs on every run (milliseconds) but rewritten only
/// when they change, so figures drawn from them stay up to date and are not redrawn.
void write_if_changed(const std::string& path, const std::string& content);

/// `a` was written no earlier than `b` (a missing `b` counts as older: nothing to compare;
/// a missing `a` as not written).
bool not_older(const fs::path& a, const fs::path& b);
/// A Markdown table cell: `v` with `digits` decimals, "—" when not finite.
std::string fixed_cell(double v, int digits = 3);
inline std::string fixed3(double v) { return fixed_cell(v, 3); }
/// A CSV cell: `v` by %.17g (it reads back exactly), "" when not finite.
std::string csv_num(double v);
/// "1.23 s" below 10 s, else "12.3 s".
std::string secs(double s);
std::string now_utc();

// ------------------------------------------------------------------ the run's state

/// Wall time of every stage, kept in DIR/timings.json across resumed runs.
class Timings {
 public:
  explicit Timings(fs::path path);
  /// A stage computed in this run, in `seconds` of wall time.
  void ran(const std::string& stage, double seconds);
  void reused(const std::string& stage) { this_run_[stage] = "reused"; }
  /// s, from the run that computed the stage; NaN when unknown.
  double seconds(const std::string& stage) const;
  /// "ran", "reused" or "—" (not reached in this invocation).
  std::string status(const std::string& stage) const;
  /// Stage names in the order first recorded this run.
  const std::vector<std::string>& order() const { return order_; }
  void note(const std::string& stage);

 private:
  fs::path path_;
  json stages_;
  std::map<std::string, std::string> this_run_;
  std::vector<std::string> order_;
};

/// One held-out scene of the human-likeness stage: each method's goal-protocol report
/// (learn::GoalEvalResult::report, the eval --json file) by table key.
struct HumanScene {
  std::string scene;                 ///< "zara1", ...
  std::map<std::string, json> test;  ///< key -> report on test (rules, calibrated rules, learned, chosen)
  std::map<std::string, json> val;   ///< learned key -> report on val (model selection)
  std::string chosen;                ///< the learned key with the lowest val ADE ("" when none)
};

/// Everything the stages share.
struct Run {
  Options opt;
  fs::path dir;
  std::string scene_path;  // DIR/scenes/circle_crossing.toml (a copy)
  Scene scene;
  std::vector<int> training_seeds;
  std::string train_csv, test_csv;
  TrajectorySet test;
  Timings timings;
  std::vector<std::string> commands;          // the equivalent CLI commands, in order
  std::vector<std::string> notes;             // things the report must say (skipped stages, failures)
  json training = json::array();              // per-model training summaries
  std::map<std::string, MethodRuns> methods;  // circle crossing, by key
  std::map<std::string, MethodRuns> eth;      // ETH/UCY, by key
  json eth_info;                              // what was imported
  std::vector<HumanScene> human;              // the human-likeness stage, by scene
  json sgan_eth = json::array();              // Social-GAN on ETH/UCY: one eval report per scene x variant
  Clock::time_point started = Clock::now();
  /// MPI (pipeline.cpp, docs/scaling.md). In a sharing pass every rank walks the same
  /// stages and runs the k-th only when k % size == rank, recording its wall time in
  /// ran_here; rank 0 then walks them again, reusing the outputs the others made.
  struct Sharing {
    bool on = false;
    int rank = 0, size = 1;
    int next = 0;  ///< stages met so far in this pass
  } sharing;
  std::map<std::string, double> ran_here;       ///< s: stages this rank ran in a sharing pass
  std::map<std::string, double> ran_elsewhere;  ///< s: stages a sharing pass ran (any rank)

  explicit Run(const Options& o) : opt(o), dir(o.out), timings(fs::path(o.out) / "timings.json") {}
  std::string rel(const fs::path& p) const { return fs::relative(p, dir).string(); }
  std::string path(const std::string& relpath) const { return (dir / relpath).string(); }
  void say(const std::string& line) const {
    if (opt.progress) std::cerr << "[reproduce] " << line << "\n";
  }
  /// Ctrl-C was pressed (learn::interrupt_flag).
  bool stop() const;
};

/// Runs `work` unless `done()` says the outputs are there; records the wall time.
template <class Done, class Work>
void stage(Run& run, const std::string& name, Done done, Work work) {
  if (run.sharing.on) {
    if (run.sharing.next++ % run.sharing.size != run.sharing.rank || done()) return;
    run.say(name + ": running on rank " + std::to_string(run.sharing.rank));
    const auto t0 = Clock::now();
    work();
    if (!run.stop()) run.ran_here[name] = std::chrono::duration<double>(Clock::now() - t0).count();
    return;
  }
  run.timings.note(name);
  if (const auto it = run.ran_elsewhere.find(name); it != run.ran_elsewhere.end() && done()) {
    run.timings.ran(name, it->second);  // computed in this invocation, by a sharing pass
    run.say(name + ": done in " + secs(it->second));
    return;
  }
  if (done()) {
    run.timings.reused(name);
    run.say(name + ": reused (outputs present and valid)");
    return;
  }
  run.say(name + ": running");
  const auto t0 = Clock::now();
  work();
  const double s = std::chrono::duration<double>(Clock::now() - t0).count();
  if (run.stop()) return;  // an interrupted stage is not recorded as done
  run.timings.ran(name, s);
  run.say(name + ": done in " + secs(s));
}

}  // namespace cg::reproduce
