// `crowdgail eval`: scores a method in two protocols (docs/evaluation.md).
//   Goal-conditioned navigation against demonstrations:
//     crowdgail eval --baseline NAME --scene FILE --demos TEST.csv --json METRICS.json [--out ROLLOUT.csv]
//   Trajectory prediction on ETH/UCY (leave-one-scene-out test splits), Social-GAN's windows
//   (sgan) or Schöller et al.'s per-track windows (track):
//     crowdgail eval --protocol sgan|track --dataset DIR --baseline constant_velocity [--samples 20] [--json FILE]
//   and, with each pedestrian's TRUE ENDPOINT as the goal (privileged; labelled so everywhere):
//     crowdgail eval --protocol sgan|track --dataset DIR (--baseline straight_line | --model DIR [--samples K])
//   Goal-conditioned simulation of a held-out ETH/UCY scene among its real people (goal_eval.h):
//     crowdgail eval --protocol goal --dataset DIR/<scene> (--model M | --baseline B [--params P.toml])
//                    --out ROLLOUT.csv --json METRICS.json
#include <algorithm>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "learning/evaluate.h"
#include "learning/policy.h"
#include "learning/prediction.h"
#include "sim/eval/baselines.h"
#include "sim/eval/eth_ucy.h"
#include "sim/scene.h"
#include "sim/trajectory.h"
#include "sim/util/atomic_file.h"
#include "sim/util/errors.h"
#include "sim/util/ranks.h"
#include "tools/crowdgail/command.h"
#include "tools/crowdgail/goal_eval.h"
#include "tools/crowdgail/sgan_cli.h"

namespace {

namespace fs = std::filesystem;

struct EvalOptions {
  std::string baseline;
  std::string scene, demos, json, out;
  std::string protocol;           // sgan | track: ETH/UCY trajectory prediction
  std::string best_rule;          // min_ade | independent; empty = the protocol's default
  std::string slicing = "fixed";  // track: fixed | initial (the two versions of Schöller's Sample.slice)
  std::string dataset;
  int samples = 1;
  double angle_std = 25.0;  // degrees
  std::uint64_t seed = 0;
  std::string model;      // a trained policy's directory (crowdgail train --out)
  std::vector<std::string> ensemble;  // --protocol goal: more policies whose mean actions are averaged with it
  int rollouts = 0;       // model: average K stochastic samples per step; 0 = mean action
  bool joint = false;     // model: all agents of an episode learned at once
  bool no_joint = false;  // model: one learned agent among replayed ones, even for crowdgail
  double start_offset = 0.0;  // m: baseline, evaluated agents start this far left of their demonstrated start
  int threads = cg::cli::default_threads();
  double radius = 0.3;  // m: --model with --protocol, every pedestrian's body
  std::string params;   // goal: calibrated rule parameters (crowdgail calibrate --out)
  std::string split = "test";  // goal: the split scored (val: model selection)
};

// ---------------------------------------------------------------- goal-conditioned

/// Outputs are written only after everything was computed.
void write_eval(const EvalOptions& a, const cg::EvalReport& r) {
  if (!cg::ranks::is_root()) return;  // under MPI rank 0 writes what one process would
  if (!a.out.empty()) cg::write_trajectory_csv(a.out, r.rollouts, a.threads);
  if (!a.json.empty()) cg::write_file_atomic(a.json, cg::eval_json(r).dump(2) + "\n");
  std::cout << cg::eval_table(r);
}

/// A baseline, given as a controller factory, from every test trajectory's start.
void run_goal_conditioned(const EvalOptions& a, const std::string& algo, const cg::ControllerFactory& factory) {
  const cg::Scene scene = cg::load_scene(a.scene);
  const cg::TrajectorySet demos = cg::read_trajectory_csv(a.demos);
  if (demos.trajectories.empty()) throw cg::InputError({a.demos}, "no trajectories; give a demonstration CSV");
  cg::EvalOptions o;
  o.agent_defaults = cg::eval_agent_defaults(scene);
  o.joint = a.joint;  // every agent of an episode driven by the baseline, nobody replayed
  o.start_offset = a.start_offset;
  write_eval(a, cg::evaluate_controller(scene, demos, a.demos, algo, factory, o));
}

/// A trained policy (--model), scored exactly like the baselines.
void run_model(const EvalOptions& a) {
  const cg::Scene scene = cg::load_scene(a.scene);
  const cg::TrajectorySet demos = cg::read_trajectory_csv(a.demos);
  if (demos.trajectories.empty()) throw cg::InputError({a.demos}, "no trajectories; give a demonstration CSV");
  const cg::learn::NavPolicy policy = cg::learn::NavPolicy::load(a.model + "/model.ckpt");
  cg::learn::PolicyEvalOptions o;
  o.joint = a.joint || (policy.algo() == cg::learn::Algo::CrowdGail && !a.no_joint);
  o.rollouts = a.rollouts;
  o.seed = a.seed;
  o.threads = a.threads;
  write_eval(a, cg::learn::evaluate_policy(scene, demos, a.demos, policy, o).report);
}

// ---------------------------------------------------------------- trajectory prediction on ETH/UCY

/// Scene folders of a dataset: DIR itself when it has test/, else its subfolders that do.
std::vector<fs::path> sgan_scenes(const std::string& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec))
    throw cg::InputError(
        {dir},
        "no such folder; --dataset takes a scene folder with test/ (e.g. eth_ucy/eth) or the folder holding them");
  if (fs::is_directory(fs::path(dir) / "test", ec)) return {fs::path(dir)};
  std::vector<fs::path> scenes;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.is_directory() && fs::is_directory(e.path() / "test", ec)) scenes.push_back(e.path());
  std::sort(scenes.begin(), scenes.end());
  if (scenes.empty())
    throw cg::InputError({dir}, "no test/ folder here or in its subfolders; Social-GAN's layout is <scene>/test/*.txt");
  return scenes;
}

/// --best-rule values (cg::BestOfK).
cg::BestOfK best_rule_of(const std::string& name) {
  if (name == "min_ade") return cg::BestOfK::MinAde;
  if (name == "independent") return cg::BestOfK::Independent;
  throw cg::InputError({"--best-rule"}, "'" + name + "' is not a rule; allowed: min_ade, independent");
}

/// --protocol sgan (Social-GAN's frame windows) or track (Schöller et al.'s per-track windows):
/// the constant-velocity model, or, with the true endpoint as the goal (privileged), the
/// straight line to it or a trained policy (learning/prediction.h).
void run_prediction(const EvalOptions& a) {
  const bool track = a.protocol == "track";
  const bool model = !a.model.empty();
  const bool oracle_goal = model || a.baseline == "straight_line";
  if (!model && a.baseline != "constant_velocity" && a.baseline != "straight_line")
    throw cg::InputError({"--baseline"}, "'" + a.baseline + "' cannot predict on --protocol " + a.protocol +
                                             "; allowed: constant_velocity, straight_line (to the true endpoint), "
                                             "or --model MODEL_DIR (to the true endpoint)");
  if (a.samples < 1) throw cg::InputError({"--samples"}, "must be >= 1");
  if (a.baseline == "straight_line" && a.samples > 1)
    throw cg::InputError({"--samples"}, "straight_line is deterministic; best-of-K sampling needs "
                                        "--baseline constant_velocity or --model");
  // Schöller's evaluate.py minimises ADE and FDE separately; our sgan default keeps one sample.
  const std::string best_rule = !a.best_rule.empty() ? a.best_rule : track ? "independent" : "min_ade";
  cg::SganOptions sg;
  cg::TrackWindowOptions tw;
  tw.slicing = a.slicing == "initial" ? cg::TrackSlicing::Initial : cg::TrackSlicing::Fixed;
  cg::CvmOptions cvm;
  cvm.samples = a.samples;
  cvm.angle_std_deg = a.angle_std;
  cvm.seed = a.seed;
  cvm.best = best_rule_of(best_rule);
  std::optional<cg::learn::NavPolicy> policy;
  if (model) policy.emplace(cg::learn::NavPolicy::load(a.model + "/model.ckpt"));
  cg::learn::PredictionOptions po;
  po.obs_len = sg.obs_len;
  po.pred_len = sg.pred_len;
  po.samples = a.samples;
  po.best = cvm.best;
  po.seed = a.seed;
  po.threads = a.threads;
  po.radius = a.radius;
  const std::string method = model          ? std::string(cg::learn::to_string(policy->algo()))
                             : !oracle_goal ? (a.samples == 1 ? "constant_velocity" : "constant_velocity_sampled")
                                            : "straight_line";

  std::vector<cg::SganSceneResult> results;
  for (const auto& scene_dir : sgan_scenes(a.dataset)) {
    std::vector<cg::SganWindow> windows;
    for (const auto& f : cg::eth_ucy_files((scene_dir / "test").string())) {
      const cg::EthUcyFile file = cg::read_eth_ucy(f);
      auto w = track ? cg::track_windows(file, tw) : cg::sgan_windows(file, sg);
      if (model) cg::add_present_pedestrians(file, w, sg.obs_len - 1);
      windows.insert(windows.end(), std::make_move_iterator(w.begin()), std::make_move_iterator(w.end()));
    }
    const std::string name = scene_dir.filename().string();
    if (model) results.push_back(cg::learn::evaluate_policy_prediction(windows, *policy, po, name));
    else if (oracle_goal) results.push_back(cg::evaluate_straight_line(windows, sg, po.speed, name));
    else results.push_back(cg::evaluate_cvm(windows, sg, cvm, name));
  }
  int windows = 0, trajectories = 0;
  double ade = 0.0, fde = 0.0;
  nlohmann::ordered_json scenes = nlohmann::ordered_json::array();
  std::ostringstream table;
  table << std::fixed << std::setprecision(3);
  table << method << " ("
        << (!track ? "Social-GAN's windows, " : "Schöller et al.'s per-track windows, " + a.slicing + " slicing, ")
        << "obs " << sg.obs_len << ", pred " << (track ? "up to " : "") << sg.pred_len;
  if (a.samples > 1) {
    table << ", best of " << a.samples
          << (cvm.best == cg::BestOfK::MinAde ? " by ADE" : ", min ADE and min FDE separately");
    if (model) table << " of sampled rollouts";
    else table << ", heading noise " << a.angle_std << " deg";
  } else if (model) {
    table << ", mean action";
  }
  table << ")\n";
  if (oracle_goal)
    table << "  GOAL = THE TRUE ENDPOINT (privileged information, an oracle-endpoint result: not comparable with "
             "Social-GAN's or the CVM's numbers)\n";
  table << "  scene      windows  trajectories    ADE (m)  FDE (m)\n";
  for (const auto& r : results) {
    windows += r.windows;
    trajectories += r.trajectories;
    ade += r.ade / results.size();
    fde += r.fde / results.size();
    table << "  " << std::left << std::setw(10) << r.scene << std::right << std::setw(8) << r.windows << std::setw(14)
          << r.trajectories << std::setw(11) << r.ade << std::setw(9) << r.fde << "\n";
    scenes.push_back({{"scene", r.scene},
                      {"windows", r.windows},
                      {"trajectories", r.trajectories},
                      {"ade", r.ade},
                      {"fde", r.fde},
                      {"fde_independent_min", r.fde_independent_min}});
  }
  table << "  " << std::left << std::setw(10) << "average" << std::right << std::setw(8) << windows << std::setw(14)
        << trajectories << std::setw(11) << ade << std::setw(9) << fde << "   (mean of the scenes' values)\n";

  nlohmann::ordered_json j{{"protocol", a.protocol},
                           {"dataset", a.dataset},
                           {"method", method},
                           {"obs_len", sg.obs_len},
                           {"pred_len", sg.pred_len},
                           {"windows", windows},
                           {"trajectories", trajectories},
                           {"ade", ade},
                           {"fde", fde},
                           {"average", "mean over scenes"},
                           {"samples", a.samples}};
  if (oracle_goal) {
    j["goal"] = "true_endpoint";
    j["goal_note"] =
        "privileged information: the goal is each pedestrian's true position at its last valid future step "
        "(as the oracle-endpoint rows of goal-conditioned predictors); not comparable with methods that see no future";
    std::ostringstream v;
    v << "observed mean speed over the obs_len points, clamped to [" << po.speed.min << ", " << po.speed.max << "] m/s";
    j["v_pref"] = v.str();
  }
  if (model) {
    j["model"] = a.model;
    j["action"] = a.samples == 1 ? "mean" : "sampled";
    j["dt"] = cg::kEthUcyFrameStep * cg::kEthUcySecondsPerFrame;
    j["radius"] = a.radius;
    j["neighbours"] = "pedestrians present at the last observed frame, replayed from their recorded positions";
  }
  if (track) {
    j["min_length"] = tw.min_length;
    j["slicing"] = a.slicing;
    j["windowing"] =
        tw.slicing == cg::TrackSlicing::Fixed
            ? "Schöller et al.'s per-track windows (fixed slicing): a track of L points gives nothing if "
              "L < min_length, else its sliding windows of up to obs_len + pred_len points that have at least "
              "min_length points; ADE/FDE over each window's existing future steps"
            : "Schöller et al.'s per-track windows (initial slicing): a track of L points gives nothing if "
              "L < min_length, itself if L <= obs_len + pred_len, else its sliding windows of up to "
              "obs_len + pred_len points that have more than min_length points; ADE/FDE over each window's "
              "existing future steps";
  }
  j["scenes"] = scenes;
  if (a.samples > 1) {
    if (!model) j["angle_std_deg"] = a.angle_std;
    j["seed"] = a.seed;
    j["best_rule"] = best_rule;
    j["selection"] =
        cvm.best == cg::BestOfK::MinAde
            ? "per trajectory, the sample of minimum ADE; fde is that sample's (optimistic: uses the ground truth)"
            : "per trajectory, min ADE and min FDE over the samples, chosen separately (Schöller et al.'s "
              "evaluate.py; optimistic: uses the ground truth)";
  }
  if (!cg::ranks::is_root()) return;
  if (!a.json.empty()) cg::write_file_atomic(a.json, j.dump(2) + "\n");
  std::cout << table.str();
}

// ---------------------------------------------------------------- the command

void add_eval_command(CLI::App& app) {
  auto* cmd = app.add_subcommand("eval", "Score a method: goal-conditioned navigation against demonstrations, "
                                         "or trajectory prediction on ETH/UCY (--protocol sgan|track)");
  auto o = std::make_shared<EvalOptions>();
  EvalOptions& a = *o;
  std::string names;
  for (const auto& n : cg::baseline_names()) names += (names.empty() ? "" : ", ") + n;
  auto* baseline =
      cmd->add_option("--baseline", a.baseline, "method: " + names)->check(CLI::IsMember(cg::baseline_names()));
  auto* model = cmd->add_option("--model", a.model, "a trained policy's directory (crowdgail train --out)")
                    ->check(CLI::ExistingDirectory);
  baseline->excludes(model);
  cmd->add_option("--ensemble", a.ensemble,
                  "--protocol goal: more trained policies' directories; each step's action is the mean of all their "
                  "and --model's mean actions (one walker on an ensemble of seeds)")
      ->check(CLI::ExistingDirectory)
      ->needs(model);
  cmd->add_option("--rollouts", a.rollouts,
                  "model: average the actions of K stochastic samples per step (0: mean action)")
      ->check(CLI::Range(0, 1000));
  auto* joint = cmd->add_flag("--joint", a.joint,
                              "run every agent of an episode with the method at once, nobody replayed (a model's or a "
                              "baseline's; crowdgail's default)");
  cmd->add_flag("--no-joint", a.no_joint,
                "model: one learned agent per test trajectory, the others replayed (any model)")
      ->excludes(joint);
  cmd->add_option("--start-offset", a.start_offset,
                  "baseline: m, each evaluated agent starts this far left of its demonstrated start (perpendicular "
                  "to start-goal; negative = right), same goal")
      ->check(CLI::Range(-2.0, 2.0));
  cmd->add_option("--threads", a.threads,
                  "model: rollout threads, or windows in parallel with --protocol (results do not depend on it; "
                  "default: all cores)")
      ->check(CLI::Range(1, 256));
  cmd->add_option("--scene", a.scene, "scene file (goal-conditioned protocol)")->check(CLI::ExistingFile);
  cmd->add_option("--demos", a.demos, "test demonstrations CSV (goal-conditioned protocol)")->check(CLI::ExistingFile);
  cmd->add_option("--json", a.json, "metrics JSON to write");
  cmd->add_option("--out", a.out, "rollout trajectory CSV to write (goal-conditioned protocol)");
  cmd->add_option("--protocol", a.protocol,
                  "ETH/UCY trajectory prediction (obs 8, pred 12): sgan = Social-GAN's frame windows, "
                  "track = Schöller et al.'s per-track windows")
      ->check(CLI::IsMember({"sgan", "track", "goal"}));
  cmd->add_option("--params", a.params,
                  "goal with --baseline orca|social_force: calibrated parameters (crowdgail calibrate --out)")
      ->check(CLI::ExistingFile);
  auto* split = cmd->add_option("--split", a.split,
                                "goal: the split whose pedestrians are scored: test (default) or val (model selection)")
                    ->check(CLI::IsMember({"test", "val"}));
  cmd->add_option("--dataset", a.dataset,
                  "sgan/track: a scene folder with test/ (eth_ucy/eth) or the folder of all scenes");
  cmd->add_option("--samples", a.samples,
                  "sgan/track: 1 = deterministic (a model's mean action); K > 1 = best of K noisy CVM samples or K "
                  "sampled policy rollouts")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--best-rule", a.best_rule,
                  "sgan/track with --samples K > 1: min_ade = the min-ADE sample's ADE and FDE (sgan's default), "
                  "independent = min ADE and min FDE chosen separately (track's default, Schöller's rule)")
      ->check(CLI::IsMember({"min_ade", "independent"}));
  cmd->add_option("--slicing", a.slicing,
                  "track: fixed = their current Sample.slice (every track slides, windows of >= 10 points), "
                  "initial = their first version (tracks of 10..20 points whole, windows of > 10 points)")
      ->check(CLI::IsMember({"fixed", "initial"}));
  cmd->add_option("--radius", a.radius, "sgan/track with --model: m, every pedestrian's body radius in the World")
      ->check(CLI::Range(0.01, 2.0));
  cmd->add_option("--angle-std", a.angle_std, "sgan/track: degrees, std of the heading noise of the sampled model")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--seed", a.seed,
                  "seed of the sampled CVM (sgan/track) or of the policy's samples (--model with --rollouts, or "
                  "--samples with --protocol)");
  cmd->callback([o, split] {
    const EvalOptions& a = *o;
    if (split->count() > 0 && a.protocol != "goal") throw cg::InputError({"--split"}, "only with --protocol goal");
    if (a.baseline.empty() && a.model.empty())
      throw cg::InputError({"crowdgail eval"}, "give a method: --baseline NAME or --model MODEL_DIR");
    if (a.protocol == "goal") {
      if (a.rollouts > 0 || a.joint || a.no_joint || !a.scene.empty() || !a.demos.empty() || a.samples != 1 ||
          !a.best_rule.empty())
        throw cg::InputError({"--protocol goal"}, "takes --dataset, --model [--ensemble] or --baseline [--params], --out, --json, "
                                                  "--radius and --threads; each pedestrian is simulated alone "
                                                  "among the replayed others with the mean action");
      if (a.dataset.empty()) throw cg::InputError({"--dataset"}, "required with --protocol goal");
      cg::cli::run_goal_eval({.dataset = a.dataset, .scene_dirs = {}, .model = a.model, .ensemble = a.ensemble,
                              .baseline = a.baseline,
                              .params = a.params, .split = a.split, .radius = a.radius, .threads = a.threads,
                              .rollout = !a.out.empty()},
                             a.out, a.json);
      return;
    }
    if (!a.params.empty()) throw cg::InputError({"--params"}, "only with --protocol goal");
    if (!a.ensemble.empty()) throw cg::InputError({"--ensemble"}, "only with --protocol goal");
    if (!a.protocol.empty()) {
      const std::string p = "--protocol " + a.protocol;
      if (!a.model.empty() && cg::cli::is_sgan_model(a.model)) {  // Social-GAN: a generative predictor
        if (a.protocol != "sgan") throw cg::InputError({p}, "a Social-GAN model is scored with --protocol sgan");
        if (a.dataset.empty()) throw cg::InputError({"--dataset"}, "required with " + p);
        cg::cli::run_sgan_eval({a.dataset, a.model, a.json, a.out, a.samples, a.seed, a.threads});
        return;
      }
      if (a.rollouts > 0)
        throw cg::InputError({"--rollouts"}, "not with " + p +
                                                 ": it averages actions in goal-conditioned navigation; "
                                                 "here --samples K runs K sampled rollouts (1 = the mean action)");
      if (a.joint || a.no_joint)
        throw cg::InputError({a.joint ? "--joint" : "--no-joint"},
                             "not with " + p + ": each scored pedestrian is predicted alone, the others replayed");
      if (a.start_offset != 0.0) throw cg::InputError({"--start-offset"}, "not with " + p);
      if (a.dataset.empty()) throw cg::InputError({"--dataset"}, "required with " + p);
      if (!a.scene.empty() || !a.demos.empty() || !a.out.empty())
        throw cg::InputError({p}, "takes --dataset, not --scene/--demos/--out");
      if (a.protocol != "track" && a.slicing != "fixed")
        throw cg::InputError({"--slicing"}, "only with --protocol track (Social-GAN's windows have one rule)");
      run_prediction(a);
      return;
    }
    if (!a.dataset.empty()) throw cg::InputError({"--dataset"}, "only with --protocol sgan or track");
    if (!a.best_rule.empty()) throw cg::InputError({"--best-rule"}, "only with --protocol sgan or track");
    if (a.scene.empty() || a.demos.empty())
      throw cg::InputError({"crowdgail eval"}, "--scene and --demos are required (or --protocol sgan --dataset DIR)");
    if (a.json.empty() && a.out.empty())
      std::cerr << "crowdgail eval: no --json or --out given; printing the table only\n";
    if (!a.model.empty() && a.start_offset != 0.0)
      throw cg::InputError({"--start-offset"}, "only with --baseline (a model starts at the demonstrated start)");
    if (!a.model.empty()) run_model(a);
    else run_goal_conditioned(a, a.baseline, cg::baseline_factory(a.baseline));
  });
}

}  // namespace
CROWDGAIL_COMMAND(60, add_eval_command);
