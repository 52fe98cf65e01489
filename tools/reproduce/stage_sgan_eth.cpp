// Stage 4c of `crowdgail reproduce`, the full run only: Social-GAN on ETH/UCY's five
// leave-one-scene-out splits, trained and scored as its authors did (stages.h;
// docs/social_gan.md). Per scene S and variant A (sgan = SGAN-20V-20, sgan-p = SGAN-20VP-20),
// under DIR/social_gan/S/A/:
//   seed_K/     crowdgail train --algo A --dataset D/S (model.ckpt, state.ckpt, train_log.csv, done.json)
//   test.json   crowdgail eval --protocol sgan --samples 20 on S's test/
// then social_gan.csv / social_gan.md, ours beside the published table (tables: stage 5).
#include <cmath>
#include <cstdio>
#include <limits>
#include <sstream>

#include "learning/sgan/evaluate.h"
#include "sim/util/atomic_file.h"
#include "sim/util/errors.h"
#include "tools/reproduce/command_line.h"
#include "tools/reproduce/stages.h"

namespace cg::reproduce {
namespace {

const char* const kSganVariants[] = {"sgan", "sgan-p"};

std::string sgan_variant_label(const std::string& algo) { return algo == "sgan-p" ? "SGAN-20VP-20" : "SGAN-20V-20"; }

/// An eval --protocol sgan report of `samples` samples with finite ADE/FDE; nullopt otherwise.
std::optional<json> read_sgan_report(const fs::path& p) {
  auto j = read_json(p);
  if (!j || string_field(*j, "protocol") != "sgan" || int_field(*j, "samples") != kSganSamples) return std::nullopt;
  for (const char* k : {"ade", "fde", "ade_per_ped", "fde_per_ped"})
    if (!j->contains(k) || !(*j)[k].is_number() || !std::isfinite((*j)[k].get<double>())) return std::nullopt;
  return j;
}

/// One split: the windows its trainings read, and what each training is expected to take.
struct SganSplit {
  std::string scene, dir;  ///< "zara1", D/zara1
  std::vector<SganWindow> train, val;
  long iterations = 0;
  double expected[2] = {0, 0};  ///< s, sgan and sgan-p (kSgan*TrajPerSecond)
};

SganSplit load_split(const Run& run, const std::string& dataset, const std::string& scene) {
  SganSplit s;
  s.scene = scene;
  s.dir = (fs::path(dataset) / scene).string();
  const SganOptions so;  // obs 8, pred 12, skip 1: the authors' loader
  for (const char* split : {"train", "val", "test"}) {
    const fs::path folder = fs::path(s.dir) / split;
    std::error_code ec;
    if (!fs::is_directory(folder, ec))
      throw InputError({folder.string()}, "no such folder; Social-GAN's ETH/UCY stage needs train/, val/ and test/ of "
                                          "each of eth, hotel, univ, zara1, zara2 (their layout)");
  }
  s.train = sgan::folder_windows((fs::path(s.dir) / "train").string(), so);
  s.val = sgan::folder_windows((fs::path(s.dir) / "val").string(), so);
  if (s.train.empty())
    throw InputError({(fs::path(s.dir) / "train").string()}, "no Social-GAN window (20 frames with 2 or more pedestrians)");
  s.iterations = sgan_iterations(run, s.train.size());
  const sgan::SganHyper hyper;
  // An iteration reads two batches of `batch` windows of the split's mean size.
  const double per_iteration = 2.0 * hyper.batch * static_cast<double>(sgan::count_trajectories(s.train)) /
                               static_cast<double>(s.train.size());
  s.expected[0] = static_cast<double>(s.iterations) * per_iteration / kSganTrajPerSecond;
  s.expected[1] = static_cast<double>(s.iterations) * per_iteration / kSganPoolTrajPerSecond;
  return s;
}

/// Every split of kSganReference, in training order.
std::vector<SganSplit> load_splits(const Run& run, const std::string& dataset) {
  std::vector<SganSplit> splits;
  for (const SganReference& ref : kSganReference) splits.push_back(load_split(run, dataset, ref.scene));
  return splits;
}

double total_expected(const std::vector<SganSplit>& splits) {
  double total = 0;
  for (const SganSplit& s : splits) total += s.expected[0] + s.expected[1];
  return total;
}

/// Scores the model on the split's test/ (stage `name`) unless test.json is there, newer than
/// model.ckpt; returns the report (null when missing).
json evaluate_sgan(Run& run, const SganSplit& s, const std::string& name, const std::string& model,
                   const fs::path& report) {
  run.commands.push_back(CommandLine("crowdgail eval")
                             .opt("--protocol", "sgan")
                             .opt("--dataset", s.dir)
                             .opt("--model", model)
                             .opt_int("--samples", kSganSamples)
                             .opt_int("--seed", static_cast<long long>(kSganEvalSeed))
                             .opt("--json", report.string())
                             .opt_int("--threads", run.opt.threads)
                             .str());
  const fs::path ckpt = fs::path(model) / "model.ckpt";
  stage(
      run, name, [&] { return read_sgan_report(report) && not_older(report, ckpt); },
      [&] {
        const sgan::Generator<float> gen = sgan::load_generator(ckpt.string());
        SganOptions so;
        so.obs_len = gen.def().obs_len;
        so.pred_len = gen.def().pred_len;
        const std::vector<SganWindow> test = sgan::folder_windows((fs::path(s.dir) / "test").string(), so);
        if (test.empty())
          throw InputError({(fs::path(s.dir) / "test").string()}, "no Social-GAN window (20 frames with 2 or more "
                                                                  "pedestrians)");
        sgan::SampleOptions o;
        o.samples = kSganSamples;
        o.seed = kSganEvalSeed;
        o.threads = run.opt.threads;
        const sgan::SganMetrics m =
            sgan::score_predictions(test, sgan::sample_windows(gen, test, o), so.obs_len, so.pred_len);
        fs::create_directories(report.parent_path());
        write_file_atomic(report.string(),
                          sgan::sgan_report(m, gen.def(), s.dir, model, kSganSamples, kSganEvalSeed).dump(2) + "\n");
      });
  const auto j = read_sgan_report(report);
  return j ? *j : json();
}

/// The row of run.sgan_eth for (scene, algo); null when missing.
json find_row(const Run& run, const std::string& scene, const std::string& algo) {
  for (const json& r : run.sgan_eth)
    if (r.value("scene", std::string()) == scene && r.value("algo", std::string()) == algo) return r;
  return json();
}

}  // namespace

double sgan_eth_expected_seconds(const Run& run) {
  if (run.opt.quick) return 0;
  const std::string dataset = eth_ucy_dataset(run);
  return dataset.empty() ? 0 : total_expected(load_splits(run, dataset));
}

void social_gan_eth_ucy(Run& run) {
  if (run.opt.quick) {
    run.notes.push_back("Social-GAN on ETH/UCY: the full run only (ten 200-epoch trainings); not in --quick.");
    return;
  }
  const std::string dataset = eth_ucy_dataset(run);
  if (dataset.empty()) return;  // the ETH/UCY stage's note says why (--no-eth-ucy, or no dataset)
  const std::vector<SganSplit> splits = load_splits(run, dataset);
  const int seed = run.training_seeds.front();
  for (const SganSplit& s : splits)
    for (int v = 0; v < 2; ++v)
      run.say("social_gan " + s.scene + " " + kSganVariants[v] + ": " + std::to_string(s.train.size()) +
              " train windows, " + std::to_string(s.iterations) + " iterations, expected wall time about " +
              secs(s.expected[v]));
  const double total = total_expected(splits);
  run.say("social_gan: 10 trainings, expected wall time about " + secs(total) +
          " on 2 idle cores (resumable: finished trainings are kept, an interrupted one resumes)");
  run.notes.push_back("Social-GAN on ETH/UCY: expected wall time about " + secs(total) +
                      " for the ten trainings (protocol.h kSgan*TrajPerSecond, measured on 2 idle cores; at load "
                      "average 10-20 expect 4-5x longer).");

  for (const SganSplit& s : splits)
    for (const std::string algo : kSganVariants) {
      const fs::path folder = run.dir / "social_gan" / s.scene / algo;
      sgan::SganTrainRequest r;
      r.dataset = s.dir;
      r.out_dir = (folder / ("seed_" + std::to_string(seed))).string();
      r.pooling = algo == "sgan-p";
      r.seed = static_cast<std::uint64_t>(seed);
      r.iterations = sgan_iterations(run, s.train.size());
      CommandLine c("crowdgail train");
      c.opt("--algo", algo).opt("--dataset", s.dir).opt("--out", r.out_dir).opt_int("--seed", seed);
      if (run.opt.budget_scale != 1.0) c.opt_int("--iterations", r.iterations);
      run.commands.push_back(c.opt_int("--threads", run.opt.threads).str());
      const std::string name = "social_gan " + s.scene + " " + algo;
      auto done = train_social_gan(run, name + " train seed " + std::to_string(seed), s.train, s.val, r);
      if (run.stop() || !done) return;
      json row = evaluate_sgan(run, s, name + " eval", r.out_dir, folder / "test.json");
      if (run.stop()) return;
      if (!row.is_object()) continue;
      row["algo"] = algo;
      row["training_seed"] = seed;
      row["iterations"] = (*done)["iterations"];
      row["schedule"] = s.iterations;
      row["best_iteration"] = done->value("best_iteration", json());
      row["wall_seconds"] = (*done)["wall_seconds"];
      run.sgan_eth.push_back(row);
      (*done)["algo"] = s.scene + "/" + algo;  // the report's budget table
      run.training.push_back(*done);
    }
}

std::string sgan_eth_tables(Run& run) {
  std::ostringstream csv, md;
  csv << "scene,method,variant,training_seed,iterations,ade,fde,ade_per_ped,fde_per_ped,published_ade,published_fde,"
         "model_zoo_ade,model_zoo_fde\n";
  md << "Social-GAN trained on each split's train/ (selected on val/ every 100 iterations), scored on its test/, best "
        "of "
     << kSganSamples << " by the authors' rule (ADE / FDE in m; in brackets the per-pedestrian best of "
     << kSganSamples
     << "). Training seed " << run.training_seeds.front()
     << ". Published: Gupta et al. 2018, Table 1; model zoo: the authors' released SGAN-20V-20 checkpoints.\n\n"
        "| scene | ours SGAN-20V-20 | published | model zoo | ours SGAN-20VP-20 | published |\n"
        "|---|---|---|---|---|---|\n";
  double sum[2][2] = {{0, 0}, {0, 0}}, ref_sum[3][2] = {{0, 0}, {0, 0}, {0, 0}};
  int scenes[2] = {0, 0};
  auto pair = [](double a, double f) { return fixed_cell(a, 3) + " / " + fixed_cell(f, 3); };
  for (const SganReference& ref : kSganReference) {
    md << "| " << ref.scene;
    for (int v = 0; v < 2; ++v) {
      const std::string algo = kSganVariants[v];
      const json row = find_row(run, ref.scene, algo);
      const double ade = number_field(row, "ade"), fde = number_field(row, "fde");
      const double pub_ade = v ? ref.vp_ade : ref.v_ade, pub_fde = v ? ref.vp_fde : ref.v_fde;
      csv << ref.scene << "," << sgan_variant_label(algo) << "," << algo << ","
          << (row.is_object() ? std::to_string(row.value("training_seed", 0)) : "") << ","
          << (row.is_object() ? std::to_string(row.value("iterations", 0L)) : "") << "," << csv_num(ade) << ","
          << csv_num(fde) << "," << csv_num(number_field(row, "ade_per_ped")) << ","
          << csv_num(number_field(row, "fde_per_ped")) << "," << csv_num(pub_ade) << "," << csv_num(pub_fde) << ","
          << (v ? "" : csv_num(ref.zoo_ade)) << "," << (v ? "" : csv_num(ref.zoo_fde)) << "\n";
      md << " | "
         << (row.is_object() ? pair(ade, fde) + " (" + pair(number_field(row, "ade_per_ped"), number_field(row, "fde_per_ped")) + ")"
                             : "not run")
         << " | " << fixed_cell(pub_ade, 2) << " / " << fixed_cell(pub_fde, 2);
      if (v == 0) md << " | " << fixed_cell(ref.zoo_ade, 2) << " / " << fixed_cell(ref.zoo_fde, 2);
      if (std::isfinite(ade)) sum[v][0] += ade, sum[v][1] += fde, ++scenes[v];
      ref_sum[v][0] += pub_ade, ref_sum[v][1] += pub_fde;
    }
    ref_sum[2][0] += ref.zoo_ade, ref_sum[2][1] += ref.zoo_fde;
    md << " |\n";
  }
  const double n = static_cast<double>(kSganReference.size());
  auto mean = [&](int v, int k) { return scenes[v] > 0 ? sum[v][k] / scenes[v] : std::numeric_limits<double>::quiet_NaN(); };
  md << "| average |";
  for (int v = 0; v < 2; ++v) {
    const std::string algo = kSganVariants[v];
    csv << "average," << sgan_variant_label(algo) << "," << algo << ",,," << csv_num(mean(v, 0)) << ","
        << csv_num(mean(v, 1)) << ",,," << csv_num(ref_sum[v][0] / n) << "," << csv_num(ref_sum[v][1] / n)
        << "," << (v ? "" : csv_num(ref_sum[2][0] / n)) << "," << (v ? "" : csv_num(ref_sum[2][1] / n)) << "\n";
    md << " " << pair(mean(v, 0), mean(v, 1)) << " (" << scenes[v] << " of " << kSganReference.size() << " scenes) | "
       << fixed_cell(ref_sum[v][0] / n, 2) << " / " << fixed_cell(ref_sum[v][1] / n, 2) << " |";
    if (v == 0) md << " " << fixed_cell(ref_sum[2][0] / n, 2) << " / " << fixed_cell(ref_sum[2][1] / n, 2) << " |";
  }
  md << "\n";
  write_if_changed(run.path("social_gan.csv"), csv.str());
  write_if_changed(run.path("social_gan.md"), md.str());
  return md.str();
}

}  // namespace cg::reproduce
