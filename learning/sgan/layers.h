#pragma once
// The two layers Social-GAN (Gupta et al., CVPR 2018) adds to learning/nn, and its variety loss:
//  - LstmSteps: an LSTM driven one step at a time from a given h_0 (c_0 = 0), for the
//    generator's autoregressive decoder (each step's input is the previous step's output);
//  - SocialPooling: the pooling module (the paper's Sec. 3.3, the authors' PoolHiddenNet);
//  - variety_loss: the best-of-K L2 loss (the paper's Eq. 6, normalised as the authors' code).
// Same conventions as learning/nn (layers.h): batches are column-major `features x B`,
// parameters are slices of the model's flat vector, backward passes accumulate.
#include <utility>
#include <vector>

#include "learning/nn/layers.h"

namespace cg::sgan {

using nn::Index;
using nn::Mat;
using nn::MatMap;
using nn::MatRef;
using nn::ParamLayout;
using nn::Vec;

/// Column ranges [begin, end) of a batch's scenes (one SGAN window each): pooling and the
/// variety loss look at the pedestrians of one scene together.
using SceneRanges = std::vector<std::pair<Index, Index>>;

/// LSTM run step by step. W: 4H x (I+H) = [W_x | W_h], gates i, f, g, o (as torch.nn.LSTM,
/// whose b_ih + b_hh is our one b: 4H). Step t = 1..T:
///   [i f g o] = [σ σ tanh σ](W [x_t; h_{t-1}] + b),  c_t = f ⊙ c_{t-1} + i ⊙ g,  h_t = o ⊙ tanh(c_t),
/// with h_0 given and c_0 = 0. Every step is cached for backward (one sequence in flight).
template <class S>
class LstmSteps {
 public:
  LstmSteps() = default;
  LstmSteps(Index input, Index hidden, ParamLayout& layout);
  void bind(S* params, S* grads);
  Index input_size() const { return in_; }
  Index hidden_size() const { return hid_; }
  Index offset() const { return offset_; }
  Index size() const { return 4 * hid_ * (in_ + hid_ + 1); }
  MatMap<S> W() const { return {w_, 4 * hid_, in_ + hid_}; }
  nn::VecMap<S> b() const { return {w_ + 4 * hid_ * (in_ + hid_), 4 * hid_}; }

  /// Starts a sequence of at most `steps` steps from h0 (H x B); forgets the previous one.
  void start(const MatRef<S>& h0, Index steps);
  /// One step on x_t (I x B); returns h_t (H x B), valid until the next start().
  Eigen::Block<Mat<S>, Eigen::Dynamic, Eigen::Dynamic, true> step(const MatRef<S>& x);
  /// Backward of the latest step not yet back-propagated, from dh = dL/dh_t coming from
  /// outside the recurrence (H x B; the part through h_{t+1} is added here). Writes
  /// dx = dL/dx_t (I x B).
  void backward_step(const MatRef<S>& dh, Mat<S>& dx);
  /// After backward_step of step 1: accumulates dW, db of all steps (one product) and writes
  /// dh0 = dL/dh_0 (H x B).
  void finish_backward(Mat<S>& dh0);

 private:
  Index in_ = 0, hid_ = 0, offset_ = 0, batch_ = 0, steps_ = 0, back_ = 0, capacity_ = 0;  // capacity_: start()'s steps
  S* w_ = nullptr;
  S* g_ = nullptr;
  Mat<S> xh_;     // (I+H) x (T*B): step t's block [x_t; h_{t-1}]
  Mat<S> gates_;  // 4H x (T*B): activated i, f, g, o
  Mat<S> c_;      // H x (T*B): c_t
  Mat<S> tc_;     // H x (T*B): tanh(c_t)
  Mat<S> h_;      // H x (T*B): h_t
  Mat<S> dgates_;           // 4H x (T*B): dL/d(pre-activation)
  Mat<S> dh_carry_, dc_, dxh_;  // recurrence carries: dL/dh_{t-1} (through W_h), dL/dc_{t-1}
  Mat<S> Wt_;               // (I+H) x 4H: Wᵀ during backward
};

/// The authors' Encoder: a spatial embedding e_t = W_e x_t + b_e (Linear 2 -> E) of every
/// displacement x_t of a window, then an LSTM E -> H over the window (h_0 = c_0 = 0, the
/// equations of nn::Lstm), returning h_T. The embedding is folded into the gates:
///   W_x e_t + W_h h_{t-1} + b = P x_t + W_h h_{t-1} + b',  P = W_x W_e (4H x 2), b' = b + W_x b_e,
/// so the input side costs 4H x 2 per column and step instead of 4H x E (and E x 2), forward and
/// backward. Window X: (2T) x N, rows 2t, 2t+1 = step t's (dx, dy) (m); h_T: H x N.
/// Parameter slice layout: the Linear's (W_e, b_e), then the LSTM's (W = [W_x | W_h]:
/// 4H x (E+H) column-major, b: 4H), the layout of an nn::Linear followed by an nn::Lstm.
template <class S>
class DisplacementEncoder {
 public:
  DisplacementEncoder() = default;
  DisplacementEncoder(Index embed, Index hidden, ParamLayout& layout);
  void bind(S* params, S* grads);
  Index hidden_size() const { return hid_; }
  Index size() const { return embed_.size() + 4 * hid_ * (embed_.out() + hid_ + 1); }
  nn::Linear<S>& embedding() { return embed_; }
  MatMap<S> W() const { return {w_, 4 * hid_, embed_.out() + hid_}; }
  nn::VecMap<S> b() const { return {w_ + 4 * hid_ * (embed_.out() + hid_), 4 * hid_}; }

  /// X: (2T) x N -> h_T: H x N (valid until the next forward).
  const Mat<S>& forward(const MatRef<S>& X);
  /// BPTT from dh = dL/dh_T (H x N): accumulates the embedding's and the LSTM's gradients and
  /// writes dX = dL/dX ((2T) x N) when not null.
  void backward(const MatRef<S>& dh, Mat<S>* dX);
  /// backward()'s dX for steps first .. T-1 only (rows of earlier steps zero), without any
  /// parameter gradient: BPTT stops at step `first`. For a caller that differentiates the
  /// window's later steps only (the generator's step through D's score).
  void input_backward(const MatRef<S>& dh, Index first, Mat<S>& dX);

 private:
  /// BPTT of steps T-1 down to `first` from dh into dgates_ (dh_, dc_ end as dL/dh, dL/dc of step first-1).
  void backward_steps(const MatRef<S>& dh, Index first);

  nn::Linear<S> embed_;
  Index hid_ = 0, offset_ = 0, steps_ = 0, batch_ = 0;
  S* w_ = nullptr;
  S* g_ = nullptr;
  Mat<S> P_;      // 4H x 2: W_x W_e
  Vec<S> bias_;   // 4H: b + W_x b_e
  Mat<S> Wxh_;    // 4H x (2+H): [P | W_h]
  Mat<S> xh_;     // (2+H) x (T*N): column t*N + i = [x_t; h_{t-1}] of pedestrian i (time-major; h_0 unused)
  Mat<S> gates_;  // 4H x (T*N): activated gates [i f g o]
  Mat<S> c_, tc_; // H x (T*N): c_t, tanh(c_t)
  Mat<S> hT_;     // H x N
  Mat<S> dgates_, dh_, dc_, dx_, Q_;
  Mat<S> Wt_;     // H x 4H: W_hᵀ during backward
};

/// Social-GAN's pooling module for every pedestrian i of a scene over all pedestrians j of the
/// same scene (j = i included), as the authors' PoolHiddenNet:
///   e_ij = W_e (p_j - p_i) + b_e                       (embedding E of the relative position, m)
///   y_ij = relu(W_2 relu(W_1 [e_ij; h_j] + b_1) + b_2), out_i = max_j y_ij   (elementwise max)
/// W_e: E x 2, W_1: M x (E+Hd) = [W_1e | W_1h], W_2: Bn x M. Computed without forming the N²
/// inputs: the pre-activation W_1 [e_ij; h_j] + b_1 = a_j - u_i + c with u = W_1e W_e p,
/// a = u + W_1h h, c = W_1e b_e + b_1 (each M x N or M), so the first layer costs O(N), the
/// second O(N² M Bn), computed on blocks of z that stay in cache and summed in the order of
/// Eigen's product W_2 z (the same bytes as forming z). Backward follows only the maximising
/// pair of each output.
/// Parameter slice layout: W_e, b_e, W_1, b_1, W_2, b_2 (each Linear's layout).
template <class S>
class SocialPooling {
 public:
  SocialPooling() = default;
  SocialPooling(Index embed, Index hidden, Index mlp, Index out, ParamLayout& layout);
  void bind(S* params, S* grads);
  Index size() const { return embed_.size() + layer1_.size() + layer2_.size(); }
  Index out() const { return layer2_.out(); }
  nn::Linear<S>& embedding() { return embed_; }
  nn::Linear<S>& layer1() { return layer1_; }
  nn::Linear<S>& layer2() { return layer2_; }

  /// h: Hd x N hidden states, pos: 2 x N positions (m); returns out x N.
  const Mat<S>& forward(const MatRef<S>& h, const MatRef<S>& pos, const SceneRanges& scenes);
  /// From dout = dL/dout (out x N): accumulates the parameter gradients and adds dL/dh into
  /// *dh (Hd x N) when not null. Positions are data: no gradient.
  void backward(const MatRef<S>& dout, Mat<S>* dh);

 private:
  nn::Linear<S> embed_, layer1_, layer2_;
  Mat<S> h_, pos_;       // the forward's inputs
  SceneRanges scenes_;
  Mat<S> u_, a_;         // M x N
  Vec<S> c_;             // M
  Mat<S> shift_;         // scratch: M x n, c - u_i of one scene's pedestrians
  Mat<S> z_, v_;         // scratch: z of kc x 8 pairs (M x n² when Eigen's product is used), v = W_2 z: Bn x n²
  Mat<S> out_;           // Bn x N: max_j relu(...)
  Eigen::Matrix<Index, Eigen::Dynamic, Eigen::Dynamic> arg_;  // Bn x N: the maximising j (a column index)
  Mat<S> bz_, bdz_;      // backward scratch: M x Q, z and dL/dz of the Q maximising pairs
  Mat<S> bda_, bdu_;     // backward scratch: M x N, dL/da, dL/du
};

/// The variety loss (Gupta et al. Eq. 6, k = samples.size()), normalised as the authors' code:
///   L = Σ_scenes min_k Σ_{i in scene} ‖Δŷ_i^k - Δy_i‖² / (n_scene · T)
/// with samples[k] and truth: (2T) x N relative displacements (column i = pedestrian i, rows
/// 2t, 2t+1 = step t's dx, dy in m), n_scene its pedestrians. Writes best[s] = the minimising
/// sample of scene s and dbest: (2T) x N, column i = dL/dΔŷ_i^{best(scene of i)} (the other
/// samples' gradients are zero). Returns L.
template <class S>
S variety_loss(const std::vector<Mat<S>>& samples, const MatRef<S>& truth, const SceneRanges& scenes,
               std::vector<int>& best, Mat<S>& dbest);

}  // namespace cg::sgan
