// crowdgail: the command-line program. Subcommands live in cmd_*.cpp files (command.h).
// Under mpirun/srun every rank runs the same command; rank 0 alone prints and writes
// (sim/util/ranks.h, docs/scaling.md).
// Built twice (tools/CMakeLists.txt): as crowdgail-draw with every command, and as crowdgail
// without the commands that draw, which starts in a fraction of the time and hands every other
// command line to crowdgail-draw.
#include <chrono>
#include <cstdio>
#include <iostream>
#include <thread>

#ifdef CROWDGAIL_DRAW_PROGRAM
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#endif

#include "sim/util/errors.h"
#include "sim/util/ranks.h"
#include "tools/crowdgail/command.h"

namespace {

/// The exit status for an error on this rank. Alone, that is just the status. In an MPI job
/// the other ranks may be waiting for this one, so the job is ended; a rank other than 0
/// first gives rank 0 a moment to report the same error (most errors are in the input, which
/// every rank reads), so that it is printed once.
int fail(int code, const std::string& message) {
  if (cg::ranks::size() == 1) {
    std::cerr << message << "\n";
    return code;
  }
  if (!cg::ranks::is_root()) std::this_thread::sleep_for(std::chrono::seconds(2));
  std::cerr << message << "\n";
  std::cerr.flush();
  cg::ranks::abort_all(code);
}

#ifdef CROWDGAIL_DRAW_PROGRAM
/// Replaces this process by CROWDGAIL_DRAW_PROGRAM (in this program's folder) with the same
/// arguments unless argv[1] names one of `app`'s commands: that program holds every command and
/// gives the help (a bare --help lists all of them) or the error for a misspelt one. Called before
/// MPI starts, so that under mpirun the program that replaces this one is the one joining the job.
/// Returns only when argv[1] is one of ours, or (exit status 1 after a message) when the exec fails.
void run_elsewhere_unless_ours(const CLI::App& app, char** argv) {
  if (argv[1] != nullptr && !app.get_subcommands([&](const CLI::App* c) { return c->check_name(argv[1]); }).empty())
    return;
  std::error_code ec;
  const std::filesystem::path self = std::filesystem::read_symlink("/proc/self/exe", ec);
  const std::string other = (self.parent_path() / CROWDGAIL_DRAW_PROGRAM).string();
  execv(other.c_str(), argv);
  std::cerr << "crowdgail: " << (argv[1] != nullptr ? "'" + std::string(argv[1]) + "' is not a command of this program"
                                                     : std::string("no command given"))
            << ", and " << other << ", which holds every command, cannot be started: " << std::strerror(errno) << "\n";
  std::exit(1);
}
#endif

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"crowdgail: physics-backed crowd navigation simulator and imitation learner"};
  app.require_subcommand(1);
  app.set_help_all_flag("--help-all", "Show help for every subcommand");
  cg::cli::register_all(app);
#ifdef CROWDGAIL_DRAW_PROGRAM
  run_elsewhere_unless_ours(app, argv);
#endif
  const cg::ranks::Session mpi(argc, argv);
  if (!cg::ranks::is_root() && std::freopen("/dev/null", "w", stdout) == nullptr) return 1;
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::RuntimeError& e) {
    // A command's own exit status (130 after Ctrl-C, 2 from `scene check`), its message
    // already printed. CLI::RuntimeError is a CLI::ParseError, so it is caught first.
    return e.get_exit_code();
  } catch (const CLI::ParseError& e) {
    if (cg::ranks::is_root()) app.exit(e);  // prints CLI11's message naming the flag
    return 2;                               // every rank parses the same words
  } catch (const cg::InputError& e) {
    return fail(2, e.what());
  } catch (const std::exception& e) {
    return fail(1, std::string("crowdgail: error: ") + e.what());
  }
  return 0;
}
