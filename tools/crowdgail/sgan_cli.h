#pragma once
// Social-GAN in `crowdgail train --algo sgan|sgan-p` and `crowdgail eval --protocol sgan --model`
// (learning/sgan/): the two commands' option structs hand over to these functions.
#include <cstdint>
#include <string>

namespace cg::cli {

struct SganTrainArgs {
  std::string algo;     ///< sgan | sgan-p
  std::string dataset;  ///< DIR/<scene> with train/ and val/
  std::string out;
  std::uint64_t seed = 1;
  int threads = 1;
  bool resume = false, quiet = false;
  long iterations = -1;  ///< >= 0: replaces the 200-epoch schedule
};
/// Trains and prints the summary line; throws CLI::RuntimeError(130) after Ctrl-C.
void run_sgan_train(const SganTrainArgs& args);

/// True when MODEL_DIR/model.ckpt is a Social-GAN generator (its header says so).
bool is_sgan_model(const std::string& model_dir);

struct SganEvalArgs {
  std::string dataset;  ///< one scene folder with test/
  std::string model, json, out;
  int samples = 20;
  std::uint64_t seed = 0;
  int threads = 1;
};
/// Samples the generator on the scene's test windows; prints the table, writes --json and
/// --out (PRED.csv: window,sample,ped,step,x,y) only after everything was computed.
void run_sgan_eval(const SganEvalArgs& args);

}  // namespace cg::cli
