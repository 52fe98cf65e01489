// Social-GAN's step-wise LSTM, pooling module and variety loss (layers.h), with their
// backward passes written beside the forward equations.
#include "learning/sgan/layers.h"

#include <algorithm>
#include <array>
#include <cassert>
#include <limits>

#include "learning/sgan/lstm_step.h"

namespace cg::sgan {

// ---------------------------------------------------------------- LstmSteps

namespace {

/// Makes m rows x (at least) cols, keeping its memory when it is already large enough: the
/// scratch of a layer whose batch size changes from call to call is allocated (and its pages
/// faulted in) once for the largest batch, not at every call; a quarter more than asked when it
/// grows, so that a size creeping up (pedestrians per batch, maximising pairs) reallocates
/// rarely. Callers use m.leftCols(cols).
template <class S>
void reserve_cols(Mat<S>& m, Index rows, Index cols) {
  if (m.rows() != rows) m.resize(rows, cols);
  else if (m.cols() < cols) m.resize(rows, cols + cols / 4);
}

// Backward of nn::lstm_cell_forward for one column (H units), the equations of LstmSteps'
// backward_step: in dh = dL/dh_t, dc = dL/dc_t through c_{t+1}; out dG = dL/d(pre-activation)
// (4H) and dc <- dL/dc_{t-1} in place. cprev null: c_{t-1} = 0.
template <class S>
void cell_backward_column(Index H, const S* gates, const S* cprev, const S* tc, const S* dh, S* dc, S* dG) {
  using A = Eigen::Array<S, Eigen::Dynamic, 1>;
  Eigen::Map<const A> i(gates, H), f(gates + H, H), g(gates + 2 * H, H), o(gates + 3 * H, H), tcm(tc, H), dhm(dh, H);
  Eigen::Map<A> dcm(dc, H), di(dG, H), df(dG + H, H), dg(dG + 2 * H, H), dO(dG + 3 * H, H);
  dO = dhm * tcm * o * (S(1) - o);
  dcm += dhm * o * (S(1) - tcm.square());
  di = dcm * g * i * (S(1) - i);
  if (cprev) df = dcm * Eigen::Map<const A>(cprev, H) * f * (S(1) - f);
  else df.setZero();
  dg = dcm * i * (S(1) - g.square());
  dcm *= f;
}

}  // namespace

template <class S>
LstmSteps<S>::LstmSteps(Index input, Index hidden, ParamLayout& layout)
    : in_(input), hid_(hidden), offset_(layout.take(4 * hidden * (input + hidden + 1))) {}

template <class S>
void LstmSteps<S>::bind(S* params, S* grads) {
  w_ = params + offset_;
  g_ = grads + offset_;
}

template <class S>
void LstmSteps<S>::start(const MatRef<S>& h0, Index steps) {
  const Index I = in_, H = hid_, B = h0.cols();
  assert(h0.rows() == H && steps >= 1);
  batch_ = B;
  steps_ = back_ = 0;
  reserve_cols(xh_, I + H, steps * B);  // xh_, gates_, c_, tc_, h_, dgates_: their first steps B columns are used
  reserve_cols(gates_, 4 * H, steps * B);
  reserve_cols(c_, H, steps * B);
  reserve_cols(tc_, H, steps * B);
  reserve_cols(h_, H, steps * B);
  capacity_ = steps;
  xh_.block(I, 0, H, B) = h0;
}

template <class S>
Eigen::Block<Mat<S>, Eigen::Dynamic, Eigen::Dynamic, true> LstmSteps<S>::step(const MatRef<S>& x) {
  const Index I = in_, H = hid_, B = batch_, t = steps_;
  assert(x.rows() == I && x.cols() == B && t < capacity_);
  xh_.block(0, t * B, I, B) = x;
  // One product of W = [W_x | W_h] with the stacked [x_t; h_{t-1}], the cell on the same columns.
  lstm_step<S>(H, B, w_, I + H, &xh_(0, t * B), I + H, nullptr, b().data(), &gates_(0, t * B),
               t > 0 ? &c_(0, (t - 1) * B) : nullptr, &c_(0, t * B), &tc_(0, t * B), &h_(0, t * B), H);
  auto h = h_.middleCols(t * B, B);
  if (t + 1 < capacity_) xh_.block(I, (t + 1) * B, H, B) = h;
  back_ = ++steps_;
  return h;
}

// Backward of step t for all columns. With dh = dL/dh_t (outside + through h_{t+1}) and
// dc = dL/dc_t (through c_{t+1}):
//   h = o tc:              d(o pre) = dh tc o(1-o),  dc += dh o (1 - tc²)
//   c = f c_{t-1} + i g:   d(i pre) = dc g i(1-i), d(f pre) = dc c_{t-1} f(1-f), d(g pre) = dc i (1-g²)
//   then dL/dc_{t-1} = dc f and [dx_t; dL/dh_{t-1}] = Wᵀ dG_t.
template <class S>
void LstmSteps<S>::backward_step(const MatRef<S>& dh, Mat<S>& dx) {
  const Index I = in_, H = hid_, B = batch_;
  assert(back_ > 0 && dh.rows() == H && dh.cols() == B);
  const Index t = --back_;
  if (t + 1 == steps_) {
    dh_carry_.setZero(H, B);
    dc_.setZero(H, B);
    reserve_cols(dgates_, 4 * H, steps_ * B);
    Wt_ = W().transpose();  // (I+H) x 4H, for columns_product
    dxh_.resize(I + H, B);
  }
  dh_carry_ += dh;  // now dL/dh_t
  for (Index j = 0; j < B; ++j) {  // column by column: a column's gates, c and dG are contiguous
    const Index col = t * B + j;
    cell_backward_column<S>(H, &gates_(0, col), t > 0 ? &c_(0, col - B) : nullptr, &tc_(0, col), &dh_carry_(0, j),
                            &dc_(0, j), &dgates_(0, col));
  }
  const auto dG = dgates_.middleCols(t * B, B);
  columns_product<S>(I + H, 4 * H, B, Wt_.data(), dG.data(), 4 * H, nullptr, dxh_.data());  // Wᵀ dG_t
  dx = dxh_.topRows(I);
  dh_carry_ = dxh_.bottomRows(H);
}

template <class S>
void LstmSteps<S>::finish_backward(Mat<S>& dh0) {
  assert(back_ == 0 && steps_ > 0);
  const Index n = steps_ * batch_;
  MatMap<S> gW(g_, 4 * hid_, in_ + hid_);
  nn::VecMap<S> gb(g_ + 4 * hid_ * (in_ + hid_), 4 * hid_);
  gW.noalias() += dgates_.leftCols(n) * xh_.leftCols(n).transpose();  // dW = Σ_t dG_t [x_t; h_{t-1}]ᵀ
  gb += dgates_.leftCols(n).rowwise().sum();
  dh0 = dh_carry_;
}

// ---------------------------------------------------------------- DisplacementEncoder

namespace {

// The pooling's second layer over a scene's pairs, v = W z (W: R x M, z: one column per pair),
// without forming the M x n² matrix z: the caller builds z one block of depth x 8 pairs at a
// time, in cache, and these kernels add W's block of columns k0 .. k0+depth times it. They sum
// in the order Eigen 3.4's GEMM (GeneralBlockPanelKernel.h) uses for the same product, so v is
// bit for bit Eigen's W * z: per depth block of size kc (computeProductBlockingSizes), one chain
// of multiply-adds per entry over k, added to the running sum; except that rows handled by
// Eigen's one-packet (or half, quarter) panels in a group of 4 columns keep two chains, even
// and odd k up to the block's multiple of 8, added before the rest. Rows go in the panels Eigen
// uses: 3 packets (with FMA), 2 packets, 1, a half, a quarter (pair_product_depth() checks they
// cover R).
namespace ei = Eigen::internal;
// Packet types as template arguments drop their alignment attributes, which is what is meant
// here (Eigen's own headers silence the same warning).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wignored-attributes"

/// acc(:, c) += W_k z_c(k) for Cn columns: W_k = Rp packets of one column of W.
template <class Pk, int Rp, int Cn, class S>
EIGEN_ALWAYS_INLINE void pair_madd(const S* Wk, const S* const* z, Index k, Pk (&acc)[Rp][Cn]) {
  constexpr Index L = ei::unpacket_traits<Pk>::size;
  Pk A[Rp];
  for (int r = 0; r < Rp; ++r) A[r] = ei::ploadu<Pk>(Wk + r * L);
  for (int c = 0; c < Cn; ++c) {
    const Pk b = ei::pset1<Pk>(z[c][k]);
    for (int r = 0; r < Rp; ++r) acc[r][c] = ei::pmadd(A[r], b, acc[r][c]);
  }
}

/// v(r0 .. r0+Rp L, c) += W(r0.., 0 .. depth) z_c for Cn columns c (z[c]: depth values); W
/// column-major with leading dimension ldw, v: ldv x Cn. Split: two chains.
template <class Pk, int Rp, int Cn, bool Split, class S>
void pair_panel(const S* W, Index ldw, Index r0, const S* const* z, Index depth, S* v, Index ldv) {
  constexpr Index L = ei::unpacket_traits<Pk>::size;
  Pk C[Rp][Cn], D[Rp][Cn];
  for (int r = 0; r < Rp; ++r)
    for (int c = 0; c < Cn; ++c) C[r][c] = D[r][c] = ei::pset1<Pk>(S(0));
  const S* Wk = W + r0;
  Index k = 0;
  if constexpr (Split) {
    for (const Index peeled = depth & ~Index(7); k < peeled; k += 2, Wk += 2 * ldw) {
      pair_madd(Wk, z, k, C);
      pair_madd(Wk + ldw, z, k + 1, D);
    }
    for (int r = 0; r < Rp; ++r)
      for (int c = 0; c < Cn; ++c) C[r][c] = ei::padd(C[r][c], D[r][c]);
  }
  for (; k < depth; ++k, Wk += ldw) pair_madd(Wk, z, k, C);
  for (int c = 0; c < Cn; ++c)
    for (int r = 0; r < Rp; ++r) {
      S* out = v + c * ldv + r0 + r * L;
      ei::pstoreu(out, ei::padd(C[r][c], ei::ploadu<Pk>(out)));
    }
}

template <class S>
struct PairPackets {
  using Full = typename ei::packet_traits<S>::type;
  using Half = typename ei::unpacket_traits<Full>::half;
  using Quarter = typename ei::unpacket_traits<Half>::half;
  static constexpr Index L = ei::unpacket_traits<Full>::size, LH = ei::unpacket_traits<Half>::size,
                         LQ = ei::unpacket_traits<Quarter>::size;
  static constexpr Index mr = ei::gebp_traits<S, S>::mr;  // Eigen's widest panel: 3 packets with FMA, else 2
  /// Ends of Eigen's row panels for R rows: 3 packets, 2, 1, a half, a quarter.
  static std::array<Index, 5> ends(Index R) {
    std::array<Index, 5> m{};
    m[0] = mr >= 3 * L ? R / (3 * L) * 3 * L : 0;
    m[1] = m[0] + (mr >= 2 * L ? (R - m[0]) / (2 * L) * 2 * L : 0);
    m[2] = m[1] + (R - m[1]) / L * L;
    m[3] = m[2] + (R - m[2]) / LH * LH;
    m[4] = m[3] + (R - m[3]) / LQ * LQ;
    return m;
  }
};

/// v (R x Cn) += W(:, k0 .. k0+depth) [z_0 .. z_{Cn-1}] (z[c]: pair c's depth values): Cn = 4
/// or 8, one or two of Eigen's 4-column panels, or Cn = 1, one of its remaining columns.
template <int Cn, class S>
void pair_block(const S* W, Index R, Index k0, Index depth, const S* const* z, S* v) {
  using P = PairPackets<S>;
  W += k0 * R;  // column k0
  const auto m = P::ends(R);
  constexpr bool split = Cn % 4 == 0;  // each group of 4 is one of Eigen's panels
  for (Index r = 0; r < m[0]; r += 3 * P::L) pair_panel<typename P::Full, 3, Cn, false>(W, R, r, z, depth, v, R);
  for (Index r = m[0]; r < m[1]; r += 2 * P::L) pair_panel<typename P::Full, 2, Cn, false>(W, R, r, z, depth, v, R);
  for (Index r = m[1]; r < m[2]; r += P::L) pair_panel<typename P::Full, 1, Cn, split>(W, R, r, z, depth, v, R);
  if constexpr (P::LH < P::L)
    for (Index r = m[2]; r < m[3]; r += P::LH) pair_panel<typename P::Half, 1, Cn, split>(W, R, r, z, depth, v, R);
  if constexpr (P::LQ < P::LH)
    for (Index r = m[3]; r < m[4]; r += P::LQ) pair_panel<typename P::Quarter, 1, Cn, split>(W, R, r, z, depth, v, R);
}

/// Pairs per pass of pair_block: 8 (two of Eigen's panels, 24 accumulators) with 32 vector
/// registers, else 4.
constexpr int kPairCols = EIGEN_ARCH_DEFAULT_NUMBER_OF_REGISTERS >= 32 ? 8 : 4;

/// The depth block kc of Eigen's GEMM for an R x M times M x cols product, or 0 when Eigen would
/// not compute it in the way pair_block() follows: a coefficient-wise product (small sizes), a
/// matrix-vector product (one column), rows left to its scalar path, or rows or columns split
/// into blocks (R beyond one row block; column blocks not a multiple of 4).
template <class S>
Index pair_product_depth(Index R, Index M, Index cols) {
  if (cols < 2 || R + M + cols < EIGEN_GEMM_TO_COEFFBASED_THRESHOLD || PairPackets<S>::ends(R)[4] != R) return 0;
  Index kc = M, mc = R, nc = cols;
  ei::computeProductBlockingSizes<S, S, 1, Index>(kc, mc, nc, 1);
  if (mc < R || (nc < cols && nc % 4 != 0)) return 0;
  return kc;
}
#pragma GCC diagnostic pop

}  // namespace

template <class S>
DisplacementEncoder<S>::DisplacementEncoder(Index embed, Index hidden, ParamLayout& layout)
    : embed_(2, embed, layout), hid_(hidden), offset_(layout.take(4 * hidden * (embed + hidden + 1))) {}

template <class S>
void DisplacementEncoder<S>::bind(S* params, S* grads) {
  embed_.bind(params, grads);
  w_ = params + offset_;
  g_ = grads + offset_;
}

template <class S>
const Mat<S>& DisplacementEncoder<S>::forward(const MatRef<S>& X) {
  const Index H = hid_, E = embed_.out(), N = X.cols(), T = X.rows() / 2;
  assert(X.rows() == 2 * T && T >= 1);
  steps_ = T;
  batch_ = N;
  const auto W = this->W();
  P_.noalias() = W.leftCols(E) * embed_.W();
  bias_ = b();
  bias_.noalias() += W.leftCols(E) * embed_.b();
  // Step t's pre-activation is one chain of multiply-adds per entry over [x_t; h_{t-1}] with
  // [P | W_h], from zero: the input side's two terms first, then W_h h_{t-1}, the order of
  // Eigen's coefficient-based P x continued by W_h h, without a pass that writes the input side
  // of all steps (4H x T N) and reads it back. h_0 = 0: step 0 stops after the input side.
  Wxh_.resize(4 * H, 2 + H);
  Wxh_.leftCols(2) = P_;
  Wxh_.rightCols(H) = W.rightCols(H);
  const Index K = 2 + H;
  reserve_cols(xh_, K, T * N);  // xh_, gates_, c_, tc_, dgates_: their first T N columns are used
  for (Index t = 0; t < T; ++t) xh_.block(0, t * N, 2, N) = X.middleRows(2 * t, 2);
  reserve_cols(gates_, 4 * H, T * N);
  reserve_cols(c_, H, T * N);
  reserve_cols(tc_, H, T * N);
  hT_.resize(H, N);
  for (Index t = 0; t < T; ++t) {
    const bool last = t + 1 == T;
    lstm_step<S>(H, N, Wxh_.data(), t > 0 ? K : 2, &xh_(0, t * N), K, nullptr, bias_.data(), &gates_(0, t * N),
                 t > 0 ? &c_(0, (t - 1) * N) : nullptr, &c_(0, t * N), &tc_(0, t * N),
                 last ? hT_.data() : &xh_(2, (t + 1) * N), last ? H : K);
  }
  return hT_;
}

template <class S>
void DisplacementEncoder<S>::backward_steps(const MatRef<S>& dh, Index first) {
  const Index H = hid_, N = batch_, T = steps_;
  assert(dh.rows() == H && dh.cols() == N && first >= 0 && first < T);
  Wt_ = W().rightCols(H).transpose();  // H x 4H, for columns_product
  reserve_cols(dgates_, 4 * H, T * N);
  dh_ = dh;
  dc_.setZero(H, N);
  for (Index t = T; t-- > first;) {
    for (Index j = 0; j < N; ++j) {
      const Index col = t * N + j;
      cell_backward_column<S>(H, &gates_(0, col), t > 0 ? &c_(0, col - N) : nullptr, &tc_(0, col), &dh_(0, j),
                              &dc_(0, j), &dgates_(0, col));
    }
    if (t > first) columns_product<S>(H, 4 * H, N, Wt_.data(), &dgates_(0, t * N), 4 * H, nullptr, dh_.data());  // dL/dh_{t-1} = W_hᵀ dG_t
  }
}

template <class S>
void DisplacementEncoder<S>::input_backward(const MatRef<S>& dh, Index first, Mat<S>& dX) {
  const Index N = batch_, T = steps_;
  backward_steps(dh, first);
  dx_.noalias() = P_.transpose() * dgates_.middleCols(first * N, (T - first) * N);
  dX.setZero(2 * T, N);
  for (Index t = first; t < T; ++t) dX.middleRows(2 * t, 2) = dx_.middleCols((t - first) * N, N);
}

template <class S>
void DisplacementEncoder<S>::backward(const MatRef<S>& dh, Mat<S>* dX) {
  const Index H = hid_, E = embed_.out(), N = batch_, T = steps_;
  const auto W = this->W();
  backward_steps(dh, 0);
  // With dG_t = dL/d(pre-activation of step t), Q = Σ_t dG_t x_tᵀ (4H x 2), g = Σ_t dG_t (4H):
  //   dW_h += Σ_t dG_t h_{t-1}ᵀ,  db += g,  dW_x += Q W_eᵀ + g b_eᵀ,  dW_e += W_xᵀ Q,  db_e += W_xᵀ g,
  //   dx_t = Pᵀ dG_t.
  MatMap<S> gW(g_, 4 * H, E + H);
  nn::VecMap<S> gb(g_ + 4 * H * (E + H), 4 * H);
  const auto dG = dgates_.leftCols(T * N);
  if (T > 1) gW.rightCols(H).noalias() += dG.rightCols((T - 1) * N) * xh_.block(2, N, H, (T - 1) * N).transpose();
  const Vec<S> gsum = dG.rowwise().sum();
  Q_.noalias() = dG * xh_.topLeftCorner(2, T * N).transpose();
  gb += gsum;
  gW.leftCols(E).noalias() += Q_ * embed_.W().transpose();
  gW.leftCols(E).noalias() += gsum * embed_.b().transpose();
  embed_.dW().noalias() += W.leftCols(E).transpose() * Q_;
  embed_.db().noalias() += W.leftCols(E).transpose() * gsum;
  if (dX) {
    dx_.noalias() = P_.transpose() * dG;
    dX->resize(2 * T, N);
    for (Index t = 0; t < T; ++t) dX->middleRows(2 * t, 2) = dx_.middleCols(t * N, N);
  }
}

// ---------------------------------------------------------------- SocialPooling

template <class S>
SocialPooling<S>::SocialPooling(Index embed, Index hidden, Index mlp, Index out, ParamLayout& layout)
    : embed_(2, embed, layout), layer1_(embed + hidden, mlp, layout), layer2_(mlp, out, layout) {}

template <class S>
void SocialPooling<S>::bind(S* params, S* grads) {
  embed_.bind(params, grads);
  layer1_.bind(params, grads);
  layer2_.bind(params, grads);
}

template <class S>
const Mat<S>& SocialPooling<S>::forward(const MatRef<S>& h, const MatRef<S>& pos, const SceneRanges& scenes) {
  const Index E = embed_.out(), Hd = h.rows(), N = h.cols(), M = layer1_.out(), Bn = layer2_.out();
  assert(Hd + E == layer1_.in() && pos.rows() == 2 && pos.cols() == N);
  h_ = h;
  pos_ = pos;
  scenes_ = scenes;
  const auto W1 = layer1_.W();
  const Mat<S> P = W1.leftCols(E) * embed_.W();  // M x 2: W_1e W_e
  u_.noalias() = P * pos;
  a_ = u_;
  a_.noalias() += W1.rightCols(Hd) * h;
  c_.noalias() = W1.leftCols(E) * embed_.b();
  c_ += layer1_.b();
  out_.resize(Bn, N);
  arg_.resize(Bn, N);
  Index most = 0;  // the scratch is sized once for the largest scene (no allocation per scene)
  for (const auto& [s, e] : scenes) most = std::max(most, e - s);
  reserve_cols(v_, Bn, most * most);
  reserve_cols(shift_, M, most);
  const S* W2 = layer2_.W().data();
  for (const auto& [s, e] : scenes) {
    const Index n = e - s, nn = n * n;
    // Column il * n + jl of z and v is the pair (i, j): z = relu(a_j - u_i + c), v = W_2 z.
    for (Index il = 0; il < n; ++il) shift_.col(il) = c_ - u_.col(s + il);
    auto v = v_.leftCols(nn);
    if (const Index kc = pair_product_depth<S>(Bn, M, nn)) {
      // z built depth x kPairCols pairs at a time (in L1), v summed as Eigen's product would: the same bytes.
      reserve_cols(z_, kc, kPairCols);
      v.setZero();
      const Index panels = nn / 4 * 4;  // Eigen's 4-column panels; the last nn % 4 columns go one by one
      for (Index k0 = 0; k0 < M; k0 += kc) {
        const Index depth = std::min(kc, M - k0);
        for (Index q0 = 0; q0 < nn;) {
          const Index cols = q0 + kPairCols <= panels ? kPairCols : q0 + 4 <= panels ? 4 : 1;
          const S* z[kPairCols];
          for (Index q = q0; q < q0 + cols; ++q) {
            auto zq = z_.col(q - q0).head(depth);
            zq = (a_.col(s + q % n).segment(k0, depth) + shift_.col(q / n).segment(k0, depth)).cwiseMax(S(0));
            z[q - q0] = zq.data();
          }
          S* vq = v.data() + q0 * Bn;
          if (cols == kPairCols) pair_block<kPairCols>(W2, Bn, k0, depth, z, vq);
          else if (cols == 4) pair_block<4>(W2, Bn, k0, depth, z, vq);
          else pair_block<1>(W2, Bn, k0, depth, z, vq);
          q0 += cols;
        }
      }
    } else {
      reserve_cols(z_, M, nn);
      for (Index il = 0; il < n; ++il)
        z_.middleCols(il * n, n) = (a_.middleCols(s, n).colwise() + shift_.col(il)).cwiseMax(S(0));
      v.noalias() = layer2_.W() * z_.leftCols(nn);  // Bn x n²; the bias is the same for every j
    }
    // max over j of each output, the first maximiser kept; column by column (contiguous in d).
    for (Index il = 0; il < n; ++il) {
      const S* col = v_.data() + il * n * Bn;
      S* best = &out_(0, s + il);
      Index* arg = &arg_(0, s + il);
      for (Index d = 0; d < Bn; ++d) best[d] = col[d], arg[d] = 0;
      for (Index jl = 1; jl < n; ++jl) {
        col += Bn;
        for (Index d = 0; d < Bn; ++d)
          if (col[d] > best[d]) best[d] = col[d], arg[d] = jl;
      }
      for (Index d = 0; d < Bn; ++d) best[d] = std::max(S(0), best[d] + layer2_.b()(d)), arg[d] += s;
    }
  }
  return out_;
}

template <class S>
void SocialPooling<S>::backward(const MatRef<S>& dout, Mat<S>* dh) {
  const Index E = embed_.out(), Hd = h_.rows(), N = h_.cols(), M = layer1_.out(), Bn = layer2_.out();
  assert(dout.rows() == Bn && dout.cols() == N);
  // The pairs (i, j) that maximise some output of i with a positive value, each with its
  // dL/dy_ij (Bn, zero where j is not the maximiser).
  // First the pairs and the column of each (d, i) (-1: no gradient), then dv in one allocation.
  std::vector<std::pair<Index, Index>> pairs;
  std::vector<Index> slot(static_cast<size_t>(Bn * N), -1);
  for (Index i = 0; i < N; ++i) {
    const size_t first = pairs.size();
    for (Index d = 0; d < Bn; ++d) {
      if (out_(d, i) <= S(0) || dout(d, i) == S(0)) continue;
      const Index j = arg_(d, i);
      size_t k = first;
      while (k < pairs.size() && pairs[k].second != j) ++k;
      if (k == pairs.size()) pairs.emplace_back(i, j);
      slot[static_cast<size_t>(i * Bn + d)] = static_cast<Index>(k);
    }
  }
  const Index Q = static_cast<Index>(pairs.size());
  Mat<S> dv = Mat<S>::Zero(Bn, Q);
  for (Index i = 0; i < N; ++i)
    for (Index d = 0; d < Bn; ++d)
      if (const Index k = slot[static_cast<size_t>(i * Bn + d)]; k >= 0) dv(d, k) = dout(d, i);
  reserve_cols(bz_, M, Q);
  reserve_cols(bdz_, M, Q);
  reserve_cols(bda_, M, N);
  reserve_cols(bdu_, M, N);
  auto z = bz_.leftCols(Q), dz = bdz_.leftCols(Q), da = bda_.leftCols(N), du = bdu_.leftCols(N);
  for (Index q = 0; q < Q; ++q) {
    const auto [i, j] = pairs[static_cast<size_t>(q)];
    z.col(q) = (a_.col(j) - u_.col(i) + c_).cwiseMax(S(0));
  }
  // y = relu(W_2 z + b_2): dW_2 += dv zᵀ, db_2 += dv 1, dz = W_2ᵀ dv ⊙ [z > 0].
  layer2_.dW().noalias() += dv * z.transpose();
  layer2_.db() += dv.rowwise().sum();
  dz.noalias() = layer2_.W().transpose() * dv;
  dz = (z.array() > S(0)).select(dz.array(), S(0));
  // z = relu(a_j - u_i + c): scatter into dL/da, dL/du, dL/dc.
  da.setZero();
  du.setZero();
  Vec<S> dc = Vec<S>::Zero(M);
  for (Index q = 0; q < Q; ++q) {
    const auto [i, j] = pairs[static_cast<size_t>(q)];
    da.col(j) += dz.col(q);
    du.col(i) -= dz.col(q);
    dc += dz.col(q);
  }
  // a = u + W_1h h, u = P p with P = W_1e W_e, c = W_1e b_e + b_1.
  auto dW1 = layer1_.dW();
  const auto W1 = layer1_.W();
  dW1.rightCols(Hd).noalias() += da * h_.transpose();
  if (dh) dh->noalias() += W1.rightCols(Hd).transpose() * da;
  du += da;
  const Mat<S> dP = du * pos_.transpose();  // M x 2
  dW1.leftCols(E).noalias() += dP * embed_.W().transpose();
  embed_.dW().noalias() += W1.leftCols(E).transpose() * dP;
  dW1.leftCols(E).noalias() += dc * embed_.b().transpose();
  embed_.db().noalias() += W1.leftCols(E).transpose() * dc;
  layer1_.db() += dc;
}

// ---------------------------------------------------------------- variety loss

template <class S>
S variety_loss(const std::vector<Mat<S>>& samples, const MatRef<S>& truth, const SceneRanges& scenes,
               std::vector<int>& best, Mat<S>& dbest) {
  assert(!samples.empty());
  const Index T = truth.rows() / 2;
  best.assign(scenes.size(), 0);
  dbest.setZero(truth.rows(), truth.cols());
  S total = 0;
  for (size_t s = 0; s < scenes.size(); ++s) {
    const auto [b, e] = scenes[s];
    const S norm = static_cast<S>((e - b) * T);  // the authors divide by Σ loss_mask: pedestrians x pred_len
    S lowest = std::numeric_limits<S>::infinity();
    for (size_t k = 0; k < samples.size(); ++k) {
      const S err = (samples[k].middleCols(b, e - b) - truth.middleCols(b, e - b)).squaredNorm();
      if (err < lowest) {
        lowest = err;
        best[s] = static_cast<int>(k);
      }
    }
    total += lowest / norm;
    dbest.middleCols(b, e - b) =
        (samples[static_cast<size_t>(best[s])].middleCols(b, e - b) - truth.middleCols(b, e - b)) * (S(2) / norm);
  }
  return total;
}

template class LstmSteps<float>;
template class LstmSteps<double>;
template class DisplacementEncoder<float>;
template class DisplacementEncoder<double>;
template class SocialPooling<float>;
template class SocialPooling<double>;
template float variety_loss<float>(const std::vector<Mat<float>>&, const MatRef<float>&, const SceneRanges&,
                                   std::vector<int>&, Mat<float>&);
template double variety_loss<double>(const std::vector<Mat<double>>&, const MatRef<double>&, const SceneRanges&,
                                     std::vector<int>&, Mat<double>&);

}  // namespace cg::sgan
