#pragma once
// Sampling a trained generator on Social-GAN windows and scoring it the authors' way
// (scripts/evaluate_model.py) and per pedestrian.
#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "learning/sgan/data.h"
#include "learning/sgan/model.h"

namespace cg::sgan {

struct SampleOptions {
  int samples = 20;        ///< K trajectories per pedestrian
  std::uint64_t seed = 0;  ///< window w's sample k draws its noise from task_seed(seed, w K + k)
  int threads = 1;         ///< batches in parallel; results do not depend on it
  int batch = 64;          ///< windows per forward pass (fixed, so the numbers do not depend on threads)
};

/// Predicted absolute positions of one window: [sample] -> (2 pred_len) x n (m), column i =
/// the window's track i.
using WindowPrediction = std::vector<Mat<float>>;

/// K samples for every window (in order).
std::vector<WindowPrediction> sample_windows(const Generator<float>& generator, const std::vector<SganWindow>& windows,
                                             const SampleOptions& options);

struct SganMetrics {
  int windows = 0;
  long trajectories = 0;
  /// m. The authors' rule: per window the minimum over the K samples of the error summed over
  /// the window's pedestrians (ADE: over their steps too), summed over windows, divided by
  /// trajectories x pred_len (ADE) or trajectories (FDE). ADE's and FDE's minima are taken
  /// separately, as theirs.
  double ade = 0.0, fde = 0.0;
  /// m. Best-of-K per pedestrian: the mean over pedestrians of min_k ADE and of min_k FDE.
  double ade_per_ped = 0.0, fde_per_ped = 0.0;
};

/// Scores predictions (from sample_windows) against the windows' futures.
SganMetrics score_predictions(const std::vector<SganWindow>& windows, const std::vector<WindowPrediction>& predictions,
                              int obs_len, int pred_len);

/// What `crowdgail eval --protocol sgan --json` writes: `m` of the generator `def` (MODEL_DIR
/// `model`) on the test windows of the scene folder `dataset`, best of `samples` at `seed`,
/// with the two rules spelled out.
nlohmann::ordered_json sgan_report(const SganMetrics& m, const SganDef& def, const std::string& dataset,
                                   const std::string& model, int samples, std::uint64_t seed);

}  // namespace cg::sgan
