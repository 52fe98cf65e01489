// Crash safety of `crowdgail train` (docs/reliability.md): a run killed with SIGKILL at random
// moments and resumed each time with the same command plus --resume ends with the model an
// uninterrupted run writes, byte for byte; between kills every output file is absent or
// complete; --resume before the first checkpoint starts from the beginning and says so.
#include <doctest/doctest.h>

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "cli_util.h"
#include "learning/config.h"
#include "learning/nn/checkpoint.h"
#include "sim/trajectory.h"
#include "sim/util/errors.h"

namespace fs = std::filesystem;
using cg::test::run_cli;
using cg::test::slurp;

namespace {

fs::path fresh_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("crowdgail_test_crash_" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

/// A small memorygail run: 12 iterations of 128 steps, a checkpoint after each.
std::string train_args(const fs::path& dir, const fs::path& out) {
  std::ofstream(dir / "tiny.toml") << "[train]\nsteps_per_iter = 128\ncheckpoint_every = 1\n"
                                      "[network]\npolicy_hidden = [8]\nlstm_hidden = 8\ndisc_hidden = [8]\n"
                                      "[bc]\nepochs = 2\n";
  return "train --algo memorygail --scene " + std::string(CROWDGAIL_SCENES_DIR) + "/circle_crossing.toml --demos " +
         std::string(CROWDGAIL_TESTS_DIR) + "/data/learn/tiny_demos.csv --config " + (dir / "tiny.toml").string() +
         " --steps 1536 --threads 2 --quiet --out " + out.string();
}

/// Starts `crowdgail ARGS` (split on spaces), output to /dev/null; returns its pid.
pid_t spawn(const std::string& args) {
  std::vector<std::string> words{CROWDGAIL_BIN};
  for (std::size_t from = 0; from < args.size();) {
    std::size_t to = args.find(' ', from);
    if (to == std::string::npos) to = args.size();
    if (to > from) words.push_back(args.substr(from, to - from));
    from = to + 1;
  }
  const pid_t pid = ::fork();
  if (pid == 0) {
    const int null = ::open("/dev/null", O_WRONLY);
    ::dup2(null, 1);
    ::dup2(null, 2);
    std::vector<char*> argv;
    for (auto& w : words) argv.push_back(w.data());
    argv.push_back(nullptr);
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  return pid;
}

/// Every output of a model folder is absent or whole: checkpoints pass their checksum, the
/// config and the log parse.
void check_outputs_whole(const fs::path& out) {
  for (const char* f : {"model.ckpt", "state.ckpt"})
    if (fs::exists(out / f)) CHECK_NOTHROW(cg::nn::load_checkpoint((out / f).string()));
  if (fs::exists(out / "config.toml")) {
    cg::learn::TrainConfig cfg = cg::learn::default_config(cg::learn::Algo::MemoryGail);
    CHECK_NOTHROW(cg::learn::apply_config_file((out / "config.toml").string(), cfg));
  }
  if (fs::exists(out / "train_log.csv")) {
    const std::string log = slurp(out / "train_log.csv");
    CHECK((log.empty() || log.back() == '\n'));
  }
}

}  // namespace

TEST_CASE("--resume on a folder with no checkpoint trains from the start and says so") {
  const fs::path dir = fresh_dir("no_checkpoint");
  const std::string args = train_args(dir, dir / "whole");
  REQUIRE(run_cli(args) == 0);
  // Killed before its first checkpoint: the config is written, nothing else.
  const std::string log = (dir / "log.txt").string();
  fs::create_directories(dir / "early");
  fs::copy_file(dir / "whole" / "config.toml", dir / "early" / "config.toml");
  REQUIRE(run_cli(train_args(dir, dir / "early") + " --resume", log) == 0);
  CHECK(slurp(log).find((dir / "early").string() + " has no checkpoint yet (the run stopped before its first); "
                                                   "training from the start") != std::string::npos);
  CHECK(slurp(dir / "early" / "model.ckpt") == slurp(dir / "whole" / "model.ckpt"));
  fs::remove_all(dir);
}

TEST_CASE("train killed with SIGKILL at random moments resumes to the uninterrupted model, byte for byte") {
  const fs::path dir = fresh_dir("sigkill");
  const auto t0 = std::chrono::steady_clock::now();
  REQUIRE(run_cli(train_args(dir, dir / "whole")) == 0);
  const double whole_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const std::string expected = slurp(dir / "whole" / "model.ckpt");
  REQUIRE(!expected.empty());

  std::mt19937 rng(15);
  std::uniform_real_distribution<double> moment(0.02 * whole_s, 0.6 * whole_s);
  int total_kills = 0;
  for (int round = 0; round < 3; ++round) {
    const fs::path out = dir / ("killed" + std::to_string(round));
    int kills = 0, rc = -1;
    while (rc != 0) {
      const bool resume = fs::exists(out / "config.toml");
      const pid_t pid = spawn(train_args(dir, out) + (resume ? " --resume" : ""));
      REQUIRE(pid > 0);
      int status = 0;
      const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(moment(rng));
      while (::waitpid(pid, &status, WNOHANG) == 0) {
        if (kills < 6 && std::chrono::steady_clock::now() >= deadline) {
          ::kill(pid, SIGKILL);
          ::waitpid(pid, &status, 0);
          break;
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
      }
      if (WIFSIGNALED(status)) {
        ++kills;
        check_outputs_whole(out);
        continue;
      }
      rc = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
      REQUIRE(rc == 0);
    }
    CHECK(slurp(out / "model.ckpt") == expected);
    total_kills += kills;
  }
  MESSAGE("kills survived: " << total_kills << " in 3 runs (uninterrupted run " << whole_s << " s)");
  CHECK(total_kills >= 6);
  fs::remove_all(dir);
}
