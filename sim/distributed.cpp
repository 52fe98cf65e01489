#include "sim/distributed.h"

#include <stdexcept>

namespace cg {

static_assert(Plain<TrajectoryPoint> && Plain<AuditEvent> && Plain<EpisodeAudit> && Plain<Contact> && Plain<Outcome>);
// A field added to one of these structs must be added to its encode and decode below too.
static_assert(sizeof(AgentTrajectory) == 64 && sizeof(AgentOutcome) == 64 && sizeof(AuditReport) == 80 &&
                  sizeof(EpisodeResult) == 160,
              "a result struct changed: update encode/decode in sim/distributed.cpp");

std::vector<EpisodeResult> run_episodes_on_ranks(const Scene& scene, std::uint64_t first_seed, int count,
                                                 const EpisodeOptions& options, int threads,
                                                 const PolicyFactory& policy) {
  if (count < 0) throw std::invalid_argument("run_episodes_on_ranks: negative episode count");
  return gather_in_order<EpisodeResult>(
      static_cast<std::size_t>(count),
      [&](std::size_t begin, std::size_t end) {
        return run_episodes(scene, first_seed + begin, static_cast<int>(end - begin), options, threads, policy);
      },
      [](ByteWriter& w, const EpisodeResult& e) { encode(w, e); }, [](ByteReader& r, EpisodeResult& e) { decode(r, e); });
}

void encode(ByteWriter& w, const AgentTrajectory& t) {
  w.put(t.episode);
  w.put(t.agent);
  w.put(t.goal);
  w.put(t.radius);
  w.put(t.group);
  w.put(t.points);
}

void decode(ByteReader& r, AgentTrajectory& t) {
  r.get(t.episode);
  r.get(t.agent);
  r.get(t.goal);
  r.get(t.radius);
  r.get(t.group);
  r.get(t.points);
}

void encode(ByteWriter& w, const AuditReport& a) {
  w.put(a.agents);
  w.put(a.episodes);
  w.put(a.collisions);
  w.put(a.comfort_violations);
}

void decode(ByteReader& r, AuditReport& a) {
  r.get(a.agents);
  r.get(a.episodes);
  r.get(a.collisions);
  r.get(a.comfort_violations);
}

void encode(ByteWriter& w, const EpisodeResult& e) {
  w.put(e.episode);
  w.put(e.steps);
  w.put(e.trajectories.size());
  for (const AgentTrajectory& t : e.trajectories) encode(w, t);
  w.put(e.agents.size());
  for (const AgentOutcome& o : e.agents) {
    w.put(o.agent);
    w.put(o.role);
    w.put(o.reached);
    w.put(o.collided);
    w.put(o.contact);
    w.put(o.time_to_goal);
    w.put(o.outcome);
  }
  w.put(e.contacts);
  encode(w, e.audit);
}

void decode(ByteReader& r, EpisodeResult& e) {
  r.get(e.episode);
  r.get(e.steps);
  std::size_t n = 0;
  r.get(n);
  e.trajectories.resize(n);
  for (AgentTrajectory& t : e.trajectories) decode(r, t);
  r.get(n);
  e.agents.resize(n);
  for (AgentOutcome& o : e.agents) {
    r.get(o.agent);
    r.get(o.role);
    r.get(o.reached);
    r.get(o.collided);
    r.get(o.contact);
    r.get(o.time_to_goal);
    r.get(o.outcome);
  }
  r.get(e.contacts);
  decode(r, e.audit);
}

}  // namespace cg
