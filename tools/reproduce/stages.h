#pragma once
// The stages of `crowdgail reproduce`, one file each (stage_*.cpp), in the order run()
// calls them. Each stage that matches a `crowdgail` command takes a request struct; the same
// struct drives the work and prints the command the report lists (command()), so the two
// cannot drift apart. Internal to tools/reproduce/.
#include <functional>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "learning/sgan/train.h"
#include "learning/trainer.h"
#include "sim/eval/baselines.h"
#include "tools/reproduce/protocol.h"
#include "tools/reproduce/state.h"

namespace cg::reproduce {

// ------------------------------------------------------------------ 0: set-up (pipeline.cpp)

/// Copies a scene into DIR/scenes/ (so the folder is self-contained); returns the copy's path.
/// Throws InputError, at the source's own path, when the scene does not parse.
std::string copy_scene(Run& run, const std::string& from);

// ------------------------------------------------------------------ 1: demonstrations

/// `crowdgail expert`: ORCA episodes of the scene, seeds first_seed .. first_seed+episodes-1.
struct DemoRequest {
  std::string scene_path;
  int first_seed = 0;
  int episodes = kEpisodes;
  std::string out;   ///< trajectory CSV.
  std::string json;  ///< summary JSON.
  int threads = 1;
};
std::string command(const DemoRequest& r);
/// The stage `name`: reused when `out` holds exactly the requested episodes.
void demonstrations(Run& run, const std::string& name, const DemoRequest& r);

// ------------------------------------------------------------------ 2: training

/// DIR/models/ALGO/seed_S.
std::string model_dir(const Run& run, const std::string& algo, int seed);
/// `c` at `seed`, its BC epochs, scene episodes and update passes (PPO epochs, TRPO value
/// epochs, discriminator passes) times --budget-scale (each at least 1 when any).
learn::TrainConfig scaled_config(const Run& run, learn::TrainConfig c, int seed);
/// The variant's default configuration at `seed`, its budget times --budget-scale.
learn::TrainRequest train_request(const Run& run, const Variant& v, int seed);
/// `crowdgail train`; a count scaled_config changed from `defaults`' (the command's own defaults
/// for the scene: default_config(algo) for circle crossing) is named by its TOML key in a
/// comment after `--config`.
std::string command(const learn::TrainRequest& r, const learn::TrainConfig& defaults);
/// The same against default_config(algo).
std::string command(const learn::TrainRequest& r);
/// Trains (or resumes) one model unless its done.json matches the budget; the summary goes to
/// run.training.
void train_model(Run& run, const Variant& v, int seed);
/// The same for any request, as the stage `name` (`defaults`: as command()); returns its
/// done.json (nullopt: interrupted).
std::optional<json> train_model(Run& run, learn::TrainRequest r, const std::string& name,
                                const learn::TrainConfig& defaults);

// ------------------------------------------------------------------ 3: evaluation

/// Paths of one evaluation's outputs: STEM.json (eval_json), STEM_items.csv (per case),
/// STEM_rollout.csv (the evaluated agents' trajectories).
struct EvalFiles {
  std::string json, items, rollout;
};
EvalFiles eval_files(const fs::path& folder, const std::string& stem);

/// `crowdgail eval`: one method (a baseline, or one model seed) on one set of test cases,
/// its outputs under folder/key/.
struct EvalRequest {
  std::string key;       ///< table key: "memorygail", "straight_line_joint", ...
  std::string label;     ///< name in tables and figures.
  bool learned = false;  ///< a trained model (`model`), else the baseline `baseline`.
  int seed = 0;          ///< training seed of a learned model.
  std::string model;     ///< learned: the model directory.
  std::string baseline;  ///< not learned: crowdgail eval --baseline NAME.
  bool joint = false;    ///< every agent of an episode run by the method at once.
  std::string scene_path;
  const Scene* scene = nullptr;  ///< loaded from scene_path.
  std::string demos_path;
  const TrajectorySet* demos = nullptr;  ///< loaded from demos_path.
  fs::path folder;                       ///< outputs in folder/key/.
  int threads = 1;
  std::string stage_prefix;  ///< "eth_ucy " for the ETH/UCY stage.
  /// Neither a NavPolicy model nor a baseline (Social-GAN, stage_sgan.cpp): computes the
  /// report; `no_cli` then replaces the command in the report's list (a comment).
  std::function<EvalReport()> custom;
  std::string no_cli;

  EvalFiles files() const { return eval_files(folder / key, learned ? "seed_" + std::to_string(seed) : "baseline"); }
};
std::string command(const EvalRequest& r);
/// A request on the circle-crossing test cases (demos/test.csv), outputs under DIR/eval/.
EvalRequest on_test_cases(const Run& run);
/// Evaluates (or reloads) and appends the seed's run to into[r.key].
void evaluate(Run& run, std::map<std::string, MethodRuns>& into, const EvalRequest& r);
/// Every baseline and every model seed on the circle-crossing test cases.
void evaluate_all(Run& run);

// ------------------------------------------------------------------ 3b: Social-GAN (stage_sgan.cpp)

/// Social-GAN at every training seed: trained on demos/train.csv's windows, evaluated on the
/// test cases open loop and as a receding-horizon policy (keys kSganOpenLoopKey, kSganRecedingKey).
void social_gan(Run& run);
/// The authors' schedule, int(200 windows / 64) iterations, times --budget-scale (at least 1).
long sgan_iterations(const Run& run, std::size_t windows);
/// Trains (or resumes, from r.out_dir/state.ckpt) one Social-GAN model as the stage `name`,
/// unless its done.json records r.iterations and its model.ckpt loads (r.threads and
/// r.progress come from the run). Returns the done.json; nullopt when interrupted.
std::optional<json> train_social_gan(Run& run, const std::string& name, const std::vector<SganWindow>& train,
                                     const std::vector<SganWindow>& val, sgan::SganTrainRequest r);

// ------------------------------------------------------------------ 4c: Social-GAN on ETH/UCY (stage_sgan_eth.cpp)

/// The full run only: SGAN-20V-20 and SGAN-20VP-20 trained on each of the five ETH/UCY splits
/// (kSganReference's scenes, the run's first training seed) and scored on its test/; fills
/// run.sgan_eth (skipped without the dataset and in --quick).
void social_gan_eth_ucy(Run& run);
/// s: what that stage's ten trainings are expected to take (kSgan*TrajPerSecond); 0 when the
/// stage does not run (--quick, no dataset).
double sgan_eth_expected_seconds(const Run& run);
/// social_gan.csv and social_gan.md (ours beside the published and the model zoo's numbers)
/// from run.sgan_eth; returns the Markdown.
std::string sgan_eth_tables(Run& run);

// ------------------------------------------------------------------ 4: ETH/UCY

/// `crowdgail import eth-ucy`: the recording folder as a trajectory CSV.
struct ImportRequest {
  std::string source;          ///< ETH/UCY folder of .txt files.
  std::string out;             ///< trajectory CSV.
  double window = kEthWindow;  ///< s
  double radius = kEthRadius;  ///< m
};
std::string command(const ImportRequest& r);
/// Goal-conditioned navigation among real pedestrians (skipped without the dataset).
void eth_ucy(Run& run);
/// The ETH/UCY dataset folder this run uses (--eth-ucy, checked, else the repository's);
/// empty when there is none or --no-eth-ucy.
std::string eth_ucy_dataset(const Run& run);

// ------------------------------------------------------------------ 4b: human-likeness (stage_human.cpp)

/// The goal protocol on the held-out scenes (kHumanScenesQuick / kHumanScenesFull): per scene
/// the train split imported, ORCA and social force calibrated, every learned variant of
/// kHumanAlgos trained on the train split and scored on val (the one with the lowest val ADE
/// is "chosen on val"), every method scored on test. Fills run.human.
void human_likeness(Run& run);
/// s: what that stage is expected to take (kHuman*Seconds per scene); 0 when it does not run.
double human_expected_seconds(const Run& run);
/// human_likeness.csv (scene,key,method,variant,metric,mean,std,n; every method x scene x
/// metric, and the average over scenes), human_likeness.md (one table per metric) and
/// human_ade.csv (the ADE chart); returns the Markdown.
std::string human_tables(Run& run);
/// The tables' and figures' name of a human-likeness key ("ORCA calibrated", "Chosen on val", ...).
std::string human_label(const std::string& key);

// ------------------------------------------------------------------ 5: tables

/// The Markdown the report embeds.
struct Tables {
  std::string table1_md, figure3_md, figure4_md, social_md, metrics_md, eth_md, eth_metrics_md;
  std::string human_md;  ///< human_likeness.md (empty: the stage did not run)
  std::string sgan_eth_md;  ///< social_gan.md (empty: the stage did not run)
};
/// table1.csv/.md, figure3.csv, figure4.csv, social.csv, eth_ucy.csv from the evaluations.
Tables write_tables(Run& run);

// ------------------------------------------------------------------ 6: figures

/// `crowdgail render chart`: bars of a chart CSV.
struct ChartRequest {
  std::string csv, out, title;
};
/// `crowdgail render panel`: the expert against each rollout, one panel per method.
struct PanelRequest {
  std::string scene_path, demos_path;
  int episode = 0;
  std::vector<std::string> rollouts, labels;  ///< one label per rollout file.
  std::string title, out;
  std::string expert_label = "expert";  ///< the solid layer's legend.
};
/// `crowdgail render strip`: frames of an episode along time, one row per file.
struct StripRequest {
  std::string scene_path;
  std::vector<std::string> trajs, labels;   ///< one label per trajectory file.
  int episode = 0, frames = 5, cell = 320;  ///< cell: px per frame.
  std::string out;
};
std::string command(const ChartRequest& r);
std::string command(const PanelRequest& r);
std::string command(const StripRequest& r);

/// (PNG file relative to DIR, caption) of each figure, drawn or not.
using FigureList = std::vector<std::pair<std::string, std::string>>;
/// Figures 3-6 and the social chart; throws when the renderer fails (run() notes it).
void figures(Run& run, FigureList& made);

// ------------------------------------------------------------------ 7: the report

/// DIR/report.md: protocol, tables, figures, budgets, stage times, equivalent commands.
void write_report(Run& run, const Tables& t, const FigureList& figs);

}  // namespace cg::reproduce
