#pragma once
// One private scratch folder per test process, TMPDIR/crowdgail_test_PID/ (TMPDIR or /tmp):
// two suites running at once on one machine (two worktrees, two CI jobs) never share a folder.
// The folder is removed when the process that made it exits normally (a forked child's exit
// leaves it alone); CROWDGAIL_KEEP_TEST_DIRS=1 keeps it for a look after a failure.
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <string>

namespace cg::test {

/// The process's scratch folder, made on first use.
inline const std::filesystem::path& scratch_root() {
  struct Root {
    std::filesystem::path path =
        std::filesystem::temp_directory_path() / ("crowdgail_test_" + std::to_string(::getpid()));
    pid_t owner = ::getpid();
    Root() {
      std::filesystem::remove_all(path);  // a dead process of the same pid may have left it
      std::filesystem::create_directories(path);
    }
    ~Root() {
      const char* keep = std::getenv("CROWDGAIL_KEEP_TEST_DIRS");
      std::error_code ec;
      if (::getpid() == owner && !(keep && std::string(keep) == "1")) std::filesystem::remove_all(path, ec);
    }
  };
  static const Root root;
  return root.path;
}

/// scratch_root()/NAME, for a file or a folder the test makes itself (nothing is created).
inline std::filesystem::path scratch_path(const std::string& name) { return scratch_root() / name; }

/// An empty folder scratch_root()/NAME (emptied if a previous test case left it).
inline std::filesystem::path fresh_dir(const std::string& name) {
  const std::filesystem::path d = scratch_path(name);
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}

}  // namespace cg::test
