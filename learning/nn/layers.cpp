// Layers of learning/nn/layers.h. Derivations are written next to the code in the
// notation of the header: u = pre-activation, z = activation, δ = dy/du, e = dy/dz.
#include "learning/nn/layers.h"

#include <cassert>
#include <cmath>
#include <cstdint>
#include <cstring>

#include <Eigen/QR>  // orthogonal_init

namespace cg::nn {

double Rng::normal() {
  if (has_spare_) {
    has_spare_ = false;
    return spare_;
  }
  // Box-Muller on (0, 1]: u1 never 0, so log(u1) is finite.
  const double u1 = 1.0 - uniform();
  const double u2 = uniform();
  const double r = std::sqrt(-2.0 * std::log(u1));
  const double theta = 2.0 * 3.14159265358979323846 * u2;
  spare_ = r * std::sin(theta);
  has_spare_ = true;
  return r * std::cos(theta);
}

namespace {

// Z ← φ(Z + b 1ᵀ): the bias and the activation in one pass over Z (out x B), column by
// column (a colwise-replicated bias would make Eigen fall back to scalar tanh).
template <class S>
void bias_activate_in_place(Activation act, const VecMap<S>& b, Mat<S>& Z) {
  for (Index j = 0; j < Z.cols(); ++j) {
    auto z = Z.col(j).array();
    if (act == Activation::Tanh) {
      z = (z + b.array()).tanh();
    } else {
      z = (z + b.array()).max(S(0));
    }
  }
}

// dZ ⊙= φ'(u), from the activation output z; in place, no temporaries.
template <class S>
void slope_in_place(Activation act, const Mat<S>& z, Mat<S>& dZ) {
  if (act == Activation::Tanh) {
    dZ.array() *= S(1) - z.array().square();
  } else {
    dZ.array() = (z.array() > S(0)).select(dZ.array(), S(0));
  }
}

}  // namespace

// ---------------------------------------------------------------- activations

template <class S>
void Tanh<S>::forward(const MatRef<S>& X, Mat<S>& Y) {
  Y = X.array().tanh();
}
template <class S>
void Tanh<S>::backward(const MatRef<S>& Y, const MatRef<S>& dY, Mat<S>& dX) {
  dX = dY.array() * (S(1) - Y.array().square());  // d tanh(x)/dx = 1 - tanh²(x)
}
template <class S>
void ReLU<S>::forward(const MatRef<S>& X, Mat<S>& Y) {
  Y = X.array().max(S(0));
}
template <class S>
void ReLU<S>::backward(const MatRef<S>& Y, const MatRef<S>& dY, Mat<S>& dX) {
  dX = (Y.array() > S(0)).select(dY.array(), S(0));
}

template <class S>
void orthogonal_init(MatMap<S> W, double gain, Rng& rng) {
  const Index r = W.rows(), c = W.cols();
  const Index big = std::max(r, c), small = std::min(r, c);
  Eigen::MatrixXd A(big, small);
  for (Index j = 0; j < small; ++j)
    for (Index i = 0; i < big; ++i) A(i, j) = rng.normal();
  Eigen::HouseholderQR<Eigen::MatrixXd> qr(A);
  Eigen::MatrixXd Q = qr.householderQ() * Eigen::MatrixXd::Identity(big, small);
  const Eigen::MatrixXd R = qr.matrixQR().topRows(small).template triangularView<Eigen::Upper>();
  for (Index j = 0; j < small; ++j)
    if (R(j, j) < 0) Q.col(j) = -Q.col(j);  // unique Q: positive diagonal of R
  if (r >= c) {
    W = (gain * Q).cast<S>();
  } else {
    W = (gain * Q.transpose()).cast<S>();
  }
}

// ---------------------------------------------------------------- Linear

template <class S>
Linear<S>::Linear(Index in, Index out, ParamLayout& layout)
    : in_(in), out_(out), offset_(layout.take(out * (in + 1))) {}

template <class S>
void Linear<S>::bind(S* params, S* grads) {
  w_ = params + offset_;
  g_ = grads + offset_;
}

template <class S>
void Linear<S>::init(double gain, Rng& rng) {
  orthogonal_init<S>(W(), gain, rng);
  b().setZero();
}

template <class S>
void Linear<S>::forward(const MatRef<S>& X, Mat<S>& Y) const {
  assert(X.rows() == in_);
  Y.resize(out_, X.cols());
  product(X, Y);
  Y.colwise() += b();
}

template <class S>
void Linear<S>::product(const MatRef<S>& X, Mat<S>& Y) const {
  assert(X.rows() == in_ && Y.rows() == out_ && Y.cols() == X.cols());
  if (X.cols() == 1) {
    Y.col(0).noalias() = W() * X.col(0);  // batch 1: matrix-vector, no GEMM dispatch
  } else {
    Y.noalias() = W() * X;
  }
}

template <class S>
void Linear<S>::backward(const MatRef<S>& X, const MatRef<S>& dY, Mat<S>* dX) const {
  // L depends on W through Y = W X + b: dL/dW = dY Xᵀ, dL/db = Σ_b dY(:, b), dL/dX = Wᵀ dY.
  dW().noalias() += dY * X.transpose();
  db() += dY.rowwise().sum();
  if (dX) {
    dX->resize(in_, dY.cols());
    dX->noalias() = W().transpose() * dY;
  }
}

template <class S>
void Linear<S>::jvp(const S* v, const MatRef<S>& X, const Mat<S>* dX, Mat<S>& dY) const {
  CMatMap<S> VW(v + offset_, out_, in_);
  CVecMap<S> vb(v + offset_ + out_ * in_, out_);
  dY.resize(out_, X.cols());
  dY.noalias() = VW * X;
  dY.colwise() += vb;
  if (dX) dY.noalias() += W() * *dX;
}

// ---------------------------------------------------------------- Mlp

template <class S>
Mlp<S>::Mlp(const std::vector<Index>& sizes, Activation act, ParamLayout& layout) : act_(act) {
  assert(sizes.size() >= 2);
  for (std::size_t k = 0; k + 1 < sizes.size(); ++k) layers_.emplace_back(sizes[k], sizes[k + 1], layout);
  const std::size_t n = layers_.size() + 1;
  z_.resize(n);
  d_.resize(n);
  e_.resize(n);
  delta_.resize(n);
  ubar_.resize(n);
}

template <class S>
void Mlp<S>::bind(S* params, S* grads) {
  for (auto& l : layers_) l.bind(params, grads);
}

template <class S>
void Mlp<S>::init(Rng& rng, double hidden_gain, double output_gain) {
  for (std::size_t k = 0; k < layers_.size(); ++k)
    layers_[k].init(k + 1 == layers_.size() ? output_gain : hidden_gain, rng);
}

template <class S>
const Mat<S>& Mlp<S>::forward(const MatRef<S>& X) {
  const std::size_t L = layers_.size();
  z_[0] = X;
  for (std::size_t k = 0; k < L; ++k) {
    if (k + 1 < L) {
      z_[k + 1].resize(layers_[k].out(), X.cols());
      layers_[k].product(z_[k], z_[k + 1]);
      bias_activate_in_place(act_, layers_[k].b(), z_[k + 1]);
    } else {
      layers_[k].forward(z_[k], z_[k + 1]);
    }
  }
  return z_[L];
}

template <class S>
void Mlp<S>::backward(const MatRef<S>& dY, Mat<S>* dX) {
  const std::size_t L = layers_.size();
  // Layer k maps z_k -> u_{k+1}; dL/du_{k+1} arrives in `g`, and for hidden layers
  // dL/du_k = (W_kᵀ dL/du_{k+1}) ⊙ φ'(u_k).
  layers_[L - 1].backward(z_[L - 1], dY, L > 1 ? &d_[L - 1] : dX);
  for (std::size_t k = L - 1; k-- > 0;) {
    slope_in_place(act_, z_[k + 1], d_[k + 1]);
    layers_[k].backward(z_[k], d_[k + 1], k > 0 ? &d_[k] : dX);
  }
}

template <class S>
const Mat<S>& Mlp<S>::input_gradient() {
  const std::size_t L = layers_.size();
  assert(out() == 1);
  const Index B = z_[0].cols();
  // δ_L = dy/du_L = 1; e_k = W_kᵀ δ_{k+1}; δ_k = e_k ⊙ φ'(u_k) for hidden k.
  delta_[L].setOnes(1, B);
  for (std::size_t k = L; k-- > 0;) {
    e_[k].resize(layers_[k].in(), B);
    e_[k].noalias() = layers_[k].W().transpose() * delta_[k + 1];
    if (k > 0) {
      delta_[k] = e_[k];
      slope_in_place(act_, z_[k], delta_[k]);
    }
  }
  return e_[0];
}

template <class S>
void Mlp<S>::input_gradient_backward(const MatRef<S>& dG, Mat<S>* dX) {
  const std::size_t L = layers_.size();
  const Index B = dG.cols();
  // Reverse the chain of input_gradient(), from e_0 = G upwards. For layer k:
  //   e_k = W_kᵀ δ_{k+1}          =>  dW_k += δ_{k+1} ē_kᵀ,   δ̄_{k+1} = W_k ē_k
  //   δ_{k+1} = e_{k+1} ⊙ φ'(u_{k+1}) =>  ē_{k+1} = δ̄ ⊙ φ'(u),  ū_{k+1} = δ̄ ⊙ e_{k+1} ⊙ φ''(u)
  // (δ_L = 1 is constant, so the chain stops at the last layer.)
  ebar_ = dG;
  for (std::size_t k = 0; k < L; ++k) {
    layers_[k].dW().noalias() += delta_[k + 1] * ebar_.transpose();
    if (k + 1 == L) break;
    dbar_.resize(layers_[k].out(), B);
    dbar_.noalias() = layers_[k].W() * ebar_;
    // φ' and φ'' from the output z: tanh 1 - z² and -2 z (1 - z²); ReLU [z > 0] and 0.
    const auto zk = z_[k + 1].array();
    if (act_ == Activation::Tanh) {
      ubar_[k + 1] = S(-2) * dbar_.array() * e_[k + 1].array() * zk * (S(1) - zk.square());
      ebar_ = dbar_.array() * (S(1) - zk.square());
    } else {
      ubar_[k + 1].setZero(dbar_.rows(), B);
      ebar_ = (zk > S(0)).select(dbar_.array(), S(0));
    }
  }
  // The ū_k reach θ and x through the ordinary forward graph u_{k+1} = W_k z_k + b_k,
  // z_k = φ(u_k): back-propagate them from the top hidden layer down.
  if (L == 1) {  // a single linear layer: G = Wᵀ does not depend on x
    if (dX) dX->setZero(in(), B);
    return;
  }
  t_ = ubar_[L - 1];
  for (std::size_t k = L - 1; k-- > 0;) {
    layers_[k].backward(z_[k], t_, k > 0 ? &d_[k] : dX);
    if (k > 0) {
      slope_in_place(act_, z_[k], d_[k]);
      t_ = d_[k] + ubar_[k];
    }
  }
}

template <class S>
void Mlp<S>::jvp(const S* v, const Mat<S>* dX, Mat<S>& dY) {
  const std::size_t L = layers_.size();
  // Tangents t_k of z_k: t_{k+1} = φ'(u_{k+1}) ⊙ (V_k z_k + v_b + W_k t_k).
  const Mat<S>* tin = dX;
  for (std::size_t k = 0; k < L; ++k) {
    Mat<S>& tout = k + 1 == L ? dY : d_[k + 1];
    layers_[k].jvp(v, z_[k], tin, tout);
    if (k + 1 < L) slope_in_place(act_, z_[k + 1], tout);
    tin = &tout;
  }
}

// ---------------------------------------------------------------- Lstm

template <class S>
Lstm<S>::Lstm(Index input, Index hidden, ParamLayout& layout)
    : in_(input), hid_(hidden), offset_(layout.take(4 * hidden * (input + hidden + 1))) {}

template <class S>
void Lstm<S>::bind(S* params, S* grads) {
  w_ = params + offset_;
  g_ = grads + offset_;
  packed_valid_ = false;
}

template <class S>
void Lstm<S>::init(Rng& rng) {
  packed_valid_ = false;
  const Index H = hid_, I = in_;
  MatMap<S> W(w_, 4 * H, I + H);
  VecMap<S> b(w_ + 4 * H * (I + H), 4 * H);
  const double limit = std::sqrt(6.0 / static_cast<double>(I + H));  // Xavier-uniform per gate
  for (Index j = 0; j < I; ++j)
    for (Index i = 0; i < 4 * H; ++i) W(i, j) = static_cast<S>(limit * (2.0 * rng.uniform() - 1.0));
  for (Index gate = 0; gate < 4; ++gate) {
    Mat<S> block(H, H);
    orthogonal_init<S>(MatMap<S>(block.data(), H, H), 1.0, rng);
    W.block(gate * H, I, H, H) = block;
  }
  b.setZero();
  b.segment(H, H).setOnes();  // forget gate starts open (Jozefowicz et al. 2015)
}

// Step t of Eq. (LSTM) for one column: u (4H, pre-activations without the bias) becomes the
// activated gates in place; c_t = f ⊙ c_{t-1} + i ⊙ g (cprev null: c_{t-1} = 0),
// tc = tanh(c_t), h_t = o ⊙ tc.
template <class S>
void lstm_cell_forward(Index H, const S* bias, S* u, const S* cprev, S* c, S* tc, S* h) {
  using A = Eigen::Array<S, Eigen::Dynamic, 1>;
  Eigen::Map<A> ifgo(u, 4 * H);
  Eigen::Map<const A> b(bias, 4 * H);
  ifgo.head(2 * H) = (ifgo.head(2 * H) + b.head(2 * H)).logistic();                // i, f
  ifgo.segment(2 * H, H) = (ifgo.segment(2 * H, H) + b.segment(2 * H, H)).tanh();  // g
  ifgo.tail(H) = (ifgo.tail(H) + b.tail(H)).logistic();                            // o
  Eigen::Map<A> cm(c, H), tcm(tc, H), hm(h, H);
  if (cprev) {
    cm = ifgo.segment(H, H) * Eigen::Map<const A>(cprev, H) + ifgo.head(H) * ifgo.segment(2 * H, H);
  } else {
    cm = ifgo.head(H) * ifgo.segment(2 * H, H);
  }
  tcm = cm.tanh();
  hm = ifgo.tail(H) * tcm;
}

namespace {

// The element-wise loops of the LSTM below work on one sample (column) at a time, so a
// column's gates, cell and hidden state (4H + 3H values) stay in L1 between the arithmetic and
// the transcendentals, and each line is one vectorised Eigen expression over H contiguous values.
// Column layouts: gates [i f g o] (H rows each), c, tanh(c), h.

// Backward of lstm_cell_forward for one column. In: dh = dL/dh_t, dc = dL/dc_t from step t+1 (H
// each). Out: dG = dL/du_t (4H) and dc ← dL/dc_{t-1} in place.
//   h = o tc:                do = dh tc o(1-o),  dc += dh o (1 - tc²)
//   c = f c_{t-1} + i g:     di = dc g i(1-i),   df = dc c_{t-1} f(1-f),  dg = dc i (1-g²)
//   then dL/dc_{t-1} = dc f.
template <class S>
void cell_backward(Index H, const S* gates, const S* cprev, const S* tc, const S* dh, S* dc, S* dG) {
  using A = Eigen::Array<S, Eigen::Dynamic, 1>;
  Eigen::Map<const A> i(gates, H), f(gates + H, H), g(gates + 2 * H, H), o(gates + 3 * H, H);
  Eigen::Map<const A> tcm(tc, H), dhm(dh, H);
  Eigen::Map<A> dcm(dc, H), di(dG, H), df(dG + H, H), dg(dG + 2 * H, H), dO(dG + 3 * H, H);
  dO = dhm * tcm * o * (S(1) - o);
  dcm += dhm * o * (S(1) - tcm.square());
  di = dcm * g * i * (S(1) - i);
  if (cprev) {
    df = dcm * Eigen::Map<const A>(cprev, H) * f * (S(1) - f);
  } else {
    df.setZero();
  }
  dg = dcm * i * (S(1) - g.square());
  dcm *= f;
}

// Batch 1: one step of Lstm::forward for the units [u0, u0 + NP*PS) of one sample, in
// packets of PS values (Eigen's packet for S), the four gates' rows of those units together.
// It computes every value the general path (the lazy input projection, Eigen's column-major
// matrix-vector product, lstm_cell_forward) computes, with the same operations in the same
// order per value, so the bits are the same:
//   row r:  p_r = fma chain over k = 0..I-1 of W(r, k) x_k, from 0         (input projection)
//           a_r = fma chain over j = 0..H-1 of W(r, I+j) h_j, from 0       (recurrence, t > 0)
//           u_r = fma(a_r, 1, p_r)                      (Eigen's res = alpha * acc + res, alpha 1)
//   then the activations, c, tanh(c) and h with Eigen's packet functions.
// What differs is the schedule: a block's 8 gate rows are summed in 8 independent FMA chains
// and its units activated while the sums are still in registers, so no pass of its own goes
// over W_x, the gates or c (docs/nn.md, session 10: ~8% less CPU per window at H = 64).
// W_h is read from Whp, its copy packed by pack_recurrent_weights: `reverse` visits the
// block's rows in the opposite order within each column (the chains are independent, so the
// order across rows changes no value; each row's chain stays in column order).
// W: 4H x (I+H) column-major; x: I; hprev, cprev: H (null at t = 0: h_0 = c_0 = 0); bias: 4H;
// out: gates (4H, activated [i f g o]), c, tc = tanh(c), h (H each).
template <class S, int NP>
void lstm_step_b1(Index H, Index I, const S* W, const S* Whp, const S* bias, const S* x, const S* hprev,
                  const S* cprev, Index u0, bool reverse, S* gates, S* c, S* tc, S* h) {
  namespace ei = Eigen::internal;
  using P = typename ei::packet_traits<S>::type;
  constexpr Index PS = ei::packet_traits<S>::size;
  const Index ld = 4 * H;
  P u[4][NP];  // pre-activations of gates i, f, g, o for the block's NP packets of units
  for (int q = 0; q < 4; ++q)
    for (int n = 0; n < NP; ++n) u[q][n] = ei::pset1<P>(S(0));
  for (Index k = 0; k < I; ++k) {
    const P xk = ei::pset1<P>(x[k]);
    for (int q = 0; q < 4; ++q)
      for (int n = 0; n < NP; ++n) u[q][n] = ei::pmadd(ei::ploadu<P>(W + k * ld + q * H + u0 + n * PS), xk, u[q][n]);
  }
  if (hprev) {
    P a[4][NP];
    for (int q = 0; q < 4; ++q)
      for (int n = 0; n < NP; ++n) a[q][n] = ei::pset1<P>(S(0));
    const S* rows = Whp + (u0 / PS) * 4 * H * PS;  // row packet (q, n) at rows + ((n * 4 + q) * H + j) * PS
    if (!reverse) {
      for (Index j = 0; j < H; ++j) {
        const P hj = ei::pset1<P>(hprev[j]);
        for (int n = 0; n < NP; ++n)
          for (int q = 0; q < 4; ++q) a[q][n] = ei::pmadd(ei::pload<P>(rows + ((n * 4 + q) * H + j) * PS), hj, a[q][n]);
      }
    } else {
      for (Index j = 0; j < H; ++j) {
        const P hj = ei::pset1<P>(hprev[j]);
        for (int n = NP - 1; n >= 0; --n)
          for (int q = 3; q >= 0; --q) a[q][n] = ei::pmadd(ei::pload<P>(rows + ((n * 4 + q) * H + j) * PS), hj, a[q][n]);
      }
    }
    const P one = ei::pset1<P>(S(1));
    for (int q = 0; q < 4; ++q)
      for (int n = 0; n < NP; ++n) u[q][n] = ei::pmadd(a[q][n], one, u[q][n]);
  }
  const ei::scalar_logistic_op<S> logistic;
  const ei::scalar_tanh_op<S> tanh;
  for (int n = 0; n < NP; ++n) {
    const Index r = u0 + n * PS;
    const P i = logistic.packetOp(ei::padd(u[0][n], ei::ploadu<P>(bias + r)));
    const P f = logistic.packetOp(ei::padd(u[1][n], ei::ploadu<P>(bias + H + r)));
    const P g = tanh.packetOp(ei::padd(u[2][n], ei::ploadu<P>(bias + 2 * H + r)));
    const P o = logistic.packetOp(ei::padd(u[3][n], ei::ploadu<P>(bias + 3 * H + r)));
    ei::pstoreu(gates + r, i);
    ei::pstoreu(gates + H + r, f);
    ei::pstoreu(gates + 2 * H + r, g);
    ei::pstoreu(gates + 3 * H + r, o);
    const P ig = ei::pmul(i, g);
    const P cn = cprev ? ei::padd(ei::pmul(f, ei::ploadu<P>(cprev + r)), ig) : ig;
    const P tcn = tanh.packetOp(cn);
    ei::pstoreu(c + r, cn);
    ei::pstoreu(tc + r, tcn);
    ei::pstoreu(h + r, ei::pmul(o, tcn));
  }
}

// W_h (4H x H, column stride 4H, inside W: 4H x (I+H)) copied so that each row packet (PS
// rows of one gate q for the units of packet p) is contiguous over the columns j:
//   Whp[((p * 4 + q) * H + j) * PS + lane] = W(q * H + p * PS + lane, I + j).
// Why: in W itself the column stride is 4H values (1 KiB at H = 64), so each L1 set receives
// the same row's lines from H / 4 columns, always in column order; a 64 KiB W_h then misses L1
// on every line of every step (48 KiB, 12 ways, LRU: a cyclic sweep of 16 lines per set never
// hits). Packed, the lines of one column of all row packets share a set, and the order across
// row packets is free: visiting them backwards on alternate steps keeps ~3/4 of W_h in L1
// from one step to the next (docs/nn.md, session 11).
template <class S>
void pack_recurrent_weights(Index H, Index I, const S* W, S* Whp) {
  constexpr Index PS = Eigen::internal::packet_traits<S>::size;
  const S* Wh = W + I * 4 * H;
  for (Index p = 0; p < H / PS; ++p)
    for (Index q = 0; q < 4; ++q)
      for (Index j = 0; j < H; ++j)
        std::memcpy(Whp + ((p * 4 + q) * H + j) * PS, Wh + j * 4 * H + q * H + p * PS, sizeof(S) * PS);
}

template <class S>
bool packed_recurrent_weights_match(Index H, Index I, const S* W, const S* Whp) {
  constexpr Index PS = Eigen::internal::packet_traits<S>::size;
  const S* Wh = W + I * 4 * H;
  for (Index p = 0; p < H / PS; ++p)
    for (Index q = 0; q < 4; ++q)
      for (Index j = 0; j < H; ++j)
        if (std::memcmp(Whp + ((p * 4 + q) * H + j) * PS, Wh + j * 4 * H + q * H + p * PS, sizeof(S) * PS) != 0)
          return false;
  return true;
}

// lstm_step_b1 gives the general path's bits only where Eigen evaluates the general path's
// logistic and tanh with its packet functions for every value: they must have packet
// versions for S (float: yes; double: no tanh), H must be a whole number of packets and the
// gate and tanh(c) columns must start packet-aligned (otherwise Eigen takes scalar code for
// the ends, whose rounding differs); and H < 128, below which Eigen 3.4's matrix-vector
// product sums all H columns in one chain (from 128 columns on it adds partial sums of blocks).
template <class S>
constexpr bool kLstmStepB1 = Eigen::internal::packet_traits<S>::Vectorizable &&
                             Eigen::internal::functor_traits<Eigen::internal::scalar_logistic_op<S>>::PacketAccess &&
                             Eigen::internal::functor_traits<Eigen::internal::scalar_tanh_op<S>>::PacketAccess;

template <class S>
bool lstm_step_b1_exact(Index H, const S* gates, const S* tc) {
  constexpr Index PS = Eigen::internal::packet_traits<S>::size;
  constexpr std::uintptr_t align = PS * sizeof(S);
  return H % PS == 0 && H < 128 && reinterpret_cast<std::uintptr_t>(gates) % align == 0 &&
         reinterpret_cast<std::uintptr_t>(tc) % align == 0;
}

// Lstm::forward's recurrence at batch 1 by lstm_step_b1 (where lstm_step_b1_exact holds):
// xh (I+H) x T holds the window and receives h_1 .. h_{T-1}; gates, c, tc as in Lstm; hT: H.
// Whp: W_h packed (pack_recurrent_weights); `reverse` (the direction of the next step that
// reads W_h) flips at each such step, across windows too.
template <class S>
void lstm_forward_b1(Index I, Index H, const S* w, const S* Whp, bool& reverse, Mat<S>& xh, Mat<S>& gates, Mat<S>& c,
                     Mat<S>& tc, Mat<S>& hT) {
  constexpr Index PS = Eigen::internal::packet_traits<S>::size;
  const S* bias = w + 4 * H * (I + H);
  const Index T = xh.cols();
  // Blocks of two packets of units (8 independent FMA chains); with H an odd number of
  // packets the last block has one. Backward steps take the blocks last to first.
  const Index blocks = (H / PS + 1) / 2;
  for (Index t = 0; t < T; ++t) {
    const S* hprev = t > 0 ? &xh(I, t) : nullptr;
    const S* cprev = t > 0 ? &c(0, t - 1) : nullptr;
    S* h = t + 1 < T ? &xh(I, t + 1) : hT.data();
    const bool back = hprev && reverse;
    for (Index k = 0; k < blocks; ++k) {
      const Index b = back ? blocks - 1 - k : k;
      const Index u0 = b * 2 * PS;
      if (u0 + 2 * PS <= H) {
        lstm_step_b1<S, 2>(H, I, w, Whp, bias, &xh(0, t), hprev, cprev, u0, back, &gates(0, t), &c(0, t), &tc(0, t), h);
      } else {
        lstm_step_b1<S, 1>(H, I, w, Whp, bias, &xh(0, t), hprev, cprev, u0, back, &gates(0, t), &c(0, t), &tc(0, t), h);
      }
    }
    if (hprev) reverse = !reverse;
  }
}

}  // namespace

template <class S>
const Mat<S>& Lstm<S>::forward(const MatRef<S>& X) {
  const Index H = hid_, I = in_, B = X.cols(), T = X.rows() / I;
  assert(T * I == X.rows() && T >= 1);
  steps_ = T;
  batch_ = B;
  CMatMap<S> W(w_, 4 * H, I + H);
  const S* bias = w_ + 4 * H * (I + H);
  // xh_ column t*B + b = [x_{t+1}; h_t] of sample b (h_0 = 0): the window time-major under the
  // hidden states, so the weight gradient of all steps is one product (see backward()).
  xh_.resize(I + H, T * B);
  for (Index t = 0; t < T; ++t) xh_.block(0, t * B, I, B) = X.middleRows(t * I, I);
  xh_.block(I, 0, H, B).setZero();
  gates_.resize(4 * H, T * B);
  c_.resize(H, T * B);
  tc_.resize(H, T * B);
  hT_.resize(H, B);
  // Batch 1 (inference): the fused step, same bits (lstm_step_b1).
  if constexpr (kLstmStepB1<S>) {
    if (B == 1 && lstm_step_b1_exact<S>(H, gates_.data(), tc_.data())) {
      if (!packed_valid_) {
        packed_wh_.resize(4 * H * H);
        pack_recurrent_weights<S>(H, I, w_, packed_wh_.data());
        packed_valid_ = true;
      }
      // weights_changed() not called after a write to the weights: the copy is stale.
      assert(packed_recurrent_weights_match<S>(H, I, w_, packed_wh_.data()));
      lstm_forward_b1<S>(I, H, w_, packed_wh_.data(), reverse_, xh_, gates_, c_, tc_, hT_);
      return hT_;
    }
  }
  // Input projections of all T steps in ONE product before the recurrence: W_x (4H x I) times
  // the time-major window (I x T*B). With I = 5 the coefficient-based (lazy) product, a packet
  // of W_x times a broadcast x per FMA, beats the packed GEMM, whose panels are 5 deep.
  gates_.noalias() = W.leftCols(I).lazyProduct(xh_.topRows(I));
  for (Index t = 0; t < T; ++t) {
    // Recurrent part (h_0 = 0 skips it at t = 0): G_t += W_h h_{t-1}, 4H x H times H x B.
    if (t > 0) {
      if (B == 1) {
        gates_.col(t).noalias() += W.rightCols(H) * xh_.col(t).tail(H);  // matrix-vector
      } else {
        gates_.middleCols(t * B, B).noalias() += W.rightCols(H) * xh_.block(I, t * B, H, B);
      }
    }
    for (Index j = 0; j < B; ++j) {
      const Index col = t * B + j;
      S* h = t + 1 < T ? &xh_(I, col + B) : &hT_(0, j);
      lstm_cell_forward<S>(H, bias, &gates_(0, col), t > 0 ? &c_(0, col - B) : nullptr, &c_(0, col), &tc_(0, col), h);
    }
  }
  return hT_;
}

template <class S>
void Lstm<S>::backward(const MatRef<S>& dh, Mat<S>* dX) {
  const Index H = hid_, I = in_, B = batch_, T = steps_;
  assert(dh.rows() == H && dh.cols() == B);
  CMatMap<S> W(w_, 4 * H, I + H);
  MatMap<S> gW(g_, 4 * H, I + H);
  VecMap<S> gb(g_ + 4 * H * (I + H), 4 * H);
  dgates_.resize(4 * H, T * B);
  dh_ = dh;
  dc_.setZero(H, B);
  for (Index t = T; t-- > 0;) {
    for (Index j = 0; j < B; ++j) {
      const Index col = t * B + j;
      cell_backward<S>(H, &gates_(0, col), t > 0 ? &c_(0, col - B) : nullptr, &tc_(0, col), &dh_(0, j), &dc_(0, j),
                       &dgates_(0, col));
    }
    // dL/dh_{t-1} = W_hᵀ dG_t (H x 4H times 4H x B).
    if (t > 0) {
      if (B == 1) {
        dh_.col(0).noalias() = W.rightCols(H).transpose() * dgates_.col(t);
      } else {
        dh_.noalias() = W.rightCols(H).transpose() * dgates_.middleCols(t * B, B);
      }
    }
  }
  // Parameter gradients of all steps in one product: [dW_x | dW_h] += Σ_t dG_t [x_t; h_{t-1}]ᵀ,
  // 4H x T*B times T*B x (I+H) (the h_0 = 0 rows add nothing).
  gW.noalias() += dgates_ * xh_.transpose();
  gb += dgates_.rowwise().sum();
  if (dX) {
    dxt_.resize(I, T * B);
    dxt_.noalias() = W.leftCols(I).transpose() * dgates_;
    dX->resize(T * I, B);
    for (Index t = 0; t < T; ++t) dX->middleRows(t * I, I) = dxt_.middleCols(t * B, B);
  }
}

template <class S>
void Lstm<S>::jvp(const S* v, const Mat<S>* dX, Mat<S>& dh) {
  const Index H = hid_, I = in_, B = batch_, T = steps_;
  CMatMap<S> W(w_, 4 * H, I + H);
  CMatMap<S> V(v + offset_, 4 * H, I + H);
  CVecMap<S> vb(v + offset_ + 4 * H * (I + H), 4 * H);
  dh.setZero(H, B);
  dc_.setZero(H, B);
  for (Index t = 0; t < T; ++t) {
    // dP = V_x x_t + W_x dx_t + v_b + V_h h_{t-1} + W_h dh_{t-1}
    tmp_.resize(4 * H, B);
    tmp_.noalias() = V.leftCols(I) * xh_.block(0, t * B, I, B);
    tmp_.colwise() += vb;
    if (dX) tmp_.noalias() += W.leftCols(I) * dX->middleRows(t * I, I);
    if (t > 0) {
      tmp_.noalias() += V.rightCols(H) * xh_.block(I, t * B, H, B);
      tmp_.noalias() += W.rightCols(H) * dh;
    }
    const auto G = gates_.middleCols(t * B, B);
    const auto i = G.topRows(H).array(), f = G.middleRows(H, H).array();
    const auto g = G.middleRows(2 * H, H).array(), o = G.bottomRows(H).array();
    const auto tc = tc_.middleCols(t * B, B).array();
    const auto di = tmp_.topRows(H).array() * i * (S(1) - i);
    const auto df = tmp_.middleRows(H, H).array() * f * (S(1) - f);
    const auto dg = tmp_.middleRows(2 * H, H).array() * (S(1) - g.square());
    const auto dO = tmp_.bottomRows(H).array() * o * (S(1) - o);
    if (t > 0) {
      dc_.array() = df * c_.middleCols((t - 1) * B, B).array() + f * dc_.array() + di * g + i * dg;
    } else {
      dc_.array() = di * g + i * dg;  // c_0 = 0 and dc_0 = 0
    }
    dh.array() = dO * tc + o * (S(1) - tc.square()) * dc_.array();
  }
}

template struct Tanh<float>;
template struct Tanh<double>;
template struct ReLU<float>;
template struct ReLU<double>;
template void orthogonal_init<float>(MatMap<float>, double, Rng&);
template void orthogonal_init<double>(MatMap<double>, double, Rng&);
template class Linear<float>;
template class Linear<double>;
template class Mlp<float>;
template class Mlp<double>;
template void lstm_cell_forward<float>(Index, const float*, float*, const float*, float*, float*, float*);
template void lstm_cell_forward<double>(Index, const double*, double*, const double*, double*, double*, double*);
template class Lstm<float>;
template class Lstm<double>;

}  // namespace cg::nn
