#pragma once
// The fuzz targets of tests/fuzz (docs/reliability.md): one per reader of outside bytes. Each
// feeds its bytes to the reader and checks what the reader promises: a value that passes the
// reader's own validation, or an InputError whose message starts with the file name. Anything
// else is a Finding (thrown, so the libFuzzer driver can abort and the regression suite can
// fail the test with the input's name); crashes, leaks, UB and hangs are the sanitizers' and
// libFuzzer's to report.
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace cg::fuzz {

/// A reader broke its promise on an input.
struct Finding : std::logic_error {
  using std::logic_error::logic_error;
};

struct Target {
  const char* name;  ///< also the folder of its corpus: tests/fuzz/corpus/NAME/
  void (*run)(std::string_view bytes);
};

/// Every target: scene, config, trajectory, eth_ucy, checkpoint, chart, plan, done.
const std::vector<Target>& targets();
/// The target called `name`; nullptr if none.
const Target* find_target(std::string_view name);

}  // namespace cg::fuzz
