// crowdgail: the command-line program. Subcommands live in cmd_*.cpp files (command.h).
#include <iostream>

#include "sim/util/errors.h"
#include "tools/crowdgail/command.h"

int main(int argc, char** argv) {
  CLI::App app{"crowdgail: physics-backed crowd navigation simulator and imitation learner"};
  app.require_subcommand(1);
  app.set_help_all_flag("--help-all", "Show help for every subcommand");
  try {
    cg::cli::register_all(app);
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
    app.exit(e);  // prints CLI11's message naming the flag
    return 2;
  } catch (const cg::InputError& e) {
    std::cerr << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "crowdgail: error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
