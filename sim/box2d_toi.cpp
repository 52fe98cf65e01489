// b2World::SolveTOI with b2TimeOfImpact called only where a contact's two circles can touch.
//
// Box2D 2.4.1's SolveTOI (continuous collision; every agent is a bullet, sim/world.cpp) resets
// every contact's cached time of impact, then repeats until no event is left: walk the contact
// list in order, computing the time of impact alpha in [0, 1] of each contact whose cached one is
// invalid (b2TimeOfImpact on the two sweeps) and keeping the first contact of least alpha;
// advance its two bodies there, solve that small island (b2Island::SolveTOI), invalidate the
// cached alphas of the island's dynamic bodies' contacts and let the broad phase add new pairs.
// Events are rare in a crowd (0.63 per substep at 5,000 agents, 0.075 at 50,000: counted,
// docs/simulation.md "Issue 16, session 18"), so the cost is the first walk: b2TimeOfImpact for
// every contact (pairs whose fat boxes overlap), although most contacts' circles stay well apart.
//
// The replacement does Box2D's walk term for term, with two changes that leave every bit of the
// bodies and contacts as Box2D's: the contacts' reset is folded into the first walk (a contact's
// reset and its time of impact read nothing of another contact), and a pair of circles whose
// centres stay apart by more than Box2D's touching distance throughout the substep gets alpha 1
// without the call (`apart_throughout`: what b2TimeOfImpact would answer). Each event is Box2D's
// own code: its SolveTOI is called with the contact list cut down to the chosen contact (cached
// alpha set, as the walk leaves it) and sub-stepping on, so that it handles that one event and
// returns; its island search follows the bodies' contact edges, not the list, so the island, its
// solve, the invalidation and the broad-phase update are Box2D's. The list is then put back, the
// contacts the broad phase added at its head, where Box2D leaves them. (b2Island is not among
// libbox2d's exported symbols, hence the call.) tests/test_box2d_solve.cpp runs every shipped
// scene, crowds, a crush and stampedes both ways and compares every bit. Bound like
// box2d_solve.cpp's Solve (ELF interposition; Box2D's own definition found with
// dlsym(RTLD_NEXT)); a member of b2World, it reads the private members b2Body and b2Contact open
// to b2World. A world with sub-stepping on goes to Box2D's SolveTOI whole.
#include <box2d/b2_time_of_impact.h>
#include <box2d/box2d.h>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <cstdlib>

#include "sim/box2d_definition.h"
#include "sim/box2d_solve.h"

namespace {

std::atomic<bool> g_toi_search{true};
thread_local cg::Box2DToiCounts t_toi_counts;

void box2d_solve_toi(b2World* world, const b2TimeStep& step) {
  static const auto fn =
      cg::box2d_definition<void (*)(b2World*, const b2TimeStep&)>("_ZN7b2World8SolveTOIERK10b2TimeStep");
  fn(world, step);
}

/// True when b2TimeOfImpact of these two bodies' sweeps can only answer "not touching", so its
/// alpha is 1 without calling it: two circles centred on their bodies' centres of mass, neither
/// rotating during the step, whose centres (moving linearly from c0 to c, as b2Sweep
/// interpolates them) stay farther apart than Box2D's touching distance (target + tolerance:
/// rA + rB - 3 linear slop + linear slop / 4) by 1 mm or more throughout. b2TimeOfImpact reports
/// touching only where the distance it computes between the centres falls below that distance,
/// and its float arithmetic is off by micrometres here, not a millimetre. Only its call
/// statistics (b2_toiCalls and the like, which nothing reads) then differ.
bool apart_throughout(const b2Sweep& wA, const b2Shape* sA, const b2Sweep& wB, const b2Shape* sB) {
  if (sA->GetType() != b2Shape::e_circle || sB->GetType() != b2Shape::e_circle) return false;
  const auto* cA = static_cast<const b2CircleShape*>(sA);
  const auto* cB = static_cast<const b2CircleShape*>(sB);
  const auto centred = [](const b2CircleShape* s, const b2Sweep& w) {
    return s->m_p.x == 0.0f && s->m_p.y == 0.0f && w.localCenter.x == 0.0f && w.localCenter.y == 0.0f && w.a0 == w.a;
  };
  if (!centred(cA, wA) || !centred(cB, wB)) return false;
  // Relative centre d(s) = d0 + s e, s in [0, 1] (m, double).
  const double d0x = double(wB.c0.x) - wA.c0.x, d0y = double(wB.c0.y) - wA.c0.y;
  const double ex = (double(wB.c.x) - wB.c0.x) - (double(wA.c.x) - wA.c0.x);
  const double ey = (double(wB.c.y) - wB.c0.y) - (double(wA.c.y) - wA.c0.y);
  const double ee = ex * ex + ey * ey;
  const double s = ee > 0.0 ? std::clamp(-(d0x * ex + d0y * ey) / ee, 0.0, 1.0) : 0.0;
  const double cx = d0x + s * ex, cy = d0y + s * ey;  // the closest approach of the centres
  const double touching =
      std::max(double(b2_linearSlop), double(cA->m_radius) + cB->m_radius - 3.0 * b2_linearSlop) + 0.25 * b2_linearSlop;
  const double limit = touching + 1e-3;
  return cx * cx + cy * cy > limit * limit;
}

}  // namespace

namespace cg {

void set_box2d_toi_search(bool on) { g_toi_search.store(on, std::memory_order_relaxed); }
bool box2d_toi_search() { return g_toi_search.load(std::memory_order_relaxed); }
Box2DToiCounts box2d_toi_counts() { return t_toi_counts; }

}  // namespace cg

void b2World::SolveTOI(const b2TimeStep& step) {
  if (!g_toi_search.load(std::memory_order_relaxed) || m_subStepping || !m_stepComplete) {
    ++t_toi_counts.box2d;
    box2d_solve_toi(this, step);
    return;
  }
  ++t_toi_counts.searched;
  // Box2D's reset at the start of a step (its contacts' part is done by the first walk).
  for (b2Body* b = m_bodyList; b; b = b->m_next) {
    b->m_flags &= ~b2Body::e_islandFlag;
    b->m_sweep.alpha0 = 0.0f;
  }
  // One contact as Box2D's search loop treats it, term for term: its time of impact alpha in
  // [0, 1], computed and cached when not cached; 1 when the loop would skip it.
  const auto toi_of = [](b2Contact* c) -> float {
    if (!c->IsEnabled() || c->m_toiCount > b2_maxSubSteps) return 1.0f;
    if (c->m_flags & b2Contact::e_toiFlag) return c->m_toi;
    b2Fixture* fA = c->GetFixtureA();
    b2Fixture* fB = c->GetFixtureB();
    if (fA->IsSensor() || fB->IsSensor()) return 1.0f;
    b2Body* bA = fA->GetBody();
    b2Body* bB = fB->GetBody();
    const b2BodyType typeA = bA->m_type, typeB = bB->m_type;
    const bool activeA = bA->IsAwake() && typeA != b2_staticBody;
    const bool activeB = bB->IsAwake() && typeB != b2_staticBody;
    if (!activeA && !activeB) return 1.0f;
    const bool collideA = bA->IsBullet() || typeA != b2_dynamicBody;
    const bool collideB = bB->IsBullet() || typeB != b2_dynamicBody;
    if (!collideA && !collideB) return 1.0f;
    // Both sweeps on one time interval, then the time of impact in [alpha0, 1].
    float alpha0 = bA->m_sweep.alpha0;
    if (bA->m_sweep.alpha0 < bB->m_sweep.alpha0) {
      alpha0 = bB->m_sweep.alpha0;
      bA->m_sweep.Advance(alpha0);
    } else if (bB->m_sweep.alpha0 < bA->m_sweep.alpha0) {
      alpha0 = bA->m_sweep.alpha0;
      bB->m_sweep.Advance(alpha0);
    }
    if (apart_throughout(bA->m_sweep, fA->GetShape(), bB->m_sweep, fB->GetShape())) {
      ++t_toi_counts.skipped;
      c->m_toi = 1.0f;
      c->m_flags |= b2Contact::e_toiFlag;
      return 1.0f;
    }
    b2TOIInput input;
    input.proxyA.Set(fA->GetShape(), c->GetChildIndexA());
    input.proxyB.Set(fB->GetShape(), c->GetChildIndexB());
    input.sweepA = bA->m_sweep;
    input.sweepB = bB->m_sweep;
    input.tMax = 1.0f;
    b2TOIOutput output;
    b2TimeOfImpact(&output, &input);
    const float beta = output.t;
    const float alpha = output.state == b2TOIOutput::e_touching ? b2Min(alpha0 + (1.0f - alpha0) * beta, 1.0f) : 1.0f;
    c->m_toi = alpha;
    c->m_flags |= b2Contact::e_toiFlag;
    return alpha;
  };
  bool first = true;
  for (;;) {
    b2Contact* minContact = nullptr;
    float minAlpha = 1.0f;
    for (b2Contact* c = m_contactManager.m_contactList; c; c = c->m_next) {
      if (first) {
        c->m_flags &= ~(b2Contact::e_toiFlag | b2Contact::e_islandFlag);
        c->m_toiCount = 0;
        c->m_toi = 1.0f;
      }
      const float alpha = toi_of(c);
      if (alpha < minAlpha) {
        minContact = c;
        minAlpha = alpha;
      }
    }
    first = false;
    if (minContact == nullptr || 1.0f - 10.0f * b2_epsilon < minAlpha) break;
    ++t_toi_counts.events;
    // Box2D's SolveTOI for this one event: the list cut to the chosen contact, sub-stepping on.
    b2Contact* const old_head = m_contactManager.m_contactList;
    b2Contact* const prev = minContact->m_prev;
    b2Contact* const next = minContact->m_next;
    minContact->m_prev = nullptr;
    minContact->m_next = nullptr;
    m_contactManager.m_contactList = minContact;
    const int32 toi_count = minContact->m_toiCount;
    m_subStepping = true;
    m_stepComplete = false;
    box2d_solve_toi(this, step);
    m_subStepping = false;
    if (minContact->m_toiCount != toi_count + 1) {  // Box2D did not take the event chosen here
      std::fprintf(stderr, "crowdgail: b2World::SolveTOI's search and Box2D's disagree (sim/box2d_toi.cpp)\n");
      std::abort();
    }
    if (!minContact->IsEnabled()) ++t_toi_counts.not_solid;
    // The list put back: new contacts (pushed at the head, ahead of the chosen one) first,
    // then the old list with the chosen contact where it was.
    b2Contact* const new_head = m_contactManager.m_contactList;
    b2Contact* last_new = nullptr;
    for (b2Contact* c = new_head; c != minContact; c = c->m_next) {
      last_new = c;
      ++t_toi_counts.added;
    }
    minContact->m_prev = prev;
    minContact->m_next = next;
    if (last_new != nullptr) {  // (when the chosen contact was the old head, this relinks it too)
      last_new->m_next = old_head;
      old_head->m_prev = last_new;
    }
    m_contactManager.m_contactList = last_new != nullptr ? new_head : old_head;
  }
  m_stepComplete = true;
}
