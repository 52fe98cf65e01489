// b2World::Solve for worlds where most bodies touch nothing: Box2D 2.4's discrete step minus
// the island machinery that one-body islands do not need.
//
// Box2D 2.4.1's b2World::Step calls Solve (islands: a depth-first search over touching
// contacts, then per island the velocity integration, the contact solver, the position
// integration and the position solver), then SolveTOI. A body with no touching contact is an
// island of one body with no constraints, and Solve does, for each such body: c0 = c;
// v += h invMass (gravityScale mass g + F), damping; the velocity clamp (b2_maxTranslation,
// b2_maxRotation); c += h v, a += h w; the transform from (c, a). After every island it calls
// SynchronizeFixtures for each body that was in one, in the world's body list order, and then
// FindNewContacts. Building each one-body island costs an island, a contact solver, five stack
// allocations and the DFS bookkeeping per body and substep: in a crowd whose members mostly
// walk apart, most of Box2D's time (docs/simulation.md).
//
// The replacement below integrates the bodies without a touching contact ("free" bodies)
// itself, with the same float expressions in the same order (the build disables FMA
// contraction; Debian's libbox2d is plain SSE). When some contact touches, Box2D's own Solve
// runs for the rest: the free bodies are unlinked from the body list for that call (Box2D's
// island search reaches bodies only through the list and through touching contacts, so it
// then builds exactly the islands it would have built with contacts, in the same order), and
// the SynchronizeFixtures and FindNewContacts calls that close Box2D's Solve are deferred
// (the two functions are replaced too, and do nothing while the flag is set). With the list
// restored, this function then makes those calls itself for every body that was in an island,
// in body list order, as Box2D does: the broad phase sees the same moves in the same order, so
// the dynamic tree, the pairs and the contacts come out the same. Every body, proxy, contact
// and flag that later code reads ends as Box2D's own Solve leaves it (m_islandIndex of a free
// body is 0, as a one-body island leaves it). Not mirrored: b2Profile's timings (b2Timer
// reads 0 in crowdgail, box2d_timer.cpp) and the stack allocator's high-water mark, which
// nothing reads. Worlds with joints or sleeping go to Box2D's Solve whole.
//
// How the replacements are bound: libbox2d.so calls Solve, SynchronizeFixtures and
// FindNewContacts through its PLT, so the dynamic linker binds those calls to the definitions
// here (ELF symbol interposition, as for b2Timer in box2d_timer.cpp); Box2D's own are found
// with dlsym(RTLD_NEXT). Compiled into each executable that links crowdgail_sim (an INTERFACE
// source, sim/CMakeLists.txt). Being members of b2World, b2Body and b2ContactManager, they
// may read the private members those classes open to each other.
#include "sim/box2d_solve.h"

#include <box2d/box2d.h>

#include <atomic>
#include <vector>

#include "sim/box2d_definition.h"

namespace {

std::atomic<bool> g_free_body_solve{true};
thread_local cg::Box2DSolveCounts t_counts;
/// True while Box2D's own Solve runs for the touching islands: its closing
/// SynchronizeFixtures and FindNewContacts calls are left to b2World::Solve below.
thread_local bool t_defer_broad_phase = false;
thread_local std::vector<b2Body*> t_bodies;       // the world's body list, in order
thread_local std::vector<b2Body*> t_free_bodies;  // those integrated here, in the same order

// Box2D's own member functions, called with `this` as the first argument (Itanium C++ ABI).
void box2d_solve(b2World* world, const b2TimeStep& step) {
  static const auto fn =
      cg::box2d_definition<void (*)(b2World*, const b2TimeStep&)>("_ZN7b2World5SolveERK10b2TimeStep");
  fn(world, step);
}
void box2d_synchronize_fixtures(b2Body* body) {
  static const auto fn = cg::box2d_definition<void (*)(b2Body*)>("_ZN6b2Body19SynchronizeFixturesEv");
  fn(body);
}
void box2d_find_new_contacts(b2ContactManager* manager) {
  static const auto fn = cg::box2d_definition<void (*)(b2ContactManager*)>("_ZN16b2ContactManager15FindNewContactsEv");
  fn(manager);
}

/// A contact Box2D's island search follows: enabled, touching, neither fixture a sensor.
bool solid_touching(b2Contact* c) {
  return c->IsEnabled() && c->IsTouching() && !c->GetFixtureA()->IsSensor() && !c->GetFixtureB()->IsSensor();
}

}  // namespace

namespace cg {

void set_box2d_free_body_solve(bool on) { g_free_body_solve.store(on, std::memory_order_relaxed); }
bool box2d_free_body_solve() { return g_free_body_solve.load(std::memory_order_relaxed); }
Box2DSolveCounts box2d_solve_counts() { return t_counts; }

}  // namespace cg

void b2Body::SynchronizeFixtures() {
  if (!t_defer_broad_phase) box2d_synchronize_fixtures(this);
}

void b2ContactManager::FindNewContacts() {
  if (!t_defer_broad_phase) box2d_find_new_contacts(this);
}

namespace {

/// m_islandIndex of a moving body with a touching contact, as marked at the start of a call
/// (every moving body's is set to 0 first: Box2D leaves it uninitialised in a new body and
/// writes it only in island.Add, so nothing reads the mark but this file). Box2D's island
/// search then gives each marked body its index in its island; free bodies keep 0, what a
/// one-body island leaves.
constexpr int32 kInContactIsland = -1;

}  // namespace

void b2World::Solve(const b2TimeStep& step) {
  if (!g_free_body_solve.load(std::memory_order_relaxed) || m_jointCount != 0 || m_allowSleep) {
    ++t_counts.box2d;
    box2d_solve(this, step);
    return;
  }
  // The moving bodies with a touching contact (Box2D's island flags of the contacts are
  // cleared on the way, as its Solve clears them first).
  for (b2Body* b = m_bodyList; b != nullptr; b = b->m_next)
    if (b->m_type != b2_staticBody) b->m_islandIndex = 0;
  bool touching = false;
  for (b2Contact* c = m_contactManager.m_contactList; c != nullptr; c = c->m_next) {
    c->m_flags &= ~b2Contact::e_islandFlag;
    if (!solid_touching(c)) continue;
    touching = true;
    for (b2Body* b : {c->GetFixtureA()->GetBody(), c->GetFixtureB()->GetBody()})
      if (b->m_type != b2_staticBody) b->m_islandIndex = kInContactIsland;
  }
  // The body list, and in it the free bodies; when some contact touches, the list is relinked
  // without the free bodies for Box2D's Solve.
  std::vector<b2Body*>& bodies = t_bodies;
  std::vector<b2Body*>& free_bodies = t_free_bodies;
  bodies.clear();
  free_bodies.clear();
  b2Body* last = nullptr;
  for (b2Body* b = m_bodyList; b != nullptr;) {
    b2Body* next = b->m_next;
    bodies.push_back(b);
    b->m_flags &= ~b2Body::e_islandFlag;
    if (b->m_type != b2_staticBody && b->m_islandIndex != kInContactIsland && b->IsAwake() && b->IsEnabled()) {
      free_bodies.push_back(b);
    } else if (touching) {
      b->m_prev = last;
      (last != nullptr ? last->m_next : m_bodyList) = b;
      last = b;
    }
    b = next;
  }
  if (touching) {
    // Box2D's Solve for the islands with contacts, without its closing broad-phase calls.
    ++t_counts.partial;
    if (last != nullptr) {
      last->m_next = nullptr;
    } else {
      m_bodyList = nullptr;
    }
    t_defer_broad_phase = true;
    box2d_solve(this, step);
    t_defer_broad_phase = false;
  } else {
    ++t_counts.free_body;
    m_profile.solveInit = 0.0f;
    m_profile.solveVelocity = 0.0f;
    m_profile.solvePosition = 0.0f;
  }

  // One free body as b2Island::Solve integrates a body without contact constraints (Box2D's
  // expressions, term for term), flagged as having been in an island.
  const auto integrate = [&](b2Body* b) {
    const float h = step.dt;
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
  };

  // In body list order: the list restored, each free body integrated, then every body that was
  // in an island moves its proxies (Box2D synchronizes after all islands are solved, but a
  // body's fixtures depend only on its own sweep, so the broad phase sees the same moves in
  // the same order); then the new pairs.
  std::size_t next_free = 0;
  for (std::size_t k = 0; k < bodies.size(); ++k) {
    b2Body* b = bodies[k];
    b->m_prev = k > 0 ? bodies[k - 1] : nullptr;
    b->m_next = k + 1 < bodies.size() ? bodies[k + 1] : nullptr;
    if (next_free < free_bodies.size() && free_bodies[next_free] == b) {
      ++next_free;
      integrate(b);
    }
    if ((b->m_flags & b2Body::e_islandFlag) != 0 && b->m_type != b2_staticBody) b->SynchronizeFixtures();
  }
  m_bodyList = bodies.empty() ? nullptr : bodies.front();
  m_contactManager.FindNewContacts();
}
