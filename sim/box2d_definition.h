#pragma once
// Box2D's own definition of a function that a crowdgail program replaces by ELF interposition
// (sim/box2d_solve.cpp, sim/box2d_toi.cpp): found with dlsym(RTLD_NEXT), so a replacement can
// still call the original. Member functions are called with `this` as the first argument
// (Itanium C++ ABI). For those two files only.
#include <dlfcn.h>

#include <cstdio>
#include <cstdlib>

namespace cg {

/// The definition of `mangled` that this program's replaces (Box2D's own); aborts when absent.
template <class Fn>
Fn box2d_definition(const char* mangled) {
  void* sym = dlsym(RTLD_NEXT, mangled);
  if (sym == nullptr) {
    std::fprintf(stderr, "crowdgail: Box2D's %s not found (%s)\n", mangled, dlerror());
    std::abort();
  }
  return reinterpret_cast<Fn>(sym);
}

}  // namespace cg
