// Sampling and the authors' ADE/FDE (evaluate.h).
#include "learning/sgan/evaluate.h"

#include <algorithm>
#include <filesystem>
#include <limits>
#include <stdexcept>

#include "learning/rollout.h"
#include "sim/util/parallel.h"

namespace cg::sgan {

std::vector<WindowPrediction> sample_windows(const Generator<float>& generator, const std::vector<SganWindow>& windows,
                                             const SampleOptions& o) {
  if (o.samples < 1) throw std::invalid_argument("sample_windows: samples must be >= 1");
  const SganDef& d = generator.def();
  const size_t chunks = (windows.size() + static_cast<size_t>(o.batch) - 1) / static_cast<size_t>(o.batch);
  std::vector<WindowPrediction> out(windows.size());
  parallel_for(
      chunks, o.threads, [&] { return Generator<float>(generator); },
      [&](Generator<float>& gen, size_t c) {
        std::vector<int> which;
        for (size_t w = c * static_cast<size_t>(o.batch); w < std::min(windows.size(), (c + 1) * o.batch); ++w)
          which.push_back(static_cast<int>(w));
        const SganBatch b = make_batch(windows, which, d.obs_len, d.pred_len);
        const Mat<float> ctx = gen.encode(b.obs_rel, b.last_pos, b.scenes);
        Mat<float> z(d.noise, static_cast<Index>(b.scenes.size())), h0, rel;
        for (int k = 0; k < o.samples; ++k) {
          for (size_t s = 0; s < b.scenes.size(); ++s) {
            nn::Rng rng(learn::task_seed(o.seed, static_cast<std::uint64_t>(b.windows[s]) * o.samples + k));
            for (Index r = 0; r < d.noise; ++r) z(r, static_cast<Index>(s)) = static_cast<float>(rng.normal());
          }
          initial_state<float>(ctx, z, b.scenes, h0);
          gen.sample(h0, b.obs_rel.bottomRows(2), d.pred_len, rel);
          for (size_t s = 0; s < b.scenes.size(); ++s) {
            const auto [first, last] = b.scenes[s];
            Mat<float> abs(2 * d.pred_len, last - first);
            Mat<float> pos = b.last_pos.middleCols(first, last - first);
            for (int t = 0; t < d.pred_len; ++t) {
              pos += rel.block(2 * t, first, 2, last - first);  // relative_to_abs: cumulative sum
              abs.middleRows(2 * t, 2) = pos;
            }
            out[static_cast<size_t>(b.windows[s])].push_back(std::move(abs));
          }
        }
      });
  return out;
}

SganMetrics score_predictions(const std::vector<SganWindow>& windows, const std::vector<WindowPrediction>& predictions,
                              int obs_len, int pred_len) {
  SganMetrics m;
  m.windows = static_cast<int>(windows.size());
  double ade_sum = 0, fde_sum = 0, ade_ped = 0, fde_ped = 0;
  for (size_t w = 0; w < windows.size(); ++w) {
    const auto& tracks = windows[w].tracks;
    const WindowPrediction& p = predictions.at(w);
    const size_t n = tracks.size();
    std::vector<double> ped_ade(n, std::numeric_limits<double>::infinity()), ped_fde = ped_ade;
    double win_ade = std::numeric_limits<double>::infinity(), win_fde = win_ade;
    for (const Mat<float>& sample : p) {
      double sa = 0, sf = 0;  // summed over the window's pedestrians
      for (size_t i = 0; i < n; ++i) {
        double a = 0, f = 0;
        for (int t = 0; t < pred_len; ++t) {
          const Vec2 truth = tracks[i].positions[static_cast<size_t>(obs_len + t)];
          const double e = std::hypot(sample(2 * t, static_cast<Index>(i)) - truth.x,
                                      sample(2 * t + 1, static_cast<Index>(i)) - truth.y);
          a += e;
          if (t + 1 == pred_len) f = e;
        }
        sa += a;
        sf += f;
        ped_ade[i] = std::min(ped_ade[i], a / pred_len);
        ped_fde[i] = std::min(ped_fde[i], f);
      }
      win_ade = std::min(win_ade, sa);
      win_fde = std::min(win_fde, sf);
    }
    ade_sum += win_ade;
    fde_sum += win_fde;
    for (size_t i = 0; i < n; ++i) ade_ped += ped_ade[i], fde_ped += ped_fde[i];
    m.trajectories += static_cast<long>(n);
  }
  const double T = static_cast<double>(m.trajectories);
  m.ade = ade_sum / (T * pred_len);
  m.fde = fde_sum / T;
  m.ade_per_ped = ade_ped / T;
  m.fde_per_ped = fde_ped / T;
  return m;
}

nlohmann::ordered_json sgan_report(const SganMetrics& m, const SganDef& def, const std::string& dataset,
                                   const std::string& model, int samples, std::uint64_t seed) {
  return nlohmann::ordered_json{
      {"protocol", "sgan"},
      {"dataset", dataset},
      {"scene", std::filesystem::path(dataset).filename().string()},
      {"model", model},
      {"method", def.pooling ? "sgan-p" : "sgan"},
      {"obs_len", def.obs_len},
      {"pred_len", def.pred_len},
      {"samples", samples},
      {"seed", seed},
      {"windows", m.windows},
      {"trajectories", m.trajectories},
      {"ade", m.ade},
      {"fde", m.fde},
      {"rule",
       "Social-GAN's evaluate_model.py: per window, the minimum over the samples of the error summed over the "
       "window's pedestrians; summed over windows; ADE divided by trajectories x pred_len, FDE by trajectories "
       "(the minima of ADE and FDE taken separately)"},
      {"ade_per_ped", m.ade_per_ped},
      {"fde_per_ped", m.fde_per_ped},
      {"per_ped_rule", "per pedestrian, min over the samples of its ADE and, separately, of its FDE; mean over "
                       "pedestrians"}};
}

}  // namespace cg::sgan
