// Crash safety of `crowdgail train` and `crowdgail reproduce` (docs/reliability.md): a run
// killed with SIGKILL at random moments and resumed each time with the same command (plus
// --resume for train) ends with the model and tables an uninterrupted run writes, byte for
// byte (wall-clock fields aside); between kills every output file is absent or
// complete (the killed reproduce runs use 2 threads, the uninterrupted one 1: the same bytes
// for either thread count); --resume before the first checkpoint starts from the beginning and says so;
// Ctrl-C ends train and reproduce with exit status 130.
#include <doctest/doctest.h>

#include <fcntl.h>
#include <signal.h>
#include <sys/mount.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <random>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "cli_util.h"
#include "learning/config.h"
#include "learning/nn/checkpoint.h"
#include "sim/trajectory.h"
#include "sim/util/errors.h"
#include "temp_dir.h"

namespace fs = std::filesystem;
using cg::test::fresh_dir;
using cg::test::run_cli;
using cg::test::slurp;

namespace {

/// A small memorygail run: 12 iterations of 128 steps, a checkpoint after each.
std::string train_args(const fs::path& dir, const fs::path& out) {
  std::ofstream(dir / "tiny.toml") << "[train]\nsteps_per_iter = 128\ncheckpoint_every = 1\n"
                                      "[network]\npolicy_hidden = [8]\nlstm_hidden = 8\ndisc_hidden = [8]\n"
                                      "[bc]\nepochs = 2\n";
  return "train --algo memorygail --scene " + std::string(CROWDGAIL_SCENES_DIR) + "/circle_crossing.toml --demos " +
         std::string(CROWDGAIL_TESTS_DIR) + "/data/learn/tiny_demos.csv --config " + (dir / "tiny.toml").string() +
         " --steps 1536 --threads 2 --quiet --out " + out.string();
}

/// Starts `crowdgail ARGS` (split on spaces), stdout and stderr to `log`; returns its pid.
/// With `max_file_bytes`, no file it writes may grow past that (RLIMIT_FSIZE, SIGXFSZ
/// ignored, so the write fails with EFBIG as on a full disk).
pid_t spawn(const std::string& args, const std::string& log = "/dev/null", rlim_t max_file_bytes = RLIM_INFINITY) {
  std::vector<std::string> words{CROWDGAIL_BIN};
  for (std::size_t from = 0; from < args.size();) {
    std::size_t to = args.find(' ', from);
    if (to == std::string::npos) to = args.size();
    if (to > from) words.push_back(args.substr(from, to - from));
    from = to + 1;
  }
  const pid_t pid = ::fork();
  if (pid == 0) {
    const int out = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    ::dup2(out, 1);
    ::dup2(out, 2);
    if (max_file_bytes != RLIM_INFINITY) {
      const rlimit limit{max_file_bytes, max_file_bytes};
      ::setrlimit(RLIMIT_FSIZE, &limit);
      ::signal(SIGXFSZ, SIG_IGN);
    }
    std::vector<char*> argv;
    for (auto& w : words) argv.push_back(w.data());
    argv.push_back(nullptr);
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  return pid;
}

/// Waits for `pid`; its exit status, -1 when a signal ended it.
int wait_exit(pid_t pid) {
  int status = 0;
  ::waitpid(pid, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

/// Runs `crowdgail args()` until it exits 0, killing it with SIGKILL at a moment drawn from
/// `moment` (seconds after its start) at most `max_kills` times, and calling `after_kill`
/// after each kill. Returns the number of kills.
int run_with_kills(const std::function<std::string()>& args, std::uniform_real_distribution<double>& moment,
                   std::mt19937& rng, int max_kills, const std::function<void()>& after_kill) {
  for (int kills = 0;;) {
    const pid_t pid = spawn(args());
    REQUIRE(pid > 0);
    int status = 0;
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(moment(rng));
    while (::waitpid(pid, &status, WNOHANG) == 0) {
      if (kills < max_kills && std::chrono::steady_clock::now() >= deadline) {
        ::kill(pid, SIGKILL);
        ::waitpid(pid, &status, 0);
        break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    if (WIFSIGNALED(status)) {
      ++kills;
      after_kill();
      continue;
    }
    REQUIRE((WIFEXITED(status) ? WEXITSTATUS(status) : -1) == 0);
    return kills;
  }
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

/// Every file of a reproduce folder is absent or whole: checkpoints pass their checksum,
/// JSON parses, trajectory CSVs read, PNGs end with their IEND chunk, text ends with a
/// newline. A killed write's temporary (NAME.tmp.PID) and the lock file are not outputs.
void check_folder_whole(const fs::path& dir) {
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (!e.is_regular_file()) continue;
    const fs::path& p = e.path();
    const std::string name = p.filename().string(), ext = p.extension().string();
    if (name.find(".tmp.") != std::string::npos || name == ".lock") continue;
    const std::string text = slurp(p);
    CAPTURE(p);
    if (ext == ".ckpt") {
      CHECK_NOTHROW(cg::nn::load_checkpoint(p.string()));
    } else if (ext == ".json") {
      CHECK_FALSE(nlohmann::json::parse(text, nullptr, false).is_discarded());
    } else if (ext == ".png") {
      static const std::string iend("\0\0\0\0IEND\xae\x42\x60\x82", 12);
      CHECK((text.size() > 12 && text.compare(text.size() - 12, 12, iend) == 0));
    } else {
      CHECK((!text.empty() && text.back() == '\n'));
      if (name == "train.csv" || name == "test.csv" || name.ends_with("_rollout.csv"))
        CHECK_NOTHROW(cg::read_trajectory_csv(p.string()));
    }
  }
}

/// A reproduce folder's files by relative path, wall-clock fields aside: JSON without its
/// time keys and done.json's "resumed" (and plan.json without the thread count it records), CSVs without their wall_s, steps_per_s and ped_traj_per_s columns.
/// timings.json, report.md (stage times, ran or reused), state.ckpt (its wall-time counter)
/// and the lock file are left out.
std::map<std::string, std::string> outputs_without_times(const fs::path& dir) {
  std::map<std::string, std::string> out;
  const std::regex time_key("wall|seconds|timing|per_s|elapsed|resumed");
  const std::function<void(nlohmann::json&)> drop = [&](nlohmann::json& j) {
    if (j.is_object()) {
      for (auto it = j.begin(); it != j.end();) it = std::regex_search(it.key(), time_key) ? j.erase(it) : ++it;
      for (auto& [k, v] : j.items()) drop(v);
    } else if (j.is_array()) {
      for (auto& v : j) drop(v);
    }
  };
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (!e.is_regular_file()) continue;
    const std::string rel = fs::relative(e.path(), dir).string(), name = e.path().filename().string();
    if (name == "timings.json" || name == "report.md" || name == "state.ckpt" || name == ".lock") continue;
    std::string text = slurp(e.path());
    if (e.path().extension() == ".json") {
      nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
      drop(j);
      if (name == "plan.json" && j.is_object()) j.erase("threads");  // the setting, compared across 1 and 2
      text = j.dump(1);
    } else if (e.path().extension() == ".csv" && text.substr(0, text.find('\n')).find("wall_s") != std::string::npos) {
      std::istringstream in(text);
      std::string line, kept;
      std::vector<bool> keep;
      while (std::getline(in, line)) {
        std::istringstream cells(line);
        std::string cell;
        for (std::size_t c = 0; std::getline(cells, cell, ','); ++c) {
          if (keep.size() <= c) keep.push_back(cell != "wall_s" && cell != "steps_per_s" && cell != "ped_traj_per_s");
          if (keep[c]) kept += cell + ",";
        }
        kept += "\n";
      }
      text = kept;
    }
    out[rel] = text;
  }
  return out;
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

TEST_CASE("a log ahead of its checkpoint (killed between the two writes): --resume drops those rows and reruns them") {
  const fs::path dir = fresh_dir("log_ahead");
  const std::string whole_args = train_args(dir, dir / "whole");
  REQUIRE(run_cli(whole_args) == 0);  // 12 iterations
  // The checkpoint of iteration 6 beside the log of all 12, as a kill after the log's write
  // and before the checkpoint's leaves them.
  std::string half_args = train_args(dir, dir / "ahead");
  half_args.replace(half_args.find("--steps 1536"), 12, "--steps 768 ");
  REQUIRE(run_cli(half_args) == 0);
  fs::copy_file(dir / "whole" / "train_log.csv", dir / "ahead" / "train_log.csv", fs::copy_options::overwrite_existing);
  REQUIRE(run_cli(train_args(dir, dir / "ahead") + " --resume") == 0);
  CHECK(slurp(dir / "ahead" / "model.ckpt") == slurp(dir / "whole" / "model.ckpt"));
  const auto log = [&](const char* run) { return outputs_without_times(dir / run).at("train_log.csv"); };
  CHECK(log("ahead") == log("whole"));  // 12 rows, iterations 7-12 once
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
  // At least 3 runs; more (up to 8) while fewer than 6 kills landed before a run's end, which
  // happens when the machine's load makes the uninterrupted run's time a poor guide.
  int total_kills = 0, rounds = 0;
  for (; rounds < 8 && (rounds < 3 || total_kills < 6); ++rounds) {
    const fs::path out = dir / ("killed" + std::to_string(rounds));
    const auto args = [&] { return train_args(dir, out) + (fs::exists(out / "config.toml") ? " --resume" : ""); };
    total_kills += run_with_kills(args, moment, rng, 6, [&] { check_outputs_whole(out); });
    CHECK(slurp(out / "model.ckpt") == expected);
  }
  MESSAGE("kills survived: " << total_kills << " in " << rounds << " runs (uninterrupted run " << whole_s << " s)");
  CHECK(total_kills >= 6);
  fs::remove_all(dir);
}

TEST_CASE("Ctrl-C (SIGINT) stops train and reproduce with exit status 130, their files whole") {
  const fs::path dir = fresh_dir("sigint");
  // Sends SIGINT once `marker` exists (written inside the command's SIGINT scope), then
  // waits for the command's end; returns its exit status (-1 if a signal ended it).
  auto interrupt = [](pid_t pid, const fs::path& marker) {
    int status = 0;
    while (::waitpid(pid, &status, WNOHANG) == 0) {
      if (fs::exists(marker)) {
        ::kill(pid, SIGINT);
        ::waitpid(pid, &status, 0);
        break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  };
  // Ten times the harness's budget, so the interrupt comes long before the end.
  std::string args = train_args(dir, dir / "train");
  args.replace(args.find("--steps 1536"), 12, "--steps 15360");
  CHECK(interrupt(spawn(args), dir / "train" / "config.toml") == 130);
  check_outputs_whole(dir / "train");
  const fs::path out = dir / "reproduce";
  CHECK(interrupt(
            spawn("reproduce --out " + out.string() + " --quick --budget-scale 0.001 --no-eth-ucy --threads 2 --quiet"),
            out / "plan.json") == 130);
  fs::remove_all(dir);
}

TEST_CASE("reproduce --quick killed with SIGKILL at random moments resumes to the uninterrupted tables") {
  const fs::path dir = fresh_dir("reproduce_sigkill");
  // The uninterrupted run uses 1 thread and the killed runs 2, so the comparison below also
  // holds every model, evaluation and table to the same bytes for 1 and 2 threads (one tiny
  // reproduce run fewer than checking the two properties apart).
  const std::string flags = " --quick --budget-scale 0.001 --no-eth-ucy --quiet";
  const auto t0 = std::chrono::steady_clock::now();
  REQUIRE(run_cli("reproduce --out " + (dir / "whole").string() + flags + " --threads 1") == 0);
  const double whole_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const auto expected = outputs_without_times(dir / "whole");
  REQUIRE(expected.count("table1.csv") == 1);

  // Each rerun reuses the stages finished before its kill; after the last kill the run ends.
  std::mt19937 rng(1515);
  std::uniform_real_distribution<double> moment(0.02 * whole_s, 0.2 * whole_s);
  const fs::path out = dir / "killed";
  const int kills = run_with_kills([&] { return "reproduce --out " + out.string() + flags + " --threads 2"; }, moment, rng,
                                   cg::test::kSanitized ? 4 : 12, [&] { check_folder_whole(out); });
  const auto got = outputs_without_times(out);
  for (const auto& [file, bytes] : expected) {
    const std::string& f = file;  // clang 14 cannot capture a structured binding
    CAPTURE(f);
    REQUIRE(got.count(f) == 1);
    CHECK(got.at(f) == bytes);
  }
  CHECK(got.size() == expected.size());
  // 4 baselines + 6 variants + MemoryGAIL and straight line --joint + 2 Social-GAN rows: 3 eval files each
  CHECK(std::count_if(expected.begin(), expected.end(), [](const auto& kv) { return kv.first.starts_with("eval/"); }) ==
        14 * 3);
  for (const char* algo : {"gail-trpo", "gail-ppo", "gail-ppo-padding", "memorygail", "crowdgail", "bc", "social_gan"})
    CHECK(expected.count(std::string("models/") + algo + "/seed_1/model.ckpt") == 1);
  for (const auto& e : fs::recursive_directory_iterator(out))  // the last run removed the killed runs' temporaries
    CHECK(e.path().filename().string().find(".tmp.") == std::string::npos);
  MESSAGE("reproduce kills survived: " << kills << " (uninterrupted run " << whole_s << " s)");
  CHECK(kills >= (cg::test::kSanitized ? 2 : 4));  // fewer when a loaded machine lets stages finish first
  fs::remove_all(dir);
}

TEST_CASE("a full disk: train stops with an error naming the file and the reason, the previous files intact") {
  // A 1 MiB tmpfs when this process may mount one (root), else a per-file size limit
  // (ulimit -f): the write fails with ENOSPC or EFBIG alike.
  const fs::path dir = fresh_dir("full_disk");
  const fs::path disk = dir / "disk";
  fs::create_directories(disk);
  const bool tmpfs = ::mount("tmpfs", disk.c_str(), "tmpfs", 0, "size=1m") == 0;
  const std::string reason = tmpfs ? "No space left on device" : "File too large";
  const fs::path out = disk / "model";
  REQUIRE(run_cli(train_args(dir, out)) == 0);
  std::map<std::string, std::string> before;
  for (const auto& e : fs::directory_iterator(out)) before[e.path().filename().string()] = slurp(e.path());
  REQUIRE(before.count("model.ckpt") == 1);
  if (tmpfs) {  // fill the disk to its last byte
    std::ofstream filler(disk / "filler", std::ios::binary);
    const std::string block(4096, 'x');
    while (filler.write(block.data(), static_cast<std::streamsize>(block.size()))) {}
  }
  // A new run over the folder (another seed) cannot write even its config.toml.
  const std::string log = (dir / "log.txt").string();
  const std::string again = train_args(dir, out) + " --seed 2";
  CHECK(wait_exit(spawn(again, log, tmpfs ? RLIM_INFINITY : 0)) == 1);
  const std::string message = slurp(log);
  CAPTURE(message);
  CHECK(message.find((out / "config.toml").string() + ": write failed: " + reason) != std::string::npos);
  std::map<std::string, std::string> after;
  for (const auto& e : fs::directory_iterator(out)) after[e.path().filename().string()] = slurp(e.path());
  CHECK(after == before);  // nothing changed, no temporary left
  // Room for the small files but not the checkpoints: the run stops at its first
  // checkpoint, and every file is the complete old one or a complete new one.
  if (tmpfs) fs::resize_file(disk / "filler", fs::file_size(disk / "filler") - 16384);
  CHECK(wait_exit(spawn(again, log, tmpfs ? RLIM_INFINITY : 16384)) == 1);
  CHECK(slurp(log).find(".ckpt: write failed: " + reason) != std::string::npos);
  check_outputs_whole(out);
  for (const auto& e : fs::directory_iterator(out)) {
    const std::string name = e.path().filename().string();
    CAPTURE(name);
    CHECK(name.find(".tmp.") == std::string::npos);
    if (name.ends_with(".ckpt")) CHECK(slurp(e.path()) == before.at(name));
  }
  if (tmpfs) CHECK(::umount(disk.c_str()) == 0);
  fs::remove_all(dir);
}
