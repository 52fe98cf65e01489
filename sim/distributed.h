#pragma once
// Episodes shared out over MPI ranks (sim/util/ranks.h): each rank runs a contiguous block
// of the seeds and every rank gets all results back in seed order, bit-identical to
// run_episodes in one process (an episode depends on nothing but the Scene and its seed).
// Also the byte encodings (sim/util/wire.h) of the sim results that travel between ranks.
#include <cstdint>
#include <vector>

#include "sim/audit.h"
#include "sim/episode.h"
#include "sim/trajectory.h"
#include "sim/util/wire.h"

namespace cg {

/// run_episodes(scene, first_seed, count, options, threads, policy), the seeds shared out
/// over the ranks of the current group, each rank using `threads` threads. Collective.
std::vector<EpisodeResult> run_episodes_on_ranks(const Scene& scene, std::uint64_t first_seed, int count,
                                                 const EpisodeOptions& options = {}, int threads = 1,
                                                 const PolicyFactory& policy = {});

void encode(ByteWriter& w, const AgentTrajectory& t);
void decode(ByteReader& r, AgentTrajectory& t);
void encode(ByteWriter& w, const AuditReport& a);
void decode(ByteReader& r, AuditReport& a);
void encode(ByteWriter& w, const EpisodeResult& e);
void decode(ByteReader& r, EpisodeResult& e);

}  // namespace cg
