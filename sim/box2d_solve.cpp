// b2World::Solve for worlds where no contact touches: Box2D 2.4's discrete step minus the
// island machinery it does not need then.
//
// Box2D 2.4.1's b2World::Step calls Solve (islands: a depth-first search over touching
// contacts, then per island the velocity integration, the contact solver, the position
// integration and the position solver), then SolveTOI. When no contact touches, every awake
// body is an island of one body with no constraints, and Solve does, for each such body in
// the world's body list order: c0 = c; v += h invMass (gravityScale mass g + F), damping;
// the velocity clamp (b2_maxTranslation, b2_maxRotation); c += h v, a += h w; the transform
// from (c, a); then SynchronizeFixtures for each of them in the same order, and
// FindNewContacts. Building each one-body island costs an island, a contact solver, five
// stack allocations and the DFS bookkeeping per body and substep: in a crowd whose members
// mostly walk apart, most of Box2D's time (docs/simulation.md). The free-body path below does
// exactly the listed steps, with the same float expressions in the same order (the build
// disables FMA contraction; Debian's libbox2d is plain SSE), so every body, proxy, contact and
// flag that later code reads ends as Box2D's own Solve leaves it. Island flags are set as
// Solve sets them; SolveTOI clears them and its TOI state before reading any. Not mirrored:
// b2Profile's timings (b2Timer reads 0 in crowdgail, box2d_timer.cpp) and the stack
// allocator's high-water mark, which nothing reads.
//
// When a contact touches, or the world has joints or lets bodies sleep, the call goes to
// Box2D's own b2World::Solve, found with dlsym(RTLD_NEXT).
//
// How the replacement is bound: libbox2d.so calls Solve through its PLT, so the dynamic
// linker binds that call to this definition (ELF symbol interposition, as for b2Timer in
// box2d_timer.cpp). Compiled into each executable that links crowdgail_sim (an INTERFACE
// source, sim/CMakeLists.txt). Being a member of b2World, it may read the private members
// that b2World, b2Body, b2Contact and b2Fixture open to b2World.
#include "sim/box2d_solve.h"

#include <dlfcn.h>

#include <box2d/box2d.h>

#include <atomic>
#include <cstdio>
#include <cstdlib>

namespace {

std::atomic<bool> g_free_body_solve{true};
thread_local cg::Box2DSolveCounts t_counts;

using SolveFn = void (*)(b2World*, const b2TimeStep&);

/// Box2D's own b2World::Solve (the next definition after this program's).
SolveFn box2d_solve() {
  static const SolveFn fn = [] {
    void* sym = dlsym(RTLD_NEXT, "_ZN7b2World5SolveERK10b2TimeStep");
    if (sym == nullptr) {
      std::fprintf(stderr, "crowdgail: Box2D's b2World::Solve not found (%s)\n", dlerror());
      std::abort();
    }
    return reinterpret_cast<SolveFn>(sym);
  }();
  return fn;
}

/// True when Box2D's Solve would build only one-body islands without constraints: no
/// enabled, touching, non-sensor contact (the contacts the island search follows).
bool no_touching_contact(b2Contact* list) {
  for (b2Contact* c = list; c != nullptr; c = c->GetNext())
    if (c->IsEnabled() && c->IsTouching() && !c->GetFixtureA()->IsSensor() && !c->GetFixtureB()->IsSensor())
      return false;
  return true;
}

}  // namespace

namespace cg {

void set_box2d_free_body_solve(bool on) { g_free_body_solve.store(on, std::memory_order_relaxed); }
bool box2d_free_body_solve() { return g_free_body_solve.load(std::memory_order_relaxed); }
Box2DSolveCounts box2d_solve_counts() { return t_counts; }

}  // namespace cg

void b2World::Solve(const b2TimeStep& step) {
  if (!g_free_body_solve.load(std::memory_order_relaxed) || m_jointCount != 0 || m_allowSleep ||
      !no_touching_contact(m_contactManager.m_contactList)) {
    ++t_counts.box2d;
    box2d_solve()(this, step);
    return;
  }
  ++t_counts.free_body;
  m_profile.solveInit = 0.0f;
  m_profile.solveVelocity = 0.0f;
  m_profile.solvePosition = 0.0f;
  for (b2Body* b = m_bodyList; b != nullptr; b = b->m_next) b->m_flags &= ~b2Body::e_islandFlag;
  for (b2Contact* c = m_contactManager.m_contactList; c != nullptr; c = c->m_next)
    c->m_flags &= ~b2Contact::e_islandFlag;

  // Each awake, enabled, non-static body is its own island: integrate it as b2Island::Solve
  // integrates a body with no contact constraints.
  const float h = step.dt;
  for (b2Body* b = m_bodyList; b != nullptr; b = b->m_next) {
    if (!b->IsAwake() || !b->IsEnabled() || b->m_type == b2_staticBody) continue;
    b->m_flags |= b2Body::e_islandFlag;
    b2Vec2 c = b->m_sweep.c;
    float a = b->m_sweep.a;
    b2Vec2 v = b->m_linearVelocity;
    float w = b->m_angularVelocity;
    b->m_sweep.c0 = b->m_sweep.c;
    b->m_sweep.a0 = b->m_sweep.a;
    if (b->m_type == b2_dynamicBody) {
      // Velocity: gravity, force and damping (Box2D's expressions, term for term).
      v += h * b->m_invMass * (b->m_gravityScale * b->m_mass * m_gravity + b->m_force);
      w += h * b->m_invI * b->m_torque;
      v *= 1.0f / (1.0f + h * b->m_linearDamping);
      w *= 1.0f / (1.0f + h * b->m_angularDamping);
    }
    // Position, with Box2D's clamp on large moves.
    const b2Vec2 translation = h * v;
    if (b2Dot(translation, translation) > b2_maxTranslationSquared) {
      const float ratio = b2_maxTranslation / translation.Length();
      v *= ratio;
    }
    const float rotation = h * w;
    if (rotation * rotation > b2_maxRotationSquared) {
      const float ratio = b2_maxRotation / b2Abs(rotation);
      w *= ratio;
    }
    c += h * v;
    a += h * w;
    b->m_sweep.c = c;
    b->m_sweep.a = a;
    b->m_linearVelocity = v;
    b->m_angularVelocity = w;
    b->SynchronizeTransform();
  }

  // Broad phase: the moved proxies, in body list order, then the new pairs.
  for (b2Body* b = m_bodyList; b != nullptr; b = b->m_next)
    if ((b->m_flags & b2Body::e_islandFlag) != 0 && b->m_type != b2_staticBody) b->SynchronizeFixtures();
  m_contactManager.FindNewContacts();
}
