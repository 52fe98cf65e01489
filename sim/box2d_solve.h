#pragma once
// Box2D's discrete solver without one-body islands (sim/box2d_solve.cpp, docs/simulation.md
// "Free bodies"). Every crowdgail program replaces b2World::Solve: when the world has no joints
// and no sleeping, each moving body without a touching contact (Box2D's contact list holds
// only pairs whose fat AABBs overlap) is an island of its own, and the replacement integrates
// those directly, with Box2D's own arithmetic; the islands with touching contacts, if any,
// still go to Box2D's solver. The results are the same bit for bit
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

}  // namespace cg
