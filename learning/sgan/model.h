#pragma once
// Social-GAN (Gupta et al., "Social GAN: Socially Acceptable Trajectories with Generative
// Adversarial Networks", CVPR 2018) in the configuration of the authors' released
// checkpoints (docs/social_gan.md): a generator (encoder, optional pooling, context MLP,
// global noise, autoregressive decoder) and a trajectory discriminator (local or pooled).
//
// A batch holds N pedestrians of several scenes (SceneRanges: one SGAN window each). A
// trajectory is stored pedestrian-major: (2T) x N, rows 2t, 2t+1 = step t's (x, y) or
// (dx, dy) in m, so that the same memory read as 2 x (T N) is one column per (pedestrian,
// step), which is how the spatial embeddings see it, and read as (E T) x N after the
// embedding is nn::Lstm's window layout.
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "learning/nn/layers.h"
#include "learning/sgan/layers.h"

namespace cg::sgan {

/// The architecture; defaults are SGAN-20V-20 (no pooling). sgan_def(true) is SGAN-20VP-20.
struct SganDef {
  int obs_len = 8;    ///< observed steps (0.4 s each)
  int pred_len = 12;  ///< predicted steps
  int embed = 16;     ///< spatial embeddings of (dx, dy) and of relative positions
  int encoder_h = 32;
  int decoder_h = 32;
  int mlp = 64;     ///< hidden width of the context MLP and of the discriminator's classifier
  int noise = 8;    ///< global Gaussian noise per scene, the last `noise` entries of the decoder's h_0
  bool pooling = false;
  int pool_mlp = 512;   ///< hidden width of the pooling MLPs
  int bottleneck = 8;   ///< the generator's pooled vector
  int disc_h = 48;      ///< the discriminator's LSTM
  bool disc_global = false;     ///< pooled ("global") discriminator
  bool disc_output_relu = true;  ///< the authors' make_mlp puts a ReLU after the score (docs/social_gan.md)

  /// Key/value pairs of every field (checkpoint headers; require_header compares them).
  std::vector<std::pair<std::string, std::string>> describe() const;
};

/// SGAN-20V-20 (pooling = false) or SGAN-20VP-20 (pooling in the generator, a global discriminator).
SganDef sgan_def(bool pooling);

/// Initialisation of the authors' code: Linear weights kaiming-normal N(0, 2/in) (their
/// init_weights), biases U(±1/√in), LSTM weights and both biases U(±1/√H) (torch's defaults;
/// our single bias gets the sum of two). W: out x in, b: out (any Linear's or LSTM's views).
template <class S>
void init_linear(nn::Linear<S>& layer, nn::Rng& rng);
template <class S>
void init_lstm(MatMap<S> W, nn::VecMap<S> b, nn::Rng& rng);

/// A network's flat parameter and gradient vectors (learning/nn's convention): its layers hold
/// views into them, so copying a network copies these values and keeps its own views.
template <class S>
class FlatParams {
 public:
  Vec<S>& params() { return params_; }
  const Vec<S>& params() const { return params_; }
  Vec<S>& grads() { return grads_; }
  Index size() const { return params_.size(); }
  void zero_grad() { grads_.setZero(); }

 protected:
  FlatParams() = default;
  FlatParams(const FlatParams&) = delete;
  /// Copies another network's values (same layout; the buffers, hence the views, stay).
  void copy_values(const FlatParams& other) {
    params_ = other.params_;
    grads_ = other.grads_;
  }
  Vec<S> params_, grads_;
};

template <class S>
class Generator : public FlatParams<S> {
 public:
  Generator(const SganDef& def, std::uint64_t seed);
  Generator(const Generator& other) : Generator(other.def_, NoInit{}) { this->copy_values(other); }
  Generator& operator=(const Generator& other) {
    this->copy_values(other);
    return *this;
  }

  const SganDef& def() const { return def_; }
  /// Rows of the context, decoder_h - noise: the decoder's h_0 is [context; z].
  Index context_size() const { return def_.decoder_h - def_.noise; }

  /// Encoder over obs_rel ((2 obs_len) x N) and, with pooling, the pooling module at the last
  /// observed positions last_pos (2 x N, m); then the context MLP (ReLU after both layers, as
  /// the authors' make_mlp). Returns the context, context_size() x N.
  const Mat<S>& encode(const MatRef<S>& obs_rel, const MatRef<S>& last_pos, const SceneRanges& scenes);
  /// Backward of encode() from dctx (context_size() x N).
  void encode_backward(const MatRef<S>& dctx);

  /// The decoder from h_0 (decoder_h x B, c_0 = 0) and the last observed displacement
  /// last_rel (2 x B): each step embeds the previous displacement, steps the LSTM, and maps
  /// h_t to the next displacement. Returns the predicted displacements, (2 pred_len) x B.
  const Mat<S>& decode(const MatRef<S>& h0, const MatRef<S>& last_rel);
  /// Backward of decode() from dpred ((2 pred_len) x B); writes dh0 (decoder_h x B).
  void decode_backward(const MatRef<S>& dpred, Mat<S>& dh0);
  /// decode() without caches for backward, for sampling: the same displacements up to
  /// rounding, `steps` (<= pred_len) of them, (2 steps) x B. Since the next input is an affine
  /// map of h (x_t = W_de (W_r h_{t-1} + b_r) + b_de), each step after the first is one product
  /// of the 4H x H matrix W_h + W_x W_de W_r with h_{t-1}: no embedding, a third fewer FLOPs.
  /// Const: threads may share one generator.
  void sample(const MatRef<S>& h0, const MatRef<S>& last_rel, Index steps, Mat<S>& pred) const;

 private:
  struct NoInit {};
  Generator(const SganDef& def, NoInit);
  void bind();

  SganDef def_;
  ParamLayout layout_;
  DisplacementEncoder<S> encoder_;  // the authors' Encoder: Linear 2 -> embed, LSTM -> encoder_h
  SocialPooling<S> pool_;
  nn::Mlp<S> context_;
  nn::Linear<S> dec_embed_;
  LstmSteps<S> decoder_;
  nn::Linear<S> to_rel_;
  // encode caches
  Mat<S> ctx_in_, ctx_, dctx_in_, dpre_, dh_;
  // decode caches: step t's embedding input (2 x B block t of dec_in_), displacement, hidden
  Mat<S> dec_in_, xe_, rel_, pred_, hs_, drel_, dxe_, dx_, dh_t_, drel_t_;
};

/// h_0 of the decoder for every pedestrian: [ctx; z_s] with z_s (noise x 1) the noise of its
/// scene s (z: noise x scenes, one Gaussian vector per scene: the authors' "global" noise).
template <class S>
void initial_state(const MatRef<S>& ctx, const MatRef<S>& z, const SceneRanges& scenes, Mat<S>& h0);

/// The discriminator: embedding and LSTM (disc_h) over all obs_len + pred_len displacements,
/// optionally pooled at the first positions (the authors pass traj[0]), then a classifier
/// disc_h -> mlp -> 1 with ReLU (and, with disc_output_relu, a ReLU on the score).
template <class S>
class TrajectoryDiscriminator : public FlatParams<S> {
 public:
  TrajectoryDiscriminator(const SganDef& def, std::uint64_t seed);
  TrajectoryDiscriminator(const TrajectoryDiscriminator& other) : TrajectoryDiscriminator(other.def_, NoInit{}) {
    this->copy_values(other);
  }
  TrajectoryDiscriminator& operator=(const TrajectoryDiscriminator& other) {
    this->copy_values(other);
    return *this;
  }

  /// traj_rel: (2 (obs_len + pred_len)) x N displacements; first_pos: 2 x N (m). Returns the
  /// scores (the BCE's logits), 1 x N.
  const Mat<S>& forward(const MatRef<S>& traj_rel, const MatRef<S>& first_pos, const SceneRanges& scenes);
  /// From dscores (1 x N): accumulates gradients; writes dtraj_rel when not null.
  void backward(const MatRef<S>& dscores, Mat<S>* dtraj_rel);
  /// backward()'s dtraj_rel for steps obs_len .. (the predicted part) only, earlier rows zero,
  /// by BPTT down to step obs_len: the generator's step needs no more. D's parameter gradients
  /// are left partly accumulated (the classifier's, the pooling's): zero them before D's own step.
  /// Returns false when no score passes a gradient (every one ReLU'd to 0): dtraj_rel is then
  /// all zero and the caller may skip its own backward.
  bool predicted_backward(const MatRef<S>& dscores, Mat<S>& dtraj_rel);

 private:
  struct NoInit {};
  TrajectoryDiscriminator(const SganDef& def, NoInit);
  void bind();
  /// dL/dh of the encoder from dscores (1 x N) through the score's ReLU, the classifier and the
  /// pooling into dh_; false when no score passes a gradient.
  bool feature_backward(const MatRef<S>& dscores);

  SganDef def_;
  ParamLayout layout_;
  DisplacementEncoder<S> encoder_;  // Linear 2 -> embed, LSTM -> disc_h over all steps
  SocialPooling<S> pool_;
  nn::Mlp<S> classifier_;
  Index rows_ = 0;  // rows of the last forward's traj_rel
  Mat<S> scores_, dlogit_, dfeat_, dh_;
};

}  // namespace cg::sgan
