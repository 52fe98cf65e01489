#pragma once
// Training Social-GAN as its authors did (scripts/train.py; docs/social_gan.md lists where we
// follow their code and where we differ): batches of 64 windows, per iteration one
// discriminator step and one generator step, each on a fresh batch; Adam (G 1e-4, D 1e-3);
// the variety loss over k = 20 samples plus the adversarial term; the generator's gradient
// clipped to norm 2; 200 epochs counted as int(200 · windows / 64) iterations; every 100
// iterations the generator is scored on the split's val windows (ADE of one sample) and the
// best one kept.
//
// MODEL_DIR holds: model.ckpt (the generator with the lowest val ADE), state.ckpt (both
// networks, both optimisers, counters: what --resume needs), train_log.csv (one row per
// validation).
#include <cstdint>
#include <string>
#include <vector>

#include "learning/nn/optim.h"
#include "learning/sgan/data.h"
#include "learning/sgan/model.h"

namespace cg::sgan {

struct SganHyper {
  int batch = 64;             ///< windows per step
  int k = 20;                 ///< samples of the variety loss
  double l2_weight = 1.0;     ///< weight of the variety loss
  double g_lr = 1e-4, d_lr = 1e-3;
  double g_clip = 2.0;        ///< max global norm of the generator's gradient (0: none)
  double real_label_min = 0.7, real_label_max = 1.2;  ///< label smoothing of "real" (one draw per step)
  double epochs = 200;        ///< schedule: int(epochs · windows / batch) iterations
  int checkpoint_every = 100; ///< iterations between validations / checkpoints
};

/// What one iteration measured.
struct SganStepStats {
  double d_loss = 0;  ///< BCE(real, smoothed 1) + BCE(fake, 0)
  double d_real = 0;  ///< mean score (after the output ReLU, if any) of real trajectories
  double d_fake = 0;  ///< of generated ones
  double g_adv = 0;   ///< BCE(fake, smoothed 1) of the last sample
  double g_l2 = 0;    ///< variety loss (times l2_weight)
};

/// The networks and optimisers of a run, and the two steps of an iteration.
struct SganLearner {
  /// `threads` share the generator step's k samples and run the halves of both steps side by
  /// side (the results do not depend on the count).
  SganLearner(const SganDef& def, const SganHyper& hyper, std::uint64_t seed, int threads = 1);
  SganDef def;
  SganHyper hyper;
  Generator<float> gen;
  TrajectoryDiscriminator<float> disc;
  nn::Adam<float> gen_adam, disc_adam;

  /// One discriminator step on `b`: one generated sample per pedestrian (the generator is not
  /// differentiated), real and fake scored as two halves. Fills d_loss, d_real, d_fake.
  void discriminator_step(const SganBatch& b, nn::Rng& rng, SganStepStats& st);
  /// One generator step on `b`: k samples, the variety loss over them, the adversarial loss
  /// of the last one, clipping, Adam. Fills g_adv, g_l2.
  void generator_step(const SganBatch& b, nn::Rng& rng, SganStepStats& st);

 private:
  int threads_ = 1;
  // The second halves of the two steps (fake scores in D's step, the variety loss's pass in
  // G's), on their own thread when threads > 1; their gradients are added to the networks'.
  Generator<float> helper_gen_;
  TrajectoryDiscriminator<float> helper_disc_;
};

struct SganTrainRequest {
  std::string dataset;  ///< DIR/<scene>: its train/ and val/ folders
  std::string out_dir;
  bool pooling = false;  ///< sgan-p: SGAN-20VP-20
  std::uint64_t seed = 1;
  int threads = 1;        ///< validation batches in parallel (results do not depend on it)
  bool resume = false;
  long iterations = -1;   ///< >= 0: replaces the epoch schedule
  SganHyper hyper;
  bool progress = true;
};

struct SganTrainSummary {
  long iterations = 0;
  double wall_seconds = 0;
  long best_iteration = 0;
  double best_val_ade = 0, best_val_fde = 0;
  bool interrupted = false;
};

/// The whole run on request.dataset's train/ and val/; InputError for bad inputs,
/// learn::TrainingDiverged on a NaN.
SganTrainSummary train_sgan(const SganTrainRequest& request);
/// The same on given windows (request.dataset unused). With no val windows there is no
/// selection: model.ckpt is the generator of the last iteration (what the authors'
/// evaluate_model.py scores), and the log's val columns are nan.
SganTrainSummary train_sgan(const std::vector<SganWindow>& train, const std::vector<SganWindow>& val,
                            const SganTrainRequest& request);

/// A trained generator (MODEL_DIR/model.ckpt); InputError when the file is not one.
Generator<float> load_generator(const std::string& path);

}  // namespace cg::sgan
