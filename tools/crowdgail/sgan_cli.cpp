// Social-GAN's train and eval commands (sgan_cli.h).
#include "tools/crowdgail/sgan_cli.h"

#include <CLI/CLI.hpp>
#include <cstdio>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "learning/nn/checkpoint.h"
#include "learning/sgan/evaluate.h"
#include "learning/sgan/train.h"
#include "sim/util/atomic_file.h"
#include "sim/util/errors.h"
#include "tools/crowdgail/command.h"

namespace cg::cli {

namespace fs = std::filesystem;

void run_sgan_train(const SganTrainArgs& a) {
  sgan::SganTrainRequest r;
  r.dataset = a.dataset;
  r.out_dir = a.out;
  r.pooling = a.algo == "sgan-p";
  r.seed = a.seed;
  r.threads = a.threads;
  r.iterations = a.iterations;
  r.progress = !a.quiet;
  r.resume = a.resume;
  std::error_code ec;
  if (r.resume && !fs::is_regular_file(fs::path(a.out) / "state.ckpt", ec)) {
    std::fprintf(stderr,
                 "crowdgail train --resume: %s has no checkpoint yet (the run stopped before its first); "
                 "training from the start\n",
                 a.out.c_str());
    r.resume = false;
  }
  sgan::SganTrainSummary s;
  {
    const SigintScope sigint;
    s = sgan::train_sgan(r);
  }
  std::printf("%s: %ld iterations, %.1f s%s; best val ADE %.3f FDE %.3f at iteration %ld; model in %s/model.ckpt\n",
              a.algo.c_str(), s.iterations, s.wall_seconds, s.interrupted ? " (interrupted, checkpoint saved)" : "",
              s.best_val_ade, s.best_val_fde, s.best_iteration, a.out.c_str());
  if (s.interrupted) throw CLI::RuntimeError(130);
}

bool is_sgan_model(const std::string& model_dir) {
  const std::string path = model_dir + "/model.ckpt";
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) return false;
  const nn::Checkpoint ckpt = nn::load_checkpoint(path);
  const std::string* m = ckpt.find("model");
  return m && *m == "social_gan";
}

void run_sgan_eval(const SganEvalArgs& a) {
  const sgan::Generator<float> gen = sgan::load_generator(a.model + "/model.ckpt");
  const sgan::SganDef& d = gen.def();
  const std::string test = (fs::path(a.dataset) / "test").string();
  std::error_code ec;
  if (!fs::is_directory(test, ec))
    throw InputError({a.dataset}, "no test/ folder; a Social-GAN model is scored on the test split of the scene it "
                                  "was trained for (e.g. --dataset assets/eth_ucy/zara1)");
  SganOptions so;
  so.obs_len = d.obs_len;
  so.pred_len = d.pred_len;
  const std::vector<SganWindow> windows = sgan::folder_windows(test, so);
  if (windows.empty()) throw InputError({test}, "no Social-GAN window (20 frames with 2 or more pedestrians)");
  sgan::SampleOptions o;
  o.samples = a.samples;
  o.seed = a.seed;
  o.threads = a.threads;
  const std::vector<sgan::WindowPrediction> pred = sgan::sample_windows(gen, windows, o);
  const sgan::SganMetrics m = sgan::score_predictions(windows, pred, d.obs_len, d.pred_len);
  const std::string method = d.pooling ? "SGAN-20VP-20 (sgan-p)" : "SGAN-20V-20 (sgan)";
  const std::string scene = fs::path(a.dataset).filename().string();

  if (!a.out.empty()) {
    std::ostringstream csv;
    csv << "window,sample,ped,step,x,y\n" << std::setprecision(9);
    for (size_t w = 0; w < windows.size(); ++w)
      for (size_t k = 0; k < pred[w].size(); ++k)
        for (size_t i = 0; i < windows[w].tracks.size(); ++i)
          for (int t = 0; t < d.pred_len; ++t)
            csv << w << ',' << k << ',' << windows[w].tracks[i].ped << ',' << t + 1 << ','
                << pred[w][k](2 * t, static_cast<Eigen::Index>(i)) << ',' << pred[w][k](2 * t + 1, static_cast<Eigen::Index>(i))
                << '\n';
    write_file_atomic(a.out, csv.str());
  }
  if (!a.json.empty()) {
    const nlohmann::ordered_json j = sgan::sgan_report(m, d, a.dataset, a.model, a.samples, a.seed);
    write_file_atomic(a.json, j.dump(2) + "\n");
  }
  std::cout << std::fixed << std::setprecision(3) << method << " on " << scene << "'s test windows, best of "
            << a.samples << " (obs " << d.obs_len << ", pred " << d.pred_len << ")\n"
            << "  windows " << m.windows << ", trajectories " << m.trajectories << "\n"
            << "  Social-GAN's rule (per window):  ADE " << m.ade << "  FDE " << m.fde << "\n"
            << "  per pedestrian best of " << a.samples << ":     ADE " << m.ade_per_ped << "  FDE " << m.fde_per_ped
            << "\n";
}

}  // namespace cg::cli
