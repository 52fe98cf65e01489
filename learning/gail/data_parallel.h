#pragma once
// Data-parallel gradients: the gradient of a loss that is a mean over B samples, as the sum
// of the gradients of fixed chunks of the samples, added in chunk order. Chunk j covers
// samples [j·C, min((j+1)·C, B)); its gradient g_j (of the mean over its own c_j samples) is
// weighted c_j / B, so Σ_j (c_j / B) g_j is the minibatch's gradient up to rounding. The
// chunks are shared over MPI ranks (ranks::share, contiguous blocks) and, within a rank,
// over threads (parallel_for, a network copy per thread); every chunk's weighted gradient
// travels as bytes (gather_in_order) and every rank adds them in chunk order. So the result
// is the same bytes for any rank count and any thread count: it depends on C alone.
//
// C = 0, or C >= B: one chunk, computed on the network itself with no weighting, i.e. the
// minibatch's gradient as one product (what every model before [train] grad_chunk computed).
#include <algorithm>
#include <cstddef>
#include <vector>

#include <Eigen/Core>

#include "sim/util/parallel.h"
#include "sim/util/wire.h"

namespace cg::learn {

/// One chunk's contribution, weighted c_j / B: its gradient (the network's size) and
/// statistics (the loss terms the caller averages).
struct ChunkGradient {
  std::vector<float> grad;
  std::vector<double> stats;
};
template <class Archive>
void fields(Archive& a, ChunkGradient& c) {
  a(c.grad, c.stats);
}

/// Samples [from, from + count) of a minibatch.
struct SampleRange {
  Eigen::Index from = 0, count = 0;
};

/// Sets net.grads() to the gradient of the mean loss over `samples` samples, and returns
/// its statistics (`n_stats` of them, each the sample-weighted mean of the chunks' values).
/// loss(Net& n, SampleRange r, double* stats) must compute into n.grads(), already zeroed,
/// the gradient of the mean loss over samples r (reading only shared, constant inputs and
/// n), and write n_stats statistics. `chunk`: C above; `threads`: per rank. Collective
/// under MPI when there is more than one chunk: every rank calls it with the same
/// arguments, in the same order.
template <class Net, class Loss>
std::vector<double> chunked_gradient(Net& net, Eigen::Index samples, int chunk, int threads, std::size_t n_stats,
                                     Loss&& loss) {
  std::vector<double> stats(n_stats, 0.0);
  if (chunk <= 0 || chunk >= samples) {
    net.zero_grad();
    loss(net, SampleRange{0, samples}, stats.data());
    return stats;
  }
  const auto n_chunks = static_cast<std::size_t>((samples + chunk - 1) / chunk);
  auto compute_block = [&](std::size_t begin, std::size_t end) {
    std::vector<ChunkGradient> out(end - begin);
    parallel_for(
        end - begin, threads, [&] { return Net(net); },  // networks keep scratch buffers: a copy per thread
        [&](Net& local, std::size_t i) {
          const Eigen::Index from = static_cast<Eigen::Index>(begin + i) * chunk;
          const SampleRange r{from, std::min<Eigen::Index>(chunk, samples - from)};
          ChunkGradient& c = out[i];
          c.stats.assign(n_stats, 0.0);
          local.zero_grad();
          loss(local, r, c.stats.data());
          const double w = static_cast<double>(r.count) / static_cast<double>(samples);
          c.grad.resize(static_cast<std::size_t>(local.size()));
          Eigen::Map<Eigen::VectorXf>(c.grad.data(), local.size()) = static_cast<float>(w) * local.grads();
          for (double& s : c.stats) s *= w;
        });
    return out;
  };
  const std::vector<ChunkGradient> parts = gather_in_order<ChunkGradient>(n_chunks, compute_block);
  net.zero_grad();
  for (const ChunkGradient& c : parts) {  // chunk order, on every rank
    net.grads() += Eigen::Map<const Eigen::VectorXf>(c.grad.data(), net.size());
    for (std::size_t k = 0; k < n_stats; ++k) stats[k] += c.stats[k];
  }
  return stats;
}

}  // namespace cg::learn
