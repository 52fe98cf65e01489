#pragma once
// One LSTM step for a batch of columns with the gate product and the cell fused: Social-GAN's
// three LSTMs (encoder, decoder, discriminator) spend most of an iteration here, at shapes
// (4H x K times K x N, K = 32 or 48, N ~ 750 pedestrians) where a general GEMM pays for packing
// its operands and the cell for a pass of its own over the gates. Shared by layers.cpp
// (DisplacementEncoder, LstmSteps) and model.cpp (Generator::sample).
#include "learning/nn/core.h"

namespace cg::sgan {

using nn::Index;

/// Y(:, j) = in(:, j) + W X(:, j) for the B columns j of a batch: W: R x K (column-major,
/// leading dimension R), X: K x B (leading dimension ldx), in: R x B or null for zero (may be
/// Y), Y: R x B (leading dimension R). One chain of multiply-adds per entry over k = 0..K-1,
/// registers blocked over 4 packets of rows x 4 columns, no packed copies of W or X (which a
/// general GEMM makes at every call: a cost of its own at K = 32-192). For the backward
/// passes' W_hᵀ dG (W transposed once per sequence by the caller).
template <class S>
void columns_product(Index R, Index K, Index B, const S* W, const S* X, Index ldx, const S* in, S* Y);

/// One step of nn::Lstm's equations (gates i, f, g, o) for the B columns j of a batch:
///   u_j = in_j + W x_j + b,  [i f g o] = [σ σ tanh σ](u_j),
///   c_j = f ⊙ c'_j + i ⊙ g,  tc_j = tanh(c_j),  h_j = o ⊙ tc_j.
/// Shapes (all column-major): W: 4H x K (leading dimension 4H); x: K x B with leading dimension
/// ldx (K = 0: no product, x unused); in: 4H x B, the part of u computed before (the input side),
/// or null for zero; b: 4H; gates: 4H x B, receives the activated [i f g o] (may be `in`);
/// cprev: H x B or null (c' = 0; may be c); c, h: H x B; tc: H x B or null (not kept); h's
/// leading dimension ldh. x may be h (in place): a column's x is read before its h is written.
/// u is columns_product's (+ b last), computed on blocks of 4 columns whose gates stay in L1
/// for the cell; the bytes depend on the packet width of the build, not on B or the thread count.
template <class S>
void lstm_step(Index H, Index B, const S* W, Index K, const S* x, Index ldx, const S* in, const S* b, S* gates,
               const S* cprev, S* c, S* tc, S* h, Index ldh);

}  // namespace cg::sgan
