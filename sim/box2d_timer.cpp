// Box2D 2.4 times every b2World::Step, island solve and time-of-impact search with b2Timer
// (gettimeofday) for its b2Profile and TOI statistics, about ten clock reads per step;
// nothing in the simulation depends on them and crowdgail never reads them. Measured with
// perf on bench/sim orca_6, the clock reads were 45% of a 6-agent step on this machine
// (docs/simulation.md). These definitions replace Box2D's b2Timer members in every
// crowdgail program: libbox2d.so calls them through its PLT, so the dynamic linker binds
// those calls to the program's own definitions (ELF symbol interposition). The timers then
// read 0 ms; every body, contact and trajectory is unchanged, bit for bit.
//
// Compiled into each executable that links crowdgail_sim (an INTERFACE source of the
// library, sim/CMakeLists.txt): an archive member nobody references would not be linked.
#include <box2d/b2_timer.h>

b2Timer::b2Timer() : m_start_sec(0), m_start_usec(0) {}
void b2Timer::Reset() {}
float b2Timer::GetMilliseconds() const { return 0.0f; }
