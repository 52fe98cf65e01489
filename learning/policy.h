#pragma once
// A navigation policy as it is trained, saved and run: the actor-critic network, the
// running observation normaliser it shares with the discriminator, and the observation
// layout. Checkpoint file: MODEL_DIR/model.ckpt (learning/nn/checkpoint.h) whose header
// names the format version, the algorithm, the observation spec and the network
// architecture. Version 2 (the critic apart from the actor's LSTM, normalised returns)
// refuses version-1 files: their value head was trained through the shared LSTM.
#include <string>

#include <Eigen/Core>

#include "learning/config.h"
#include "learning/nn/models.h"
#include "learning/nn/normalizer.h"
#include "learning/observation.h"

namespace cg::learn {

/// The network's view of an observation layout (state rows first, then the window).
nn::ObsSpec network_obs(const ObsSpec& spec);

class NavPolicy {
 public:
  /// A fresh policy for `cfg` (weights from cfg.seed).
  explicit NavPolicy(const TrainConfig& cfg);

  Algo algo() const { return algo_; }
  const ObsSpec& spec() const { return spec_; }
  nn::ActorCritic<float>& net() { return net_; }
  const nn::ActorCritic<float>& net() const { return net_; }
  nn::RunningNorm& norm() { return norm_; }
  const nn::RunningNorm& norm() const { return norm_; }

  /// Normalised observations (dim x B) of raw ones (dim x B).
  void normalize(const Eigen::MatrixXf& raw, Eigen::MatrixXf& out) const;

  /// With normalised returns the value head predicts (R - mean) / std of the returns seen
  /// so far (the running statistics below); otherwise R itself.
  bool normalizes_returns() const { return normalize_returns_; }
  nn::RunningNorm& return_norm() { return return_norm_; }
  /// The value head's outputs (1 x B) in return units, in place.
  void to_return_units(Eigen::MatrixXf& v) const;
  /// Returns (N) in the value head's units, in place: its regression targets.
  void to_value_units(Eigen::RowVectorXf& r) const;

  /// Writes model.ckpt-style content into `ckpt` (header + parameters + normaliser).
  void save(nn::Checkpoint& ckpt) const;
  /// Saves to `path` atomically.
  void save(const std::string& path) const;
  /// Loads a policy saved by save(); throws InputError (naming `path`) on a missing,
  /// corrupt or inconsistent file.
  static NavPolicy load(const std::string& path);
  /// Throws InputError (naming `path`) unless `ckpt` is of this build's policy format version.
  static void require_version(const nn::Checkpoint& ckpt, const std::string& path);

 private:
  NavPolicy(Algo algo, const ObsSpec& spec, const nn::ActorCriticDef& def, bool normalize_returns);
  Algo algo_;
  ObsSpec spec_;
  nn::ActorCritic<float> net_;
  nn::RunningNorm norm_;
  bool normalize_returns_ = false;
  nn::RunningNorm return_norm_;  ///< 1 feature: the GAE returns (value targets) of every iteration.
};

/// The ActorCritic definition `cfg` asks for.
nn::ActorCriticDef actor_critic_def(const TrainConfig& cfg);

}  // namespace cg::learn
