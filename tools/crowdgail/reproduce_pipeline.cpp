// `crowdgail reproduce`: demonstrations, training, evaluation, ETH/UCY, tables, figures
// and the report, each stage resumable (reproduce.h, docs/reproduce.md).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <map>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "learning/config.h"
#include "learning/evaluate.h"
#include "learning/policy.h"
#include "learning/trainer.h"
#include "render/canvas.h"
#include "render/figure.h"
#include "render/image.h"
#include "sim/util/atomic_file.h"
#include "sim/audit.h"
#include "sim/eval/baselines.h"
#include "sim/episode.h"
#include "sim/util/errors.h"
#include "sim/eval/eth_ucy.h"
#include "sim/scene.h"
#include "sim/trajectory.h"
#include "tools/crowdgail/reproduce.h"
#include "tools/crowdgail/reproduce_state.h"
#include "tools/crowdgail/reproduce_tables.h"

namespace cg::reproduce {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
using json = nlohmann::json;

// ------------------------------------------------------------------ the protocol

constexpr int kTrainFirstSeed = 0;    // demonstrations to learn from: scene seeds 0..9
constexpr int kTestFirstSeed = 100;   // test cases: scene seeds 100..109 (disjoint)
constexpr int kEpisodes = 10;         // the paper's 10 training and 10 test scenarios
constexpr int kEvalRollouts = 3;      // the paper's 3 averaged stochastic rollouts
constexpr std::uint64_t kEvalSeed = 0;
constexpr double kEthWindow = 20.0;   // s: one ETH/UCY episode per 20 s of recording
constexpr double kEthRadius = 0.25;   // m: pedestrians walk closer than CrowdNav's 0.3 m discs
constexpr int kEthWindowsQuick = 4, kEthWindowsFull = 12;
const char* const kEthTestScene = "zara1";  // leave-one-out test recording evaluated

/// A learned variant. Its training budget is its default configuration's total_steps
/// (learning/config.cpp default_config: 300,000 for the single-agent GAIL variants, at
/// which a default memorygail run reaches success 0.9 in about 35 s here; 1,200,000 for
/// crowdgail), the same in --quick and the full run, times --budget-scale.
struct Variant {
  const char* algo;
  const char* label;
};
const Variant kVariants[] = {
    {"gail-trpo", "GAIL-TRPO"}, {"gail-ppo", "GAIL-PPO"},     {"gail-ppo-padding", "GAIL-PPO-Padding"},
    {"memorygail", "MemoryGAIL"}, {"crowdgail", "CrowdGAIL"}, {"bc", "BC"},
};

std::string label_of_baseline(const std::string& name) {
  if (name == "straight_line") return "Straight line";
  if (name == "constant_velocity") return "Constant velocity";
  if (name == "orca") return "ORCA (expert)";
  if (name == "social_force") return "Social force";
  return name;
}

// ------------------------------------------------------------------ small helpers

std::string quote(const std::string& s) {
  if (s.find_first_of(" \t'\"$\\") == std::string::npos) return s;
  std::string r = "'";
  for (char c : s) r += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return r + "'";
}

std::optional<json> read_json(const fs::path& p) {
  std::error_code ec;
  if (!fs::is_regular_file(p, ec)) return std::nullopt;
  std::ifstream in(p);
  json j = json::parse(in, nullptr, false);
  if (j.is_discarded() || !j.is_object()) return std::nullopt;
  return j;
}

std::optional<std::string> read_text(const fs::path& p) {
  std::error_code ec;
  if (!fs::is_regular_file(p, ec)) return std::nullopt;
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  if (!in.good() && !in.eof()) return std::nullopt;
  return s.str();
}

/// done.json with every field checked (reproduce_state.h); nullopt: train the model again.
std::optional<json> read_done(const fs::path& p) {
  const auto text = read_text(p);
  return text ? parse_done(*text) : std::nullopt;
}

std::optional<TrajectorySet> read_trajectories(const fs::path& p) {
  std::error_code ec;
  if (!fs::is_regular_file(p, ec)) return std::nullopt;
  try {
    return read_trajectory_csv(p.string());
  } catch (const std::exception&) {
    return std::nullopt;
  }
}

/// A PNG file whose signature and IHDR chunk are intact, newer than every input.
bool png_ok(const fs::path& p, const std::vector<fs::path>& inputs) {
  const auto text = read_text(p);
  static const unsigned char sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (!text || text->size() < 33 || text->compare(0, 8, std::string(reinterpret_cast<const char*>(sig), 8)) != 0 ||
      text->compare(12, 4, "IHDR") != 0)
    return false;
  std::error_code ec;
  const auto t = fs::last_write_time(p, ec);
  if (ec) return false;
  for (const auto& in : inputs) {
    const auto ti = fs::last_write_time(in, ec);
    if (ec || ti > t) return false;
  }
  return true;
}

std::string first_cpu_model() {
  std::ifstream in("/proc/cpuinfo");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("model name", 0) == 0) {
      const auto c = line.find(':');
      return c == std::string::npos ? line : line.substr(c + 2);
    }
  return "unknown CPU";
}

std::string load_average() {
  std::ifstream in("/proc/loadavg");
  double a = 0, b = 0, c = 0;
  if (!(in >> a >> b >> c)) return "unknown";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.2f %.2f %.2f", a, b, c);
  return buf;
}

std::string now_utc() {
  const std::time_t t = std::time(nullptr);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%d %H:%M:%S UTC", std::gmtime(&t));
  return buf;
}

std::string secs(double s) {
  char buf[32];
  std::snprintf(buf, sizeof buf, s < 10 ? "%.2f s" : "%.1f s", s);
  return buf;
}

/// The first of `candidates` that is a regular file (or folder), else empty.
std::string first_existing(const std::vector<fs::path>& candidates, bool directory) {
  std::error_code ec;
  for (const auto& c : candidates)
    if (directory ? fs::is_directory(c, ec) : fs::is_regular_file(c, ec)) return fs::weakly_canonical(c, ec).string();
  return {};
}

/// The folder of the running program (for finding scenes/ next to the build folder).
fs::path program_dir() {
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  return ec ? fs::current_path() : exe.parent_path();
}

// ------------------------------------------------------------------ the run's state

/// Wall time of every stage, kept in DIR/timings.json across resumed runs.
class Timings {
 public:
  explicit Timings(fs::path path) : path_(std::move(path)) {
    if (auto j = read_json(path_); j && j->contains("stages") && (*j)["stages"].is_object()) stages_ = (*j)["stages"];
    else stages_ = json::object();
  }
  /// A stage computed in this run, in `seconds` of wall time.
  void ran(const std::string& stage, double seconds) {
    stages_[stage] = {{"seconds", seconds}, {"at", now_utc()}};
    this_run_[stage] = "ran";
    write_file_atomic(path_.string(), json{{"stages", stages_}}.dump(2) + "\n");
  }
  void reused(const std::string& stage) { this_run_[stage] = "reused"; }
  /// s, from the run that computed the stage; NaN when unknown.
  double seconds(const std::string& stage) const {
    auto it = stages_.find(stage);
    if (it == stages_.end() || !it->is_object()) return std::nan("");
    const auto s = it->find("seconds");  // timings.json may have been edited: check the type
    return s != it->end() && s->is_number() ? s->get<double>() : std::nan("");
  }
  std::string status(const std::string& stage) const {
    auto it = this_run_.find(stage);
    return it == this_run_.end() ? "—" : it->second;
  }
  /// Stage names in the order first recorded this run.
  const std::vector<std::string>& order() const { return order_; }
  void note(const std::string& stage) {
    if (std::find(order_.begin(), order_.end(), stage) == order_.end()) order_.push_back(stage);
  }

 private:
  fs::path path_;
  json stages_;
  std::map<std::string, std::string> this_run_;
  std::vector<std::string> order_;
};

/// Everything the stages share.
struct Run {
  Options opt;
  fs::path dir;
  std::string scene_path;    // DIR/scenes/circle_crossing.toml (a copy)
  Scene scene;
  std::vector<int> training_seeds;
  std::string train_csv, test_csv;
  TrajectorySet test;
  Timings timings;
  std::vector<std::string> commands;  // the equivalent CLI commands, in order
  std::vector<std::string> notes;     // things the report must say (skipped stages, failures)
  json training = json::array();      // per-model training summaries
  std::map<std::string, MethodRuns> methods;     // circle crossing, by key
  std::map<std::string, MethodRuns> eth;         // ETH/UCY, by key
  json eth_info;                                  // what was imported
  bool interrupted = false;
  Clock::time_point started = Clock::now();

  explicit Run(const Options& o) : opt(o), dir(o.out), timings(fs::path(o.out) / "timings.json") {}
  std::string rel(const fs::path& p) const { return fs::relative(p, dir).string(); }
  std::string path(const std::string& relpath) const { return (dir / relpath).string(); }
  void say(const std::string& line) const {
    if (opt.progress) std::cerr << "[reproduce] " << line << "\n";
  }
  bool stop() const { return learn::interrupt_flag().load(); }
};

/// Runs `work` unless `done()` says the outputs are there; records the wall time.
template <class Done, class Work>
void stage(Run& run, const std::string& name, Done done, Work work) {
  run.timings.note(name);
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

long train_steps(const Run& run, const learn::TrainConfig& defaults) {
  return static_cast<long>(std::llround(static_cast<double>(defaults.total_steps) * run.opt.budget_scale));
}

int bc_epochs(const Run& run, const learn::TrainConfig& defaults) {
  if (defaults.bc_epochs <= 0) return defaults.bc_epochs;
  return std::max(1, static_cast<int>(std::lround(defaults.bc_epochs * run.opt.budget_scale)));
}

// ------------------------------------------------------------------ stage 0: plan

void write_plan(Run& run) {
  const fs::path p = run.dir / "plan.json";
  const std::string mode = run.opt.quick ? "quick" : "full";
  if (const auto text = read_text(p)) {
    const Plan old = parse_plan(*text, p.string());
    if (old.mode != mode || old.budget_scale != run.opt.budget_scale)
      throw InputError({p.string()}, "this folder holds a " + old.mode + " run with budget scale " +
                                         json(old.budget_scale).dump() +
                                         "; resume it with the same flags or give another --out");
  }
  json j{{"mode", mode},
         {"budget_scale", run.opt.budget_scale},
         {"scene", run.rel(run.scene_path)},
         {"demonstration_seeds", {kTrainFirstSeed, kTrainFirstSeed + kEpisodes - 1}},
         {"test_seeds", {kTestFirstSeed, kTestFirstSeed + kEpisodes - 1}},
         {"training_seeds", run.training_seeds},
         {"eval_rollouts", kEvalRollouts},
         {"eval_seed", kEvalSeed},
         {"threads", run.opt.threads}};
  write_file_atomic(p.string(), j.dump(2) + "\n");
}

// ------------------------------------------------------------------ stage 1: demonstrations

bool demos_ok(const std::string& path, int first, int count) {
  const auto set = read_trajectories(path);
  if (!set) return false;
  std::vector<int> want(count);
  for (int k = 0; k < count; ++k) want[k] = first + k;
  return set->episodes() == want;
}

void demonstrations(Run& run, const std::string& name, const std::string& csv, int first) {
  const std::string summary = csv.substr(0, csv.size() - 4) + ".json";
  run.commands.push_back("crowdgail expert --scene " + quote(run.scene_path) + " --episodes " +
                         std::to_string(kEpisodes) + " --seed " + std::to_string(first) + " --out " + quote(csv) +
                         " --json " + quote(summary) + " --threads " + std::to_string(run.opt.threads));
  stage(
      run, name, [&] { return demos_ok(csv, first, kEpisodes) && read_json(summary).has_value(); },
      [&] {
        const auto results = run_episodes(run.scene, static_cast<std::uint64_t>(first), kEpisodes, {}, run.opt.threads);
        write_trajectory_csv(csv, merge_trajectories(results));
        json j = summarize(results).to_json();
        j["scene"] = run.scene.name;
        j["first_seed"] = first;
        j["policy"] = nullptr;
        write_file_atomic(summary, j.dump(2) + "\n");
      });
}

// ------------------------------------------------------------------ stage 2: training

std::string model_dir(const Run& run, const std::string& algo, int seed) {
  return run.path("models/" + algo + "/seed_" + std::to_string(seed));
}

void train_model(Run& run, const Variant& v, int seed) {
  const std::string out = model_dir(run, v.algo, seed);
  const learn::Algo algo = learn::parse_algo(v.algo);
  learn::TrainConfig cfg = learn::default_config(algo);
  cfg.seed = static_cast<std::uint64_t>(seed);
  const int epochs = bc_epochs(run, cfg);
  const bool epochs_changed = epochs != cfg.bc_epochs;
  cfg.bc_epochs = epochs;
  const long steps = train_steps(run, cfg);
  const fs::path done = fs::path(out) / "done.json";

  std::string cmd = std::string("crowdgail train --algo ") + v.algo + " --scene " + quote(run.scene_path) + " --demos " +
                    quote(run.train_csv) + " --out " + quote(out) + " --steps " + std::to_string(steps) + " --seed " +
                    std::to_string(seed) + " --threads " + std::to_string(run.opt.threads);
  if (epochs_changed) cmd += " --config " + quote(out + "/config.toml") + "   # bc_epochs = " + std::to_string(epochs);
  run.commands.push_back(cmd);

  const std::string name = std::string("train ") + v.algo + " seed " + std::to_string(seed);
  stage(
      run, name,
      [&] {
        const auto j = read_done(done);
        if (!j || j->value("steps_budget", -2L) != steps || j->value("bc_epochs", -2) != epochs) return false;
        try {
          return learn::NavPolicy::load(out + "/model.ckpt").algo() == algo;
        } catch (const std::exception&) {
          return false;
        }
      },
      [&] {
        learn::TrainRequest r;
        r.scene_path = run.scene_path;
        r.demos_path = run.train_csv;
        r.out_dir = out;
        r.config = cfg;
        r.threads = run.opt.threads;
        r.steps_override = steps;
        r.progress = run.opt.progress;
        std::error_code ec;
        r.resume = fs::is_regular_file(fs::path(out) / "state.ckpt", ec) && fs::is_regular_file(fs::path(out) / "config.toml", ec);
        learn::TrainSummary s;
        try {
          s = learn::train(r);
        } catch (const InputError& e) {
          if (!r.resume) throw;
          run.say("could not resume " + out + " (" + e.what() + "); training from the start");
          r.resume = false;
          s = learn::train(r);
        }
        if (s.interrupted) return;  // checkpoint saved; the next run resumes it
        json j{{"algo", v.algo},          {"seed", seed},
               {"steps_budget", steps},   {"bc_epochs", epochs},
               {"iterations", s.iterations}, {"env_steps", s.env_steps},
               {"wall_seconds", s.wall_seconds}, {"last_success_rate", s.last_success_rate},
               {"resumed", r.resume}};
        write_file_atomic(done.string(), j.dump(2) + "\n");
      });
  if (auto j = read_done(done)) run.training.push_back(*j);
}

// ------------------------------------------------------------------ stage 3: evaluation

/// Paths of one evaluation's outputs: STEM.json (eval_json), STEM_items.csv (per case),
/// STEM_rollout.csv (the evaluated agents' trajectories).
struct EvalFiles {
  std::string json, items, rollout;
};
EvalFiles eval_files(const fs::path& folder, const std::string& stem) {
  return {(folder / (stem + ".json")).string(), (folder / (stem + "_items.csv")).string(),
          (folder / (stem + "_rollout.csv")).string()};
}

/// The stage's outputs parse and cover every test trajectory; fills `out`.
bool load_eval(const EvalFiles& f, std::size_t expected, SeedRun& out) {
  const auto j = read_json(f.json);
  if (!j || !j->contains("success_rate")) return false;
  const auto text = read_text(f.items);
  if (!text) return false;
  auto items = parse_items_csv(*text);
  if (!items || items->size() != expected) return false;
  if (!read_trajectories(f.rollout)) return false;
  out.items = std::move(*items);
  out.summary = summarize(out.items);
  return true;
}

void write_eval(const EvalFiles& f, const EvalReport& r) {
  fs::create_directories(fs::path(f.json).parent_path());
  write_trajectory_csv(f.rollout, r.rollouts);
  write_file_atomic(f.items, items_csv(r.items));
  write_file_atomic(f.json, eval_json(r).dump(2) + "\n");  // last: it marks the stage done
}

/// One evaluation stage (a baseline, or one model seed) on `demos`, its outputs under
/// folder/key. `source`: a learned variant's model directory; for a baseline, its name when
/// it differs from `key` (e.g. "straight_line" for key "straight_line_joint"), else empty.
void evaluate(Run& run, std::map<std::string, MethodRuns>& into, const std::string& key, const std::string& label,
              bool learned, int seed, const std::string& scene_path, const Scene& scene, const TrajectorySet& demos,
              const std::string& demos_path, const fs::path& folder, const std::string& source, bool joint,
              const std::string& stage_prefix) {
  const std::string stem = learned ? "seed_" + std::to_string(seed) : "baseline";
  const EvalFiles f = eval_files(folder / key, stem);
  const std::string& model = source;
  const std::string baseline = learned || source.empty() ? key : source;
  std::string cmd = "crowdgail eval ";
  if (learned) {
    cmd += "--model " + quote(model) + " --rollouts " + std::to_string(kEvalRollouts) + " --seed " +
           std::to_string(kEvalSeed) + (joint ? " --joint" : key == "crowdgail" ? " --no-joint" : "") + " --threads " +
           std::to_string(run.opt.threads);
  } else {
    cmd += "--baseline " + baseline + (joint ? " --joint" : "");
  }
  cmd += " --scene " + quote(scene_path) + " --demos " + quote(demos_path) + " --json " + quote(f.json) + " --out " +
         quote(f.rollout);
  run.commands.push_back(cmd);

  MethodRuns& m = into[key];
  m.key = key;
  m.label = label;
  m.learned = learned;
  SeedRun sr;
  sr.seed = learned ? seed : 0;
  const std::string name = stage_prefix + "eval " + key + (learned ? " seed " + std::to_string(seed) : "");
  stage(
      run, name, [&] { return load_eval(f, demos.trajectories.size(), sr); },
      [&] {
        EvalReport report;
        if (learned) {
          const learn::NavPolicy policy = learn::NavPolicy::load(model + "/model.ckpt");
          learn::PolicyEvalOptions o;
          o.joint = joint;
          o.rollouts = kEvalRollouts;
          o.seed = kEvalSeed;
          o.threads = run.opt.threads;
          report = learn::evaluate_policy(scene, demos, demos_path, policy, o).report;
        } else {
          EvalOptions o;
          o.agent_defaults = eval_agent_defaults(scene);
          o.joint = joint;
          report = evaluate_controller(scene, demos, demos_path, baseline, baseline_factory(baseline), o);
        }
        write_eval(f, report);
        sr.items = report.items;
        sr.summary = summarize(sr.items);
      });
  if (!run.stop()) m.runs.push_back(std::move(sr));
}

void evaluate_all(Run& run) {
  const fs::path folder = run.dir / "eval";
  for (const std::string& b : baseline_names()) {
    evaluate(run, run.methods, b, label_of_baseline(b), false, 0, run.scene_path, run.scene, run.test, run.test_csv,
             folder, "", false, "");
    if (run.stop()) return;
  }
  for (const Variant& v : kVariants)
    for (int seed : run.training_seeds) {
      const bool joint = learn::parse_algo(v.algo) == learn::Algo::CrowdGail;
      evaluate(run, run.methods, v.algo, v.label, true, seed, run.scene_path, run.scene, run.test, run.test_csv, folder,
               model_dir(run, v.algo, seed), joint, "");
      if (run.stop()) return;
    }
  // Figure 6's "without social awareness": MemoryGAIL (no neighbours in its observation)
  // run with every agent learned at once, as CrowdGAIL is.
  for (int seed : run.training_seeds) {
    evaluate(run, run.methods, "memorygail_joint", "MemoryGAIL --joint", true, seed, run.scene_path, run.scene,
             run.test, run.test_csv, folder, model_dir(run, "memorygail", seed), true, "");
    if (run.stop()) return;
  }
  // Walking straight in the same condition (every agent at once, nobody replayed): the
  // like-for-like reference for CrowdGAIL's joint ADE.
  evaluate(run, run.methods, "straight_line_joint", "Straight line --joint", false, 0, run.scene_path, run.scene,
           run.test, run.test_csv, folder, "straight_line", true, "");
}

// ------------------------------------------------------------------ stage 4: ETH/UCY

std::string find_eth_ucy(const Run& run) {
  if (run.opt.no_eth_ucy) return {};
  if (!run.opt.eth_ucy.empty()) {
    std::error_code ec;
    if (!fs::is_directory(fs::path(run.opt.eth_ucy) / kEthTestScene / "test", ec))
      throw InputError({run.opt.eth_ucy}, std::string("no ") + kEthTestScene +
                                              "/test/ folder here; --eth-ucy takes the dataset folder holding eth, "
                                              "hotel, univ, zara1, zara2 (Social-GAN's layout)");
    return run.opt.eth_ucy;
  }
  const fs::path exe = program_dir();
  return first_existing({fs::current_path() / "../shared/data/eth_ucy", exe / "../../shared/data/eth_ucy",
                         exe / "../../../shared/data/eth_ucy", "/work/shared/data/eth_ucy"},
                        true);
}

std::string find_scene_file(const std::string& name) {
  const fs::path exe = program_dir();
  return first_existing({fs::current_path() / "scenes" / name, exe / "../scenes" / name, exe / "../../scenes" / name},
                        false);
}

/// Copies a scene into DIR/scenes/ (so the folder is self-contained) and loads the copy.
std::string copy_scene(Run& run, const std::string& from) {
  const std::string to = run.path("scenes/" + fs::path(from).filename().string());
  const std::string text = read_file(from);
  parse_scene(text, from);  // reject a bad scene at its own path
  fs::create_directories(run.dir / "scenes");
  if (read_text(to) != text) write_file_atomic(to, text);
  return to;
}

void eth_ucy(Run& run) {
  const std::string dataset = find_eth_ucy(run);
  if (dataset.empty()) {
    run.notes.push_back(run.opt.no_eth_ucy ? "ETH/UCY: skipped (--no-eth-ucy)."
                                           : "ETH/UCY: dataset not found (../shared/data/eth_ucy); stage skipped.");
    return;
  }
  const std::string scene_src = find_scene_file("eth_ucy_open.toml");
  if (scene_src.empty()) {
    run.notes.push_back("ETH/UCY: scenes/eth_ucy_open.toml not found next to the program; stage skipped.");
    return;
  }
  const std::string scene_path = copy_scene(run, scene_src);
  const Scene scene = load_scene(scene_path);
  const fs::path folder = run.dir / "eth_ucy";
  const std::string test_dir = (fs::path(dataset) / kEthTestScene / "test").string();
  const std::string all_csv = (folder / "imported.csv").string();
  const std::string csv = (folder / "test.csv").string();
  const int windows = run.opt.eth_windows > 0 ? run.opt.eth_windows : run.opt.quick ? kEthWindowsQuick : kEthWindowsFull;
  char wbuf[32];
  std::snprintf(wbuf, sizeof wbuf, "%g", kEthWindow);
  char rbuf[32];
  std::snprintf(rbuf, sizeof rbuf, "%g", kEthRadius);
  run.commands.push_back("crowdgail import eth-ucy " + quote(test_dir) + " --out " + quote(all_csv) + " --window " +
                         wbuf + " --radius " + rbuf);
  run.commands.push_back("# " + run.rel(csv) + " = the first " + std::to_string(windows) +
                         " episodes of imported.csv with at least 2 pedestrians");
  stage(
      run, "eth_ucy import",
      [&] {
        const auto info = read_json(folder / "import.json");
        const auto set = read_trajectories(csv);
        return info && info->value("windows_requested", -1) == windows &&
               info->value("episodes", -1) == (set ? static_cast<int>(set->episodes().size()) : -2) &&
               read_trajectories(all_csv) && !set->trajectories.empty();
      },
      [&] {
        std::vector<EthUcyFile> files;
        for (const auto& f : eth_ucy_files(test_dir)) files.push_back(read_eth_ucy(f));
        ImportOptions io;
        io.window = kEthWindow;
        io.radius = kEthRadius;
        const ImportResult imported = import_eth_ucy(files, io);
        fs::create_directories(folder);
        write_trajectory_csv(all_csv, imported.set);
        TrajectorySet kept;
        kept.has_group = imported.set.has_group;
        int taken = 0;
        for (int ep : imported.set.episodes()) {
          const auto members = imported.set.episode(ep);
          if (members.size() < 2) continue;
          if (taken++ == windows) break;
          for (const auto* t : members) kept.trajectories.push_back(*t);
        }
        write_trajectory_csv(csv, kept);
        write_file_atomic((folder / "import.json").string(),
                          json{{"windows_requested", windows},
                               {"episodes", static_cast<int>(kept.episodes().size())},
                               {"imported_episodes", static_cast<int>(imported.set.episodes().size())},
                               {"source", test_dir}}
                                  .dump(2) +
                              "\n");
      });
  if (run.stop()) return;
  const auto test = read_trajectories(csv);
  if (!test) return;
  int late = 0;
  for (const auto& t : test->trajectories) late += !t.points.empty() && t.points.front().step > 0;
  run.eth_info = {{"dataset", dataset},
                  {"test_scene", kEthTestScene},
                  {"window_s", kEthWindow},
                  {"radius_m", kEthRadius},
                  {"episodes", test->episodes().size()},
                  {"trajectories", test->trajectories.size()},
                  {"entering_late", late},
                  {"scene", run.rel(scene_path)}};
  for (const std::string& b : baseline_names()) {
    evaluate(run, run.eth, b, label_of_baseline(b), false, 0, scene_path, scene, *test, csv, folder / "eval", "",
             false, "eth_ucy ");
    if (run.stop()) return;
  }
  // The trained policies, zero-shot: trained on circle crossing at 0.25 s, run here among
  // replayed real people at 0.4 s (each pedestrian learned alone, the others replayed).
  for (const char* algo : {"memorygail", "crowdgail"}) {
    const Variant* v = nullptr;
    for (const Variant& x : kVariants)
      if (std::string(x.algo) == algo) v = &x;
    for (int seed : run.training_seeds) {
      evaluate(run, run.eth, algo, v->label, true, seed, scene_path, scene, *test, csv, folder / "eval",
               model_dir(run, algo, seed), false, "eth_ucy ");
      if (run.stop()) return;
    }
  }
}

// ------------------------------------------------------------------ stage 5: tables

std::vector<const MethodRuns*> pick(const std::map<std::string, MethodRuns>& all, const std::vector<std::string>& keys,
                                    std::vector<MethodRuns>* relabelled = nullptr,
                                    const std::vector<std::string>& labels = {}) {
  std::vector<const MethodRuns*> out;
  for (std::size_t i = 0; i < keys.size(); ++i) {
    auto it = all.find(keys[i]);
    if (it == all.end() || it->second.runs.empty()) continue;
    if (relabelled && i < labels.size()) {
      relabelled->push_back(it->second);
      relabelled->back().label = labels[i];
    } else {
      out.push_back(&it->second);
    }
  }
  if (relabelled)
    for (const auto& m : *relabelled) out.push_back(&m);
  return out;
}

const std::vector<std::string> kTable1Keys = {"gail-trpo", "gail-ppo", "gail-ppo-padding", "memorygail", "crowdgail",
                                              "bc", "straight_line", "constant_velocity", "orca", "social_force"};
const std::vector<std::string> kFigure3Keys = {"gail-trpo", "gail-ppo", "straight_line", "constant_velocity", "orca",
                                               "social_force"};
const std::vector<std::string> kFigure4Keys = {"memorygail", "gail-ppo-padding", "gail-ppo"};
const std::vector<std::string> kSocialKeys = {"crowdgail", "memorygail_joint", "straight_line_joint"};
const std::vector<std::string> kSocialLabels = {"CrowdGAIL (with neighbours)", "MemoryGAIL --joint (without)",
                                                "Straight line --joint (same condition)"};
const std::vector<std::string> kSocialMetrics = {"collision_rate", "comfort_violation_step_rate", "min_separation",
                                                 "closest_approach", "ade", "success_rate"};
const std::vector<std::string> kEthKeys = {"straight_line", "constant_velocity", "orca", "social_force", "memorygail",
                                           "crowdgail"};
const std::vector<std::string> kEthMetrics = {"ade", "fde", "success_rate", "collision_rate",
                                              "comfort_violation_step_rate", "path_length_ratio"};

/// Tables are rebuilt from the stage outputs on every run (milliseconds) but rewritten only
/// when they change, so figures drawn from them stay up to date and are not redrawn.
void write_if_changed(const std::string& path, const std::string& content) {
  if (read_text(path) != content) write_file_atomic(path, content);
}

struct Tables {
  std::string table1_md, figure3_md, figure4_md, social_md, metrics_md, eth_md, eth_metrics_md;
};

Tables write_tables(Run& run) {
  Tables t;
  const auto t1 = pick(run.methods, kTable1Keys);
  write_if_changed(run.path("table1.csv"), table1_csv(t1));
  t.table1_md = table1_md(t1);
  write_if_changed(run.path("table1.md"),
                    "# Table 1: success rate on circle crossing (10 test episodes x 5 agents)\n\n" + t.table1_md);
  const std::vector<std::string> adefde = {"ade", "fde"};
  const auto f3 = pick(run.methods, kFigure3Keys);
  write_if_changed(run.path("figure3.csv"), chart_csv(f3, adefde));
  t.figure3_md = chart_md(f3, adefde);
  const auto f4 = pick(run.methods, kFigure4Keys);
  write_if_changed(run.path("figure4.csv"), chart_csv(f4, adefde));
  t.figure4_md = chart_md(f4, adefde);
  std::vector<MethodRuns> relabelled;
  relabelled.reserve(kSocialKeys.size());
  const auto so = pick(run.methods, kSocialKeys, &relabelled, kSocialLabels);
  write_if_changed(run.path("social.csv"), chart_csv(so, kSocialMetrics));
  t.social_md = chart_md(so, kSocialMetrics);
  std::vector<std::string> every;
  for (const auto& k : kTable1Keys) every.push_back(k);
  every.push_back("memorygail_joint");
  every.push_back("straight_line_joint");
  t.metrics_md = metrics_md(pick(run.methods, every));
  if (!run.eth.empty()) {
    const auto e = pick(run.eth, kEthKeys);
    write_if_changed(run.path("eth_ucy.csv"), chart_csv(e, kEthMetrics));
    t.eth_md = chart_md(e, kEthMetrics);
    t.eth_metrics_md = metrics_md(e);
  }
  return t;
}

// ------------------------------------------------------------------ stage 6: figures

/// One trajectory file's chosen episode, with its audit, as the renderer draws it.
struct LoadedLayer {
  TrajectorySet set;
  AuditReport audit;
};

std::unique_ptr<LoadedLayer> load_layer(const std::string& path, int episode, const Scene& scene) {
  auto l = std::make_unique<LoadedLayer>();
  TrajectorySet all = read_trajectory_csv(path);
  l->set.has_group = all.has_group;
  for (auto& t : all.trajectories)
    if (t.episode == episode) l->set.trajectories.push_back(std::move(t));
  if (l->set.trajectories.empty())
    throw InputError({path}, "no episode " + std::to_string(episode) + " to draw");
  l->audit = audit_trajectories(l->set, scene.obstacles, scene.comfort_distance);
  return l;
}

render::Layer as_layer(const LoadedLayer& l, const std::string& label, bool dashed) {
  return render::Layer{label, l.set.episode(l.set.trajectories.front().episode), dashed, &l.audit};
}

void figures(Run& run, std::vector<std::pair<std::string, std::string>>& made) {
  const int seed = run.training_seeds.front();
  const int episode = kTestFirstSeed;
  std::unique_ptr<render::Canvas> canvas;
  auto get_canvas = [&](int w, int h) -> render::Canvas& {
    if (!canvas) canvas = std::make_unique<render::Canvas>(w, h);
    else canvas->resize(w, h);
    return *canvas;
  };
  auto chart = [&](const std::string& csv, const std::string& png, const std::string& title) {
    run.commands.push_back("crowdgail render chart --csv " + quote(run.path(csv)) + " --out " + quote(run.path(png)) +
                           " --title " + quote(title));
    stage(
        run, "figure " + png, [&] { return png_ok(run.path(png), {run.path(csv)}); },
        [&] {
          const auto bars = render::read_chart_csv(run.path(csv));
          int metrics = 0;
          std::vector<std::string> seen;
          for (const auto& b : bars)
            if (std::find(seen.begin(), seen.end(), b.metric) == seen.end()) seen.push_back(b.metric), ++metrics;
          render::FigureOptions o;
          o.width = std::max(600, 420 * metrics);
          o.height = 520;
          o.title = title;
          render::Image img;
          render::draw_chart(get_canvas(o.width, o.height), bars, o, img);
          render::write_png(run.path(png), img, render::PngSpeed::Small);
        });
    made.emplace_back(png, title);
  };
  chart("figure3.csv", "figure3.png", "Figure 3: ADE / FDE (m), GAIL-TRPO vs GAIL-PPO vs baselines");
  chart("figure4.csv", "figure4.png", "Figure 4: ablation, MemoryGAIL vs GAIL-PPO-Padding vs GAIL-PPO");
  chart("social.csv", "social.png", "Social awareness: CrowdGAIL with vs without neighbours");

  // Figure 5: the expert against each learned method on the first test episode.
  {
    std::vector<std::string> rollouts, labels;
    for (const Variant& v : kVariants) {
      if (std::string(v.algo) == "bc") continue;
      rollouts.push_back(eval_files(run.dir / "eval" / v.algo, "seed_" + std::to_string(seed)).rollout);
      labels.push_back(v.label);
    }
    std::string cmd = "crowdgail render panel --scene " + quote(run.scene_path) + " --demos " + quote(run.test_csv) +
                      " --episode " + std::to_string(episode);
    for (std::size_t i = 0; i < rollouts.size(); ++i)
      cmd += " --rollout " + quote(rollouts[i]) + " --label " + quote(labels[i]);
    const std::string title = "Figure 5: expert (solid) vs learned (dashed), test episode " + std::to_string(episode) +
                              ", training seed " + std::to_string(seed);
    cmd += " --title " + quote(title) + " --out " + quote(run.path("figure5.png"));
    run.commands.push_back(cmd);
    std::vector<fs::path> inputs(rollouts.begin(), rollouts.end());
    inputs.emplace_back(run.test_csv);
    stage(
        run, "figure figure5.png", [&] { return png_ok(run.path("figure5.png"), inputs); },
        [&] {
          const auto expert = load_layer(run.test_csv, episode, run.scene);
          std::vector<std::unique_ptr<LoadedLayer>> loaded;
          std::vector<render::Layer> layers;
          for (std::size_t i = 0; i < rollouts.size(); ++i) {
            loaded.push_back(load_layer(rollouts[i], episode, run.scene));
            layers.push_back(as_layer(*loaded.back(), labels[i], true));
          }
          render::FigureOptions o;
          o.width = 560 * static_cast<int>(layers.size());
          o.height = 620;
          o.title = title;
          render::Image img;
          render::draw_panels(get_canvas(o.width, o.height), &run.scene, as_layer(*expert, "expert", false), layers, o,
                              img);
          render::write_png(run.path("figure5.png"), img, render::PngSpeed::Small);
        });
    made.emplace_back("figure5.png", "Figure 5: expert vs each method, test episode " + std::to_string(episode));
  }
  // Figure 6: without (MemoryGAIL --joint) and with (CrowdGAIL) social awareness.
  {
    const std::string without = eval_files(run.dir / "eval" / "memorygail_joint", "seed_" + std::to_string(seed)).rollout;
    const std::string with = eval_files(run.dir / "eval" / "crowdgail", "seed_" + std::to_string(seed)).rollout;
    const int frames = 5, cell = 320;
    run.commands.push_back("crowdgail render strip --scene " + quote(run.scene_path) + " --traj " + quote(without) +
                           " --label 'without (MemoryGAIL --joint)' --traj " + quote(with) +
                           " --label 'with (CrowdGAIL)' --episode " + std::to_string(episode) + " --frames " +
                           std::to_string(frames) + " --cell " + std::to_string(cell) + " --out " +
                           quote(run.path("figure6.png")));
    stage(
        run, "figure figure6.png", [&] { return png_ok(run.path("figure6.png"), {without, with}); },
        [&] {
          const auto a = load_layer(without, episode, run.scene);
          const auto b = load_layer(with, episode, run.scene);
          const std::vector<render::Layer> rows = {as_layer(*a, "without (MemoryGAIL --joint)", false),
                                                   as_layer(*b, "with (CrowdGAIL)", false)};
          render::Image img;
          render::draw_strip(get_canvas(frames * cell, 2 * cell), &run.scene, rows, frames, cell, img);
          render::write_png(run.path("figure6.png"), img, render::PngSpeed::Small);
        });
    made.emplace_back("figure6.png", "Figure 6: joint rollouts without and with neighbours, test episode " +
                                         std::to_string(episode));
  }
}

// ------------------------------------------------------------------ stage 7: the report

std::string budgets_md(const Run& run) {
  std::ostringstream o;
  o << "| model | env steps (budget) | BC epochs | iterations | env steps (done) | wall time | last training success |\n"
       "|---|---:|---:|---:|---:|---:|---:|\n";
  for (const auto& j : run.training) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.2f", j.value("last_success_rate", 0.0));
    o << "| " << j.value("algo", std::string()) << " seed " << j.value("seed", 0) << " | "
      << j.value("steps_budget", 0L) << " | " << j.value("bc_epochs", 0) << " | " << j.value("iterations", 0) << " | "
      << j.value("env_steps", 0L) << " | " << secs(j.value("wall_seconds", 0.0)) << " | " << buf << " |\n";
  }
  return o.str();
}

std::string timings_md(const Run& run) {
  std::ostringstream o;
  o << "| stage | wall time (when computed) | this invocation |\n|---|---:|---|\n";
  double total = 0;
  std::map<std::string, double> by_kind;
  for (const std::string& s : run.timings.order()) {
    const double t = run.timings.seconds(s);
    if (std::isfinite(t)) total += t;
    o << "| " << s << " | " << (std::isfinite(t) ? secs(t) : "—") << " | " << run.timings.status(s) << " |\n";
    const std::string kind = s.rfind("train", 0) == 0      ? "training"
                             : s.rfind("eval", 0) == 0     ? "evaluation"
                             : s.rfind("eth_ucy", 0) == 0  ? "ETH/UCY"
                             : s.rfind("figure", 0) == 0   ? "figures"
                                                           : "demonstrations";
    if (std::isfinite(t)) by_kind[kind] += t;
  }
  o << "| **all stages** | **" << secs(total) << "** | |\n\n";
  for (const auto& [k, v] : by_kind) o << "- " << k << ": " << secs(v) << "\n";
  return o.str();
}

void write_report(Run& run, const Tables& t, const std::vector<std::pair<std::string, std::string>>& figs) {
  const double wall = std::chrono::duration<double>(Clock::now() - run.started).count();
  std::ostringstream o;
  o << "# crowdgail reproduce: " << (run.opt.quick ? "--quick" : "full") << " run\n\n";
  o << "- command: `" << run.opt.command_line << "`\n";
  o << "- finished: " << now_utc() << "; this invocation took " << secs(wall) << " of wall time\n";
  o << "- machine: " << first_cpu_model() << ", " << std::thread::hardware_concurrency()
    << " hardware threads, load average at the end " << load_average() << " (the machine is shared)\n";
  o << "- threads: " << run.opt.threads << "; budget scale " << run.opt.budget_scale << "\n";
  o << "- scene: `" << run.rel(run.scene_path) << "` (" << run.scene.name << ", time step " << run.scene.time_step
    << " s, time limit " << run.scene.time_limit << " s)\n";
  o << "- demonstrations: ORCA, scene seeds " << kTrainFirstSeed << ".." << kTrainFirstSeed + kEpisodes - 1
    << " (`demos/train.csv`); test cases: seeds " << kTestFirstSeed << ".." << kTestFirstSeed + kEpisodes - 1
    << " (`demos/test.csv`, " << run.test.trajectories.size() << " trajectories)\n";
  o << "- training seeds: ";
  for (std::size_t i = 0; i < run.training_seeds.size(); ++i) o << (i ? ", " : "") << run.training_seeds[i];
  o << "; evaluation: " << kEvalRollouts << " stochastic samples averaged per step (the paper's protocol), sample seed "
    << kEvalSeed << "; CrowdGAIL and MemoryGAIL --joint run every agent learned, the others one learned agent among "
       "replayed neighbours\n";
  for (const auto& n : run.notes) o << "- note: " << n << "\n";
  o << "\nStatistics: `mean ± std across test cases (± std across training seeds)`, population standard deviations; "
       "rates are means over seeds. See docs/reproduce.md.\n";

  o << "\n## Table 1: success rate (`table1.csv`, `table1.md`)\n\n" << t.table1_md;
  o << "\n## Figure 3: ADE / FDE, GAIL-TRPO vs GAIL-PPO vs baselines (`figure3.csv`)\n\n" << t.figure3_md;
  o << "\n## Figure 4: ablation (`figure4.csv`)\n\n" << t.figure4_md;
  o << "\n## Social awareness: CrowdGAIL with and without neighbours (`social.csv`)\n\n" << t.social_md;
  o << "\n## Every metric, every method (circle crossing)\n\n" << t.metrics_md;
  if (!run.eth.empty()) {
    o << "\n## Real pedestrians: goal-conditioned navigation on ETH/UCY (`eth_ucy.csv`)\n\n";
    o << "Test recording `" << run.eth_info.value("test_scene", std::string()) << "` (leave-one-scene-out test split), "
      << run.eth_info.value("episodes", 0) << " windows of " << run.eth_info.value("window_s", 0.0) << " s, "
      << run.eth_info.value("trajectories", 0) << " pedestrians (" << run.eth_info.value("entering_late", 0)
      << " enter after their window's first frame), radius " << run.eth_info.value("radius_m", 0.0)
      << " m, scene `" << run.eth_info.value("scene", std::string())
      << "`. Each pedestrian starts at its first position with its last as goal among the others replayed; ADE/FDE "
         "are against the real track. The learned models are zero-shot: trained on circle crossing (0.25 s), run "
         "at 0.4 s among real people.\n\n"
      << t.eth_md << "\n" << t.eth_metrics_md;
  }
  if (!figs.empty()) {
    o << "\n## Figures\n\n";
    for (const auto& [png, title] : figs) {
      std::error_code ec;
      if (fs::is_regular_file(run.dir / png, ec)) o << "![" << title << "](" << png << ")\n\n";
      else o << "- " << title << ": not drawn\n";
    }
  }
  o << "\n## Training budgets\n\n" << budgets_md(run);
  o << "\n## Wall time per stage\n\n" << timings_md(run);
  o << "\n## The equivalent commands\n\nEach stage is the same computation as these `crowdgail` commands (same "
       "functions, seeds and files); `STEM_items.csv` (per-case metrics) and the tables are written by reproduce "
       "only.\n\n```sh\n";
  for (const auto& c : run.commands) o << c << "\n";
  o << "```\n";
  o << "\n## Files\n\n- `demos/`: demonstrations and test cases (+ expert summaries)\n- `models/ALGO/seed_S/`: "
       "config.toml, model.ckpt, state.ckpt, train_log.csv, done.json\n- `eval/METHOD/`: STEM.json (crowdgail eval "
       "JSON), STEM_items.csv (per test case), STEM_rollout.csv (trajectories)\n- `eth_ucy/`: imported.csv, test.csv "
       "and eval/ (when the dataset is present)\n- `plan.json`, `timings.json`: the protocol and stage times\n";
  write_file_atomic(run.path("report.md"), o.str());
}

}  // namespace

bool run(const Options& options) {
  if (options.out.empty()) throw InputError({"--out"}, "required: the folder to write the reproduction into");
  if (!(options.budget_scale > 0) || !std::isfinite(options.budget_scale))
    throw InputError({"--budget-scale"}, "must be a finite number > 0");
  if (options.threads < 1) throw InputError({"--threads"}, "must be at least 1");
  if (options.seeds < 0) throw InputError({"--seeds"}, "must be at least 1");
  const std::string scene_src =
      options.scene.empty() ? find_scene_file("circle_crossing.toml") : options.scene;
  if (scene_src.empty())
    throw InputError({"--scene"}, "scenes/circle_crossing.toml not found in the current folder or next to the "
                                  "program; give --scene FILE");
  {
    std::error_code ec;
    if (!fs::is_regular_file(scene_src, ec)) throw InputError({scene_src}, "no such scene file");
  }
  std::error_code ec;
  fs::create_directories(options.out, ec);
  if (ec) throw InputError({options.out}, "cannot create the output folder: " + ec.message());
  const FolderLock lock(options.out);  // one run per folder at a time

  Run run(options);
  run.scene_path = copy_scene(run, scene_src);
  run.scene = load_scene(run.scene_path);
  const int k = options.seeds > 0 ? options.seeds : options.quick ? 1 : 3;
  for (int s = 1; s <= k; ++s) run.training_seeds.push_back(s);
  write_plan(run);
  fs::create_directories(run.dir / "demos");
  run.train_csv = run.path("demos/train.csv");
  run.test_csv = run.path("demos/test.csv");

  demonstrations(run, "demonstrations train", run.train_csv, kTrainFirstSeed);
  demonstrations(run, "demonstrations test", run.test_csv, kTestFirstSeed);
  run.test = read_trajectory_csv(run.test_csv);
  for (const Variant& v : kVariants)
    for (int seed : run.training_seeds) {
      if (run.stop()) return false;
      train_model(run, v, seed);
    }
  if (run.stop()) return false;
  evaluate_all(run);
  if (run.stop()) return false;
  eth_ucy(run);
  if (run.stop()) return false;
  const Tables tables = write_tables(run);
  std::vector<std::pair<std::string, std::string>> figs;
  try {
    figures(run, figs);
  } catch (const std::exception& e) {
    run.notes.push_back(std::string("figures not drawn: ") + e.what());
    run.say(std::string("figures not drawn: ") + e.what());
  }
  write_report(run, tables, figs);
  run.say("report: " + run.path("report.md"));
  return true;
}

}  // namespace cg::reproduce
