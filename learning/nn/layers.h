#pragma once
// Layers with hand-written backward passes on column-major batches (`features x B`):
// Linear, Tanh, ReLU, an MLP of them, and a single-layer LSTM with backpropagation through
// time over a window. Each layer takes its slice of the model's flat parameter vector from a
// ParamLayout at construction and is bound to the model's value/gradient vectors with bind().
// Backward passes accumulate parameter gradients; they need the preceding forward's caches.
#include <vector>

#include "learning/nn/core.h"

namespace cg::nn {

enum class Activation { Tanh, ReLU };

/// Elementwise y = tanh(x); backward dX = dY ⊙ (1 - y²), from the cached output y.
template <class S>
struct Tanh {
  static void forward(const MatRef<S>& X, Mat<S>& Y);
  static void backward(const MatRef<S>& Y, const MatRef<S>& dY, Mat<S>& dX);
};
/// Elementwise y = max(x, 0); backward dX = dY ⊙ [y > 0] (the kink at 0 takes slope 0).
template <class S>
struct ReLU {
  static void forward(const MatRef<S>& X, Mat<S>& Y);
  static void backward(const MatRef<S>& Y, const MatRef<S>& dY, Mat<S>& dX);
};

/// Fills `W` (rows x cols) with a (semi-)orthogonal matrix times `gain` (Saxe et al. 2014,
/// as torch.nn.init.orthogonal_: QR of a Gaussian matrix, signs fixed by diag(R)).
template <class S>
void orthogonal_init(MatMap<S> W, double gain, Rng& rng);

/// Fully connected layer y = W x + b.  W: out x in, b: out; X: in x B, Y: out x B.
/// Parameter slice layout: W column-major (out*in values) then b (out values).
template <class S>
class Linear {
 public:
  Linear(Index in, Index out, ParamLayout& layout);
  void bind(S* params, S* grads);
  Index in() const { return in_; }
  Index out() const { return out_; }
  Index offset() const { return offset_; }
  Index size() const { return out_ * (in_ + 1); }

  MatMap<S> W() const { return {w_, out_, in_}; }
  VecMap<S> b() const { return {w_ + out_ * in_, out_}; }
  MatMap<S> dW() const { return {g_, out_, in_}; }
  VecMap<S> db() const { return {g_ + out_ * in_, out_}; }

  /// Orthogonal weights with `gain`, zero bias.
  void init(double gain, Rng& rng);
  /// Y = W X + b 1ᵀ.
  void forward(const MatRef<S>& X, Mat<S>& Y) const;
  /// Y = W X without the bias; Y must already be out x B (matrix-vector when B = 1).
  void product(const MatRef<S>& X, Mat<S>& Y) const;
  /// dW += dY Xᵀ, db += dY 1, and dX = Wᵀ dY when dX is not null.
  void backward(const MatRef<S>& X, const MatRef<S>& dY, Mat<S>* dX) const;
  /// Forward-mode derivative along a parameter direction `v` (a full flat vector laid out
  /// like the model's parameters) and an input tangent dX (null: zero):
  /// dY = V_W X + v_b 1ᵀ + W dX.
  void jvp(const S* v, const MatRef<S>& X, const Mat<S>* dX, Mat<S>& dY) const;

 private:
  Index in_, out_, offset_;
  S* w_ = nullptr;
  S* g_ = nullptr;
};

/// Multilayer perceptron: sizes {in, h1, ..., out}; `act` after every hidden layer, the
/// output layer is linear. Caches its activations for backward (one forward in flight).
template <class S>
class Mlp {
 public:
  Mlp() = default;
  Mlp(const std::vector<Index>& sizes, Activation act, ParamLayout& layout);
  void bind(S* params, S* grads);
  /// Orthogonal init: `hidden_gain` on hidden layers, `output_gain` on the last one.
  void init(Rng& rng, double hidden_gain, double output_gain);
  Index in() const { return layers_.front().in(); }
  Index out() const { return layers_.back().out(); }
  const std::vector<Linear<S>>& layers() const { return layers_; }

  /// X: in x B -> returns Y: out x B (valid until the next forward).
  const Mat<S>& forward(const MatRef<S>& X);
  const Mat<S>& output() const { return z_.back(); }
  /// From dY = dL/dY (out x B): accumulates parameter gradients; dX = dL/dX if not null.
  void backward(const MatRef<S>& dY, Mat<S>* dX);

  /// Gradient of the (scalar, out() == 1) output with respect to the input, per column:
  /// G: in x B, G(:, b) = ∇_x y_b. Uses the preceding forward.
  const Mat<S>& input_gradient();
  /// Reverse mode through input_gradient() ("double backward"): given dG = dL/dG
  /// (in x B), accumulates dL/dθ and writes dX = dL/dX (through the activations'
  /// second derivatives) when dX is not null. Needs forward() then input_gradient().
  void input_gradient_backward(const MatRef<S>& dG, Mat<S>* dX);

  /// Forward-mode (R-op) derivative of the output along parameter direction v (flat,
  /// model layout) with input tangent dX (null: zero): dY: out x B. Uses the preceding forward.
  void jvp(const S* v, const Mat<S>* dX, Mat<S>& dY);

 private:
  std::vector<Linear<S>> layers_;
  Activation act_ = Activation::Tanh;
  std::vector<Mat<S>> z_;      // z_[0] = input, z_[k] = output of layer k-1 (activated if hidden)
  std::vector<Mat<S>> d_;      // backward scratch, d_[k]: like z_[k]
  std::vector<Mat<S>> e_;      // input-gradient chain: e_[k] = dy/dz_k
  std::vector<Mat<S>> delta_;  // delta_[k] = dy/du_k (pre-activation)
  std::vector<Mat<S>> ubar_;   // double backward: injected dL/du_k
  Mat<S> ebar_, dbar_, t_;
};

/// Single-layer LSTM run over a window, returning the last hidden state.
/// W: 4H x (I+H) = [W_x | W_h], rows grouped by gate i, f, g, o (H rows each); b: 4H.
/// Step t (t = 1..T):  [i f g o] = [σ σ tanh σ](W_x x_t + W_h h_{t-1} + b),
///                     c_t = f ⊙ c_{t-1} + i ⊙ g,  h_t = o ⊙ tanh(c_t),  h_0 = c_0 = 0.
/// Input window X: (T*I) x B, rows (t-1)*I .. t*I-1 hold x_t (oldest first), so a window
/// flattened for an MLP and the LSTM's input are the same matrix. Output h_T: H x B.
/// Parameter slice layout: W column-major (4H*(I+H) values) then b (4H values).
/// One LSTM step (the Lstm equations below) for ONE column of H units: u (4H, the gate
/// pre-activations without the bias) becomes the activated gates [i f g o] in place;
/// c_t = f ⊙ c_{t-1} + i ⊙ g (cprev null: c_{t-1} = 0; cprev may be c), tc = tanh(c_t),
/// h_t = o ⊙ tc. bias: 4H. Shared with learning/sgan's step-wise LSTM.
template <class S>
void lstm_cell_forward(Index H, const S* bias, S* u, const S* cprev, S* c, S* tc, S* h);

template <class S>
class Lstm {
 public:
  Lstm() = default;
  Lstm(Index input, Index hidden, ParamLayout& layout);
  void bind(S* params, S* grads);
  /// W_x Xavier-uniform, each gate's block of W_h orthogonal, forget-gate bias 1, others 0.
  void init(Rng& rng);
  Index input_size() const { return in_; }
  Index hidden_size() const { return hid_; }
  Index offset() const { return offset_; }
  Index size() const { return 4 * hid_ * (in_ + hid_ + 1); }

  /// X: (T*I) x B -> h_T: H x B (valid until the next forward). T = X.rows() / I.
  /// At B = 1 it reads W_h from a packed copy made on the first such call after bind(),
  /// init() or weights_changed() (same bits as the general path).
  const Mat<S>& forward(const MatRef<S>& X);
  /// Call after writing this layer's weights other than by init(): the next batch-1 forward
  /// repacks W_h. The models call it from their non-const params().
  void weights_changed() { packed_valid_ = false; }
  /// BPTT over the whole window from dh = dL/dh_T (H x B); accumulates dW, db and writes
  /// dX = dL/dX ((T*I) x B) when not null.
  void backward(const MatRef<S>& dh, Mat<S>* dX);
  /// Forward-mode derivative of h_T along parameter direction v (flat, model layout) and
  /// input tangent dX ((T*I) x B, null: zero): dh: H x B. Uses the preceding forward.
  void jvp(const S* v, const Mat<S>* dX, Mat<S>& dh);

 private:
  Index in_ = 0, hid_ = 0, offset_ = 0, steps_ = 0, batch_ = 0;
  S* w_ = nullptr;
  S* g_ = nullptr;
  Mat<S> xh_;     // (I+H) x (T*B): column (t-1)*B + b holds [x_t; h_{t-1}] of sample b (h_0 = 0)
  Mat<S> gates_;  // 4H x (T*B): activated gates [i f g o] of every step
  Mat<S> c_;      // H x (T*B): c_1 .. c_T
  Mat<S> tc_;     // H x (T*B): tanh(c_t)
  Mat<S> hT_;     // H x B
  Vec<S> packed_wh_;           // W_h, 4H x H, packed per row packet for the batch-1 forward
  bool packed_valid_ = false;  // packed_wh_ holds the current W_h
  bool reverse_ = false;       // direction of the next batch-1 step over packed_wh_
  Mat<S> dgates_, dh_, dc_, dxt_, tmp_;
};

}  // namespace cg::nn
