#include "sim/distributed.h"

#include <stdexcept>

namespace cg {

static_assert(Plain<TrajectoryPoint> && Plain<AuditEvent> && Plain<EpisodeAudit> && Plain<Contact> && Plain<Outcome>);
// A field added to one of these structs must be added to its fields() in distributed.h too.
static_assert(sizeof(AgentTrajectory) == 64 && sizeof(AgentOutcome) == 64 && sizeof(AuditReport) == 80 &&
                  sizeof(EpisodeResult) == 160,
              "a result struct changed: update its fields() in sim/distributed.h");

std::vector<EpisodeResult> run_episodes_on_ranks(const Scene& scene, std::uint64_t first_seed, int count,
                                                 const EpisodeOptions& options, int threads,
                                                 const PolicyFactory& policy, ranks::Deliver to) {
  if (count < 0) throw std::invalid_argument("run_episodes_on_ranks: negative episode count");
  return gather_in_order<EpisodeResult>(
      static_cast<std::size_t>(count),
      [&](std::size_t begin, std::size_t end) {
        return run_episodes(scene, first_seed + begin, static_cast<int>(end - begin), options, threads, policy);
      },
      to);
}

}  // namespace cg
