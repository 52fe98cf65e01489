#pragma once
// Box2D's discrete solver without islands when no contact touches (sim/box2d_solve.cpp,
// docs/simulation.md "Free bodies"). Every crowdgail program replaces b2World::Solve: when no
// contact of the world is touching (Box2D's contact list holds only pairs whose fat AABBs
// overlap) and there are no joints and no sleeping, each moving body is an island of its own
// and the replacement integrates them directly, with Box2D's own arithmetic, in Box2D's
// order; otherwise it calls Box2D's solver. The results are the same bit for bit
// (tests/test_box2d_solve.cpp runs every shipped scene both ways and compares).

namespace cg {

/// On (the default): the free-body path is taken whenever it applies. Off: every
/// b2World::Solve is Box2D's. For tests and measurements; per thread.
void set_box2d_free_body_solve(bool on);
bool box2d_free_body_solve();

/// b2World::Solve calls on this thread: by the free-body path and by Box2D's solver.
/// Both stay 0 in a program where the replacement is not bound (see box2d_solve.cpp).
struct Box2DSolveCounts {
  long long free_body = 0;
  long long box2d = 0;
};
Box2DSolveCounts box2d_solve_counts();

}  // namespace cg
