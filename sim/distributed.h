#pragma once
// Episodes shared out over MPI ranks (sim/util/ranks.h): each rank runs a contiguous block
// of the seeds and every rank gets all results back in seed order, bit-identical to
// run_episodes in one process (an episode depends on nothing but the Scene and its seed).
// Also the field lists (sim/util/wire.h) of the sim results that travel between ranks.
#include <cstdint>
#include <vector>

#include "sim/audit.h"
#include "sim/episode.h"
#include "sim/trajectory.h"
#include "sim/util/wire.h"

namespace cg {

/// run_episodes(scene, first_seed, count, options, threads, policy), the seeds shared out
/// over the ranks of the current group, each rank using `threads` threads; the results on
/// every rank, or (Deliver::Root) on rank 0 only. Collective.
std::vector<EpisodeResult> run_episodes_on_ranks(const Scene& scene, std::uint64_t first_seed, int count,
                                                 const EpisodeOptions& options = {}, int threads = 1,
                                                 const PolicyFactory& policy = {},
                                                 ranks::Deliver to = ranks::Deliver::Everyone);

// A field added to one of these structs must be added to its list too (the sizes are
// checked in sim/distributed.cpp).
template <class Archive>
void fields(Archive& a, AgentTrajectory& t) {
  a(t.episode, t.agent, t.goal, t.radius, t.group, t.points);
}
template <class Archive>
void fields(Archive& a, AuditReport& r) {
  a(r.agents, r.episodes, r.collisions, r.comfort_violations);
}
template <class Archive>
void fields(Archive& a, AgentOutcome& o) {
  a(o.agent, o.role, o.reached, o.collided, o.contact, o.time_to_goal, o.outcome);
}
template <class Archive>
void fields(Archive& a, EpisodeResult& e) {
  a(e.episode, e.steps, e.trajectories, e.agents, e.contacts, e.audit);
}

}  // namespace cg
