// libFuzzer entry of one target (CROWDGAIL_FUZZ_TARGET names it): a Finding is printed and
// aborts, so libFuzzer saves the input as a crash.
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string_view>

#include "targets.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const cg::fuzz::Target* target = cg::fuzz::find_target(CROWDGAIL_FUZZ_TARGET);
  if (!target) std::abort();
  try {
    target->run(std::string_view(reinterpret_cast<const char*>(data), size));
  } catch (const cg::fuzz::Finding& f) {
    std::fprintf(stderr, "finding in target %s: %s\n", CROWDGAIL_FUZZ_TARGET, f.what());
    std::abort();
  }
  return 0;
}
