#pragma once
// Box2D's discrete solver without one-body islands (sim/box2d_solve.cpp, docs/simulation.md
// "Free bodies"), and its time-of-impact search with b2TimeOfImpact only where two circles can
// touch (sim/box2d_toi.cpp). Every crowdgail program replaces b2World::Solve: when the world has
// no joints and no sleeping, each moving body without a touching contact (Box2D's contact list
// holds only pairs whose fat AABBs overlap) is an island of its own, and the replacement
// integrates those directly, with Box2D's own arithmetic; the islands with touching contacts, if
// any, still go to Box2D's solver. Both replacements give Box2D's results bit for bit
// (tests/test_box2d_solve.cpp runs every shipped scene both ways and compares).

namespace cg {

/// On (the default): the free-body path is taken whenever it applies. Off: every
/// b2World::Solve is Box2D's. For tests and measurements; per thread.
void set_box2d_free_body_solve(bool on);
bool box2d_free_body_solve();

/// b2World::Solve calls on this thread: with no touching contact (every body integrated
/// directly), with some (Box2D's solver for their islands, the free bodies directly), and
/// wholly by Box2D's solver. All stay 0 in a program where the replacement is not bound
/// (see box2d_solve.cpp).
struct Box2DSolveCounts {
  long long free_body = 0;
  long long partial = 0;
  long long box2d = 0;
};
Box2DSolveCounts box2d_solve_counts();

/// b2World::SolveTOI with b2TimeOfImpact only where a contact's two circles can touch during the
/// substep (sim/box2d_toi.cpp): on by default; off, every SolveTOI is Box2D's. Per thread, for tests
/// and measurements; the results are the same bit for bit either way.
void set_box2d_toi_search(bool on);
bool box2d_toi_search();

/// b2World::SolveTOI calls on this thread: searched here, or wholly Box2D's (sub-stepping, or
/// the search off); the events handled, and of those the ones whose contact was not solid at the
/// time of impact (Box2D disables it for the rest of the step).
struct Box2DToiCounts {
  long long searched = 0;
  long long box2d = 0;
  long long events = 0;
  long long not_solid = 0;
  long long added = 0;    ///< contacts the broad phase added after an event
  long long skipped = 0;  ///< times of impact known to be 1 without b2TimeOfImpact (apart throughout)
};
Box2DToiCounts box2d_toi_counts();

}  // namespace cg
