// tcmpc-ibvs: the command-line front end. It parses, loads the configuration, wires the
// modules and maps failures to the exit codes of tcmpc/common/error.h (docs/cli.md).
#include <CLI/CLI.hpp>
#include <iostream>
#include <vector>

#include "commands.h"
#include "failure.h"
#include "tcmpc/common/error.h"

int main(int argc, char** argv) {
  using tcmpc::common::Exit;
  using tcmpc::common::exitCode;
  CLI::App app{
      "tcmpc-ibvs: image-moment visual servoing of a quadrotor with terminal-constraint MPC "
      "and a Kalman filter for moment loss."};
  app.footer(tcmpc::cli::exitCodeHelp());
  app.require_subcommand(1);
  app.set_version_flag("--version", "tcmpc-ibvs 0.1.0");
  app.set_help_all_flag("--help-all", "Show help for every subcommand");
  const std::vector<tcmpc::cli::Command> commands{
      tcmpc::cli::addSimulate(app), tcmpc::cli::addReplay(app), tcmpc::cli::addLive(app),
      tcmpc::cli::addCompare(app, argv[0]), tcmpc::cli::addCompareMerge(app)};
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? exitCode(Exit::kOk) : exitCode(Exit::kUsage);
  }
  return tcmpc::cli::runGuarded(
      [&] {
        for (const auto& c : commands)
          if (c.cli->parsed()) return c.run();
        return exitCode(Exit::kUsage);  // unreachable: require_subcommand(1)
      },
      std::cerr);
}
