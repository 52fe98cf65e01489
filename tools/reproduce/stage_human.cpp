// Stage 4b of `crowdgail reproduce`: human-likeness, the goal protocol (docs/evaluation.md §6)
// on ETH/UCY's held-out scenes (stages.h). Per scene, under DIR/human/<scene>/:
//   train.csv, test.csv        the split's recordings (crowdgail import eth-ucy, one episode per file)
//   calibrated/RULE.toml       crowdgail calibrate (train fit, val pick)
//   models/ALGO/seed_S/        crowdgail train on train.csv (scene-adapted defaults)
//   eval/KEY/test.json, test_rollout.csv, val.json (learned)   crowdgail eval --protocol goal
//   tracks/truth.csv, tracks/KEY.csv   a few pedestrians' real and simulated rows (the figure's)
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <sstream>

#include "learning/config.h"
#include "learning/goal_report.h"
#include "learning/policy.h"
#include "sim/eval/eth_ucy.h"
#include "sim/util/atomic_file.h"
#include "sim/util/errors.h"
#include "tools/reproduce/command_line.h"
#include "tools/reproduce/stages.h"

namespace cg::reproduce {
namespace {

/// A goal-protocol report of one scene (eval --json) with `split`; nullopt otherwise.
std::optional<json> read_report(const fs::path& p, const std::string& split) {
  auto j = read_json(p);
  if (!j || string_field(*j, "protocol") != "goal" || string_field(*j, "split") != split ||
      !j->contains("scenes") || !(*j)["scenes"].is_array() || (*j)["scenes"].size() != 1 ||
      !(*j)["scenes"][0].is_object())
    return std::nullopt;
  return j;
}

std::string import_command(const std::string& source, const std::string& out) {
  return CommandLine("crowdgail import eth-ucy").arg(source).opt("--out", out).opt_real("--radius", kHumanRadius).str();
}

/// The split folder as one trajectory file (one episode per .txt), unless it is there.
void import_split(Run& run, const std::string& name, const std::string& source, const std::string& out) {
  run.commands.push_back(import_command(source, out));
  stage(
      run, name,
      [&] {
        const auto set = read_trajectories(out);
        return set && !set->trajectories.empty();
      },
      [&] {
        std::vector<EthUcyFile> files;
        for (const auto& f : eth_ucy_files(source)) files.push_back(read_eth_ucy(f));
        ImportOptions io;
        io.radius = kHumanRadius;
        const ImportResult r = import_eth_ucy(files, io);
        if (r.set.trajectories.empty()) throw InputError({source}, "no pedestrian track with at least 2 annotations");
        fs::create_directories(fs::path(out).parent_path());
        write_trajectory_csv(out, r.set);
      });
}

/// Pedestrians per split a calibration uses: the mode's, times --budget-scale, at least 4.
int calibration_cases(const Run& run) {
  const int cases = run.opt.quick ? kHumanCalibrationCasesQuick : kHumanCalibrationCases;
  return std::max(4, static_cast<int>(std::lround(cases * run.opt.budget_scale)));
}

/// s: the stage's expected wall time over `scenes` scenes (protocol.h kHuman*Seconds).
double expected_seconds(const Run& run, std::size_t scenes) {
  return static_cast<double>(scenes) * (kHumanCalibrateSeconds * calibration_cases(run) / kHumanCalibrationCases +
                                        kHumanTrainSeconds * run.opt.budget_scale + kHumanEvalSeconds);
}

/// `crowdgail calibrate` of `rule` on the scene folder, unless its parameter file is there.
void calibrate(Run& run, const std::string& scene, const std::string& scene_dir, const std::string& rule,
               const std::string& out) {
  learn::CalibrateRequest r;
  r.rule = rule;
  r.scene_dir = r.dataset = scene_dir;
  r.radius = kHumanRadius;
  r.max_cases = calibration_cases(run);
  r.threads = run.opt.threads;
  run.commands.push_back(CommandLine("crowdgail calibrate")
                             .opt("--baseline", rule)
                             .opt("--dataset", scene_dir)
                             .opt("--out", out)
                             .opt_real("--radius", r.radius)
                             .opt_int("--max-cases", r.max_cases)
                             .opt_int("--threads", r.threads)
                             .str());
  stage(
      run, "human " + scene + " calibrate " + rule,
      [&] {
        // The case cap is kept beside the file, so that another --budget-scale calibrates again.
        const auto info = read_json(out + ".json");
        const auto text = read_text(out);
        if (!info || int_field(*info, "max_cases") != r.max_cases || !text) return false;
        try {
          return parse_rule_params(*text, out).baseline == rule;
        } catch (const std::exception&) {
          return false;
        }
      },
      [&] {
        const learn::CalibrateOutput c = learn::calibrate_goal_rule(r);
        fs::create_directories(fs::path(out).parent_path());
        write_file_atomic(out, c.toml);
        write_file_atomic(out + ".json", json{{"max_cases", r.max_cases},
                                              {"train_cases", c.result.train_cases},
                                              {"val_cases", c.result.val_cases},
                                              {"evaluations", c.result.evaluations}}
                                                 .dump(2) +
                                             "\n");
      });
}

/// One method's goal-protocol evaluation of the scene's `split`: DIR/human/S/eval/KEY/SPLIT.json
/// (and SPLIT_rollout.csv on test), unless there and newer than `model` (a learned one).
json evaluate(Run& run, const std::string& scene, const std::string& scene_dir, const std::string& key,
              learn::GoalEvalRequest r, const fs::path& folder) {
  r.dataset = scene_dir;
  r.scene_dirs = {scene_dir};
  r.radius = kHumanRadius;
  r.threads = run.opt.threads;
  r.rollout = r.split == "test";
  const fs::path json_path = folder / key / (r.split + ".json");
  const fs::path rollout = folder / key / (r.split + "_rollout.csv");
  CommandLine c("crowdgail eval");
  c.opt("--protocol", "goal").opt("--dataset", scene_dir);
  if (!r.model.empty()) c.opt("--model", r.model);
  else c.opt("--baseline", r.baseline);
  if (!r.params.empty()) c.opt("--params", r.params);
  if (r.split != "test") c.opt("--split", r.split);
  if (r.rollout) c.opt("--out", rollout.string());
  run.commands.push_back(c.opt("--json", json_path.string()).opt_int("--threads", r.threads).str());
  const fs::path input = !r.model.empty() ? fs::path(r.model) / "model.ckpt" : fs::path(r.params);
  stage(
      run, "human " + scene + " eval " + key + (r.split == "test" ? "" : " " + r.split),
      [&] {
        return read_report(json_path, r.split) && (!r.rollout || read_trajectories(rollout)) &&
               (input.empty() || not_older(json_path, input));
      },
      [&] {
        const learn::GoalEvalResult e = learn::evaluate_goal_protocol(r);
        fs::create_directories(json_path.parent_path());
        if (r.rollout) write_trajectory_csv(rollout.string(), e.rollout);
        write_file_atomic(json_path.string(), e.report.dump(2) + "\n");  // last: it marks the stage done
      });
  auto j = read_report(json_path, r.split);
  return j ? *j : json();
}

/// A few evaluated pedestrians of the first test file, spread over it: their real rows and each
/// figure method's rows, in files of their own (the tracks figure's inputs).
void write_tracks(Run& run, const HumanScene& h, const fs::path& folder) {
  const auto truth = read_trajectories(folder / "test.csv");
  if (!truth) return;
  const fs::path chosen_dir = folder / "eval" / h.chosen;
  const auto first = read_trajectories(folder / "eval" / "straight_line" / "test_rollout.csv");
  if (!first || first->trajectories.empty()) return;
  const int episode = first->trajectories.front().episode;
  std::vector<int> agents;
  for (const auto& t : first->trajectories)
    if (t.episode == episode) agents.push_back(t.agent);
  std::vector<int> picked;
  const int n = std::min<int>(kHumanTrackPedestrians, static_cast<int>(agents.size()));
  for (int k = 0; k < n; ++k) picked.push_back(agents[static_cast<std::size_t>((2 * k + 1) * agents.size() / (2 * n))]);
  auto subset = [&](const TrajectorySet& from) {
    TrajectorySet out;
    out.has_group = from.has_group;
    for (const auto& t : from.trajectories)
      if (t.episode == episode && std::find(picked.begin(), picked.end(), t.agent) != picked.end())
        out.trajectories.push_back(t);
    return out;
  };
  fs::create_directories(folder / "tracks");
  write_if_changed((folder / "tracks" / "truth.csv").string(), format_trajectory_csv(subset(*truth)));
  for (const std::string& key : kHumanFigureKeys) {
    const std::string from = key == kHumanChosenKey ? h.chosen : key;
    if (from.empty()) continue;
    const auto set = read_trajectories(folder / "eval" / from / "test_rollout.csv");
    if (set) write_if_changed((folder / "tracks" / (key + ".csv")).string(), format_trajectory_csv(subset(*set)));
  }
  std::string ids;
  for (int a : picked) ids += (ids.empty() ? "" : ", ") + std::to_string(a);
  run.commands.push_back("# " + run.rel(folder / "tracks") + "/*.csv = the rows of agents " + ids + " of episode " +
                         std::to_string(episode) + " of test.csv and of each method's test_rollout.csv");
}

/// Every table row, in order: the rules, the calibrated rules, the learned variants, the chosen one.
std::vector<std::string> human_keys() {
  std::vector<std::string> k = kHumanRules;
  k.insert(k.begin() + 3, "orca_calibrated");
  k.push_back("social_force_calibrated");
  for (const auto& a : kHumanAlgos) k.push_back(a);
  k.push_back(kHumanChosenKey);
  return k;
}

/// The goal protocol's per-scene fields (goal_summary_json), in table order.
const std::vector<std::string> kHumanMetrics = {
    "ade",          "fde",       "arrival_rate",      "arrival_time_error", "speed_mean",
    "real_speed_mean", "speed_std", "real_speed_std", "path_length_ratio",  "closest_approach",
    "real_closest_approach", "closest_approach_w1", "contact_rate", "real_contact_rate"};

/// A metric of a one-scene report: mean, std (NaN for rates and W1) and n.
struct Cell {
  double mean = std::numeric_limits<double>::quiet_NaN(), std = std::numeric_limits<double>::quiet_NaN();
  int n = 0;
};
Cell cell(const json& report, const std::string& metric) {
  Cell c;
  if (!report.is_object() || !report.contains("scenes")) return c;
  const json& s = report["scenes"][0];
  const json v = s.value(metric, json());
  if (v.is_object()) {
    c.mean = number_field(v, "mean");
    c.std = number_field(v, "std");
    c.n = v.value("n", json()).is_number_integer() ? v["n"].get<int>() : 0;
  } else {
    c.mean = v.is_number() ? v.get<double>() : std::nan("");
    c.n = s.value("pedestrians", json()).is_number_integer() ? s["pedestrians"].get<int>() : 0;
  }
  return c;
}

}  // namespace

std::string human_label(const std::string& key) {
  if (key == "orca") return "ORCA (default)";
  if (key == "social_force") return "Social force (default)";
  if (key == "orca_calibrated") return "ORCA calibrated";
  if (key == "social_force_calibrated") return "Social force calibrated";
  if (key == kHumanChosenKey) return "Chosen on val";
  if (const Variant* v = find_variant(key)) return v->label;
  return label_of_baseline(key);
}

std::string human_tables(Run& run) {
  const std::vector<std::string> keys = human_keys();
  std::ostringstream csv, md, chart;
  csv << "scene,key,method,variant,metric,mean,std,n\n";
  chart << "method,metric,mean,std\n";
  md << "Goal protocol on the test split of each held-out scene (docs/evaluation.md §6); the goal is each "
        "pedestrian's true last position (PRIVILEGED). Learned variants: training seed "
     << run.training_seeds.front() << ", trained on the split's train people; \"Chosen on val\" is the variant "
        "with the lowest ADE on the split's val people. Rates and W1 have no std; \"average\" is the mean over "
        "scenes of each scene's value.\n";
  for (const std::string& metric : kHumanMetrics) {
    md << "\n**" << metric << "**\n\n| method |";
    for (const auto& h : run.human) md << " " << h.scene << " |";
    md << " average |\n|---|";
    for (std::size_t i = 0; i <= run.human.size(); ++i) md << "---:|";
    md << "\n";
    for (const std::string& key : keys) {
      md << "| " << human_label(key) << " |";
      double sum = 0;
      int scenes = 0;
      for (const auto& h : run.human) {
        const auto it = h.test.find(key);
        const Cell c = it == h.test.end() ? Cell{} : cell(it->second, metric);
        const std::string variant = key == kHumanChosenKey ? h.chosen : "";
        csv << h.scene << "," << key << "," << human_label(key) << "," << variant << "," << metric << ","
            << csv_num(c.mean) << "," << csv_num(c.std) << "," << c.n << "\n";
        md << " " << fixed3(c.mean);
        if (std::isfinite(c.std)) md << " ± " << fixed3(c.std);
        if (!variant.empty()) md << " (" << human_label(variant) << ")";
        md << " |";
        if (std::isfinite(c.mean)) sum += c.mean, ++scenes;
        if (metric == "ade" && std::find(kHumanFigureKeys.begin(), kHumanFigureKeys.end(), key) != kHumanFigureKeys.end() &&
            std::isfinite(c.mean))
          chart << human_label(key) << ",ADE " << h.scene << " (m)," << csv_num(c.mean) << ","
                << csv_num(std::isfinite(c.std) ? c.std : 0.0) << "\n";
      }
      const double avg = scenes > 0 ? sum / scenes : std::numeric_limits<double>::quiet_NaN();
      csv << "average," << key << "," << human_label(key) << ",," << metric << "," << csv_num(avg) << ",," << scenes
          << "\n";
      md << " " << fixed3(avg) << " |\n";
    }
  }
  write_if_changed(run.path("human_likeness.csv"), csv.str());
  write_if_changed(run.path("human_likeness.md"), md.str());
  write_if_changed(run.path("human_ade.csv"), chart.str());
  return md.str();
}

double human_expected_seconds(const Run& run) {
  if (eth_ucy_dataset(run).empty() || find_scene_file("eth_ucy_open.toml").empty()) return 0;
  return expected_seconds(run, human_scenes(run.opt.quick).size());
}

void human_likeness(Run& run) {
  const std::string dataset = eth_ucy_dataset(run);
  if (dataset.empty()) {  // the ETH/UCY stage's note says why (--no-eth-ucy, or no dataset)
    if (!run.opt.no_eth_ucy) run.notes.push_back("Human-likeness: no ETH/UCY dataset; stage skipped.");
    return;
  }
  const std::string scene_src = find_scene_file("eth_ucy_open.toml");
  if (scene_src.empty()) {
    run.notes.push_back("Human-likeness: scenes/eth_ucy_open.toml not found next to the program; stage skipped.");
    return;
  }
  const std::vector<std::string> scenes = human_scenes(run.opt.quick);
  for (const std::string& s : scenes)
    for (const char* split : {"train", "val", "test"}) {
      std::error_code ec;
      if (!fs::is_directory(fs::path(dataset) / s / split, ec))
        throw InputError({(fs::path(dataset) / s / split).string()},
                         "no such folder; the human-likeness stage needs train/, val/ and test/ of each of " +
                             std::to_string(scenes.size()) + " scene(s) (Social-GAN's layout)");
    }
  const std::string scene_path = copy_scene(run, scene_src);
  const Scene scene = load_scene(scene_path);
  const int seed = run.training_seeds.front();
  const double expected = expected_seconds(run, scenes.size());
  run.say("human-likeness: " + std::to_string(scenes.size()) + " scene(s), expected wall time about " + secs(expected) +
          " on 2 idle cores (resumable: finished parts are kept)");
  run.notes.push_back("Human-likeness: expected wall time about " + secs(expected) + " for " +
                      std::to_string(scenes.size()) + " scene(s) (protocol.h kHuman*Seconds, measured on an idle 2-core machine).");

  for (const std::string& s : scenes) {
    const std::string scene_dir = (fs::path(dataset) / s).string();
    const fs::path folder = run.dir / "human" / s;
    HumanScene h;
    h.scene = s;
    const std::string train_csv = (folder / "train.csv").string();
    import_split(run, "human " + s + " import train", (fs::path(scene_dir) / "train").string(), train_csv);
    import_split(run, "human " + s + " import test", (fs::path(scene_dir) / "test").string(),
                 (folder / "test.csv").string());
    if (run.stop()) return;
    for (const std::string& rule : {std::string("orca"), std::string("social_force")}) {
      calibrate(run, s, scene_dir, rule, (folder / "calibrated" / (rule + ".toml")).string());
      if (run.stop()) return;
    }
    const fs::path eval = folder / "eval";
    for (const std::string& rule : kHumanRules) {
      learn::GoalEvalRequest r;
      r.baseline = rule;
      h.test[rule] = evaluate(run, s, scene_dir, rule, r, eval);
      if (rule == "orca" || rule == "social_force") {
        r.params = (folder / "calibrated" / (rule + ".toml")).string();
        h.test[rule + "_calibrated"] = evaluate(run, s, scene_dir, rule + "_calibrated", r, eval);
      }
      if (run.stop()) return;
    }
    double best = std::numeric_limits<double>::infinity();
    for (const std::string& algo : kHumanAlgos) {
      const learn::TrainConfig defaults = learn::default_config(learn::parse_algo(algo), scene);
      learn::TrainRequest t;
      t.config = scaled_config(run, defaults, seed);
      t.steps_override =
          static_cast<long>(std::llround(static_cast<double>(t.config.total_steps) * run.opt.budget_scale));
      t.scene_path = scene_path;
      t.demos_path = train_csv;
      t.out_dir = (folder / "models" / algo / ("seed_" + std::to_string(seed))).string();
      t.threads = run.opt.threads;
      t.progress = run.opt.progress;
      auto done = train_model(run, t, "human " + s + " train " + algo, defaults);
      if (run.stop() || !done) return;
      (*done)["algo"] = s + "/" + algo;  // the report's budget table
      run.training.push_back(*done);
      learn::GoalEvalRequest r;
      r.model = t.out_dir;
      r.split = "val";
      h.val[algo] = evaluate(run, s, scene_dir, algo, r, eval);
      r.split = "test";
      h.test[algo] = evaluate(run, s, scene_dir, algo, r, eval);
      if (run.stop()) return;
      const double v = cell(h.val[algo], "ade").mean;
      if (std::isfinite(v) && v < best) best = v, h.chosen = algo;
    }
    if (!h.chosen.empty()) h.test[kHumanChosenKey] = h.test[h.chosen];
    write_tracks(run, h, folder);
    run.human.push_back(std::move(h));
  }
}

}  // namespace cg::reproduce
