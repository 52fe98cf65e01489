// Social-GAN's fused LSTM step (lstm_step.h): register-blocked gate product, then the cell on
// the same columns while their gates are in L1.
#include "learning/sgan/lstm_step.h"

#include <algorithm>
#include <cassert>

namespace cg::sgan {
namespace {

namespace ei = Eigen::internal;
// Packet types as template arguments drop their alignment attributes, which is what is meant
// here (Eigen's own headers silence the same warning).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wignored-attributes"

template <class S>
struct StepPackets {
  using P = typename ei::packet_traits<S>::type;
  static constexpr Index L = ei::unpacket_traits<P>::size;
  /// The cell's σ and tanh on packets where Eigen vectorises both (float), else value by value.
  static constexpr bool vector_cell = ei::functor_traits<ei::scalar_tanh_op<S>>::PacketAccess &&
                                      ei::functor_traits<ei::scalar_logistic_op<S>>::PacketAccess;
};

/// Columns per block: the gates of 4 columns (4 x 4H values) stay in L1 between product and cell.
constexpr Index kCols = 4;

/// G(r0 .. r0 + Rp L, j) = in(..., j) + Σ_k W(r0.., k) x(k, j) for Cn columns j: Rp packets of
/// rows, one chain per entry. W: ld R; x: ld ldx; in, G: ld R (in may be null or G).
template <int Rp, int Cn, class S>
void gate_panel(const S* W, Index R, Index r0, Index K, const S* x, Index ldx, const S* in, S* G) {
  using P = typename StepPackets<S>::P;
  constexpr Index L = StepPackets<S>::L;
  P acc[Rp][Cn];
  for (int c = 0; c < Cn; ++c)
    for (int r = 0; r < Rp; ++r)
      acc[r][c] = in ? ei::ploadu<P>(in + c * R + r0 + r * L) : ei::pset1<P>(S(0));
  for (Index k = 0; k < K; ++k) {
    const S* Wk = W + k * R + r0;  // never formed for K = 0, where W may be null (an empty matrix's data)
    P w[Rp];
    for (int r = 0; r < Rp; ++r) w[r] = ei::ploadu<P>(Wk + r * L);
    for (int c = 0; c < Cn; ++c) {
      const P xk = ei::pset1<P>(x[c * ldx + k]);
      for (int r = 0; r < Rp; ++r) acc[r][c] = ei::pmadd(w[r], xk, acc[r][c]);
    }
  }
  for (int c = 0; c < Cn; ++c)
    for (int r = 0; r < Rp; ++r) ei::pstoreu(G + c * R + r0 + r * L, acc[r][c]);
}

/// G = in + W x for Cn columns: rows in panels of 4 packets, the rest in one panel of 3, 2 or 1,
/// then one by one (R not a multiple of the packet width: small test sizes, double).
template <int Cn, class S>
void gate_columns(const S* W, Index R, Index K, const S* x, Index ldx, const S* in, S* G) {
  constexpr Index L = StepPackets<S>::L;
  Index r = 0;
  for (; r + 4 * L <= R; r += 4 * L) gate_panel<4, Cn>(W, R, r, K, x, ldx, in, G);
  switch ((R - r) / L) {
    case 3: gate_panel<3, Cn>(W, R, r, K, x, ldx, in, G); break;
    case 2: gate_panel<2, Cn>(W, R, r, K, x, ldx, in, G); break;
    case 1: gate_panel<1, Cn>(W, R, r, K, x, ldx, in, G); break;
    default: break;
  }
  r += (R - r) / L * L;
  for (; r < R; ++r)
    for (Index c = 0; c < Cn; ++c) {
      S u = in ? in[c * R + r] : S(0);
      for (Index k = 0; k < K; ++k) u += W[k * R + r] * x[c * ldx + k];
      G[c * R + r] = u;
    }
}

/// The cell of one column from its pre-activations u (4H, without b), in place: u <- [i f g o].
template <class S>
void cell(Index H, const S* b, S* u, const S* cprev, S* c, S* tc, S* h) {
  const ei::scalar_logistic_op<S> sigmoid;
  const ei::scalar_tanh_op<S> tanh;
  Index r = 0;
  if constexpr (StepPackets<S>::vector_cell) {
    using P = typename StepPackets<S>::P;
    constexpr Index L = StepPackets<S>::L;
    for (; r + L <= H; r += L) {
      const P i = sigmoid.packetOp(ei::padd(ei::ploadu<P>(u + r), ei::ploadu<P>(b + r)));
      const P f = sigmoid.packetOp(ei::padd(ei::ploadu<P>(u + H + r), ei::ploadu<P>(b + H + r)));
      const P g = tanh.packetOp(ei::padd(ei::ploadu<P>(u + 2 * H + r), ei::ploadu<P>(b + 2 * H + r)));
      const P o = sigmoid.packetOp(ei::padd(ei::ploadu<P>(u + 3 * H + r), ei::ploadu<P>(b + 3 * H + r)));
      const P ig = ei::pmul(i, g);
      const P cn = cprev ? ei::padd(ei::pmul(f, ei::ploadu<P>(cprev + r)), ig) : ig;
      const P t = tanh.packetOp(cn);
      ei::pstoreu(u + r, i);
      ei::pstoreu(u + H + r, f);
      ei::pstoreu(u + 2 * H + r, g);
      ei::pstoreu(u + 3 * H + r, o);
      ei::pstoreu(c + r, cn);
      if (tc) ei::pstoreu(tc + r, t);
      ei::pstoreu(h + r, ei::pmul(o, t));
    }
  }
  for (; r < H; ++r) {
    const S i = sigmoid(u[r] + b[r]), f = sigmoid(u[H + r] + b[H + r]), g = tanh(u[2 * H + r] + b[2 * H + r]),
            o = sigmoid(u[3 * H + r] + b[3 * H + r]);
    const S cn = cprev ? f * cprev[r] + i * g : i * g;
    const S t = tanh(cn);
    u[r] = i, u[H + r] = f, u[2 * H + r] = g, u[3 * H + r] = o;
    c[r] = cn;
    if (tc) tc[r] = t;
    h[r] = o * t;
  }
}

/// Y = in + W X for the columns j0 .. j0 + cols (cols <= kCols) of a batch.
template <class S>
void product_block(Index R, Index K, const S* W, const S* X, Index ldx, const S* in, S* Y, Index cols) {
  if (cols == kCols) {
    gate_columns<kCols>(W, R, K, X, ldx, in, Y);
  } else {
    for (Index j = 0; j < cols; ++j) gate_columns<1>(W, R, K, X + j * ldx, ldx, in ? in + j * R : nullptr, Y + j * R);
  }
}

#pragma GCC diagnostic pop

}  // namespace

template <class S>
void columns_product(Index R, Index K, Index B, const S* W, const S* X, Index ldx, const S* in, S* Y) {
  for (Index j0 = 0; j0 < B; j0 += kCols)
    product_block(R, K, W, X + j0 * ldx, ldx, in ? in + j0 * R : nullptr, Y + j0 * R, std::min(kCols, B - j0));
}

template <class S>
void lstm_step(Index H, Index B, const S* W, Index K, const S* x, Index ldx, const S* in, const S* b, S* gates,
               const S* cprev, S* c, S* tc, S* h, Index ldh) {
  const Index R = 4 * H;
  assert(K == 0 || x);
  for (Index j0 = 0; j0 < B; j0 += kCols) {
    const Index cols = std::min(kCols, B - j0);
    S* G = gates + j0 * R;
    const S* u0 = in ? in + j0 * R : nullptr;
    if (K == 0) {
      if (u0 != G) {
        if (u0) std::copy(u0, u0 + cols * R, G);
        else std::fill(G, G + cols * R, S(0));
      }
    } else {
      product_block(R, K, W, x + j0 * ldx, ldx, u0, G, cols);
    }
    for (Index j = j0; j < j0 + cols; ++j)
      cell<S>(H, b, gates + j * R, cprev ? cprev + j * H : nullptr, c + j * H, tc ? tc + j * H : nullptr, h + j * ldh);
  }
}

template void columns_product<float>(Index, Index, Index, const float*, const float*, Index, const float*, float*);
template void columns_product<double>(Index, Index, Index, const double*, const double*, Index, const double*,
                                      double*);
template void lstm_step<float>(Index, Index, const float*, Index, const float*, Index, const float*, const float*,
                               float*, const float*, float*, float*, float*, Index);
template void lstm_step<double>(Index, Index, const double*, Index, const double*, Index, const double*,
                                const double*, double*, const double*, double*, double*, double*, Index);

}  // namespace cg::sgan
