#include "cli.h"

#include <fcntl.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <cstdio>
#include <iostream>
#include <string>
#include <vector>

#include "commands.h"
#include "engine.h"
#include "failure.h"
#include "tcmpc/common/error.h"
#include "tcmpc/compare/worker.h"
#include "tcmpc/runner/stop.h"

namespace tcmpc::cli {

using common::Exit;
using common::exitCode;

int runCommandLine(int argc, char** argv, EngineResources* resources) {
  CLI::App app{
      "tcmpc-ibvs: image-moment visual servoing of a quadrotor with terminal-constraint MPC "
      "and a Kalman filter for moment loss."};
  app.footer(exitCodeHelp());
  app.require_subcommand(1);
  app.set_version_flag("--version", "tcmpc-ibvs 0.1.0");
  app.set_help_all_flag("--help-all", "Show help for every subcommand");
  const std::vector<Command> commands{
      addSimulate(app, resources), addReplay(app, resources), addLive(app),
      addCompare(app, argv[0]),    addCompareMerge(app),      addCompareWorker(app)};
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? exitCode(Exit::kOk) : exitCode(Exit::kUsage);
  }
  return runGuarded(
      [&] {
        for (const auto& c : commands)
          if (c.cli->parsed()) return c.run();
        return exitCode(Exit::kUsage);  // unreachable: require_subcommand(1)
      },
      std::cerr);
}

namespace {

/// Everything printed so far leaves the process's buffers (before its fds move).
void flushAll() {
  std::cout.flush();
  std::cerr.flush();
  std::fflush(nullptr);
}

/// Runs one job with fds 1 and 2 on its log file. @return its exit code.
int runJob(const compare::WorkerRequest& r, EngineResources& resources, int quiet_fd,
           int stderr_fd) {
  const int log = ::open(r.log.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (log < 0) return exitCode(Exit::kInput);  // the run folder cannot be written
  flushAll();
  ::dup2(log, 1);
  ::dup2(log, 2);
  ::close(log);
  std::vector<std::string> args = r.argv;
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  const int code = runCommandLine(static_cast<int>(args.size()), argv.data(), &resources);
  flushAll();
  ::dup2(quiet_fd, 1);
  ::dup2(stderr_fd, 2);
  return code;
}

}  // namespace

int runWorker() {
  const std::atomic<bool>& stop = runner::installStopHandlers();
  // The answers go to the real stdout; between jobs fd 1 is /dev/null, so that nothing a
  // library prints can be taken for an answer.
  const int answers = ::fcntl(1, F_DUPFD_CLOEXEC, 3);
  const int quiet = ::open("/dev/null", O_WRONLY | O_CLOEXEC);
  const int errors = ::fcntl(2, F_DUPFD_CLOEXEC, 3);
  if (answers < 0 || quiet < 0 || errors < 0) {
    std::cerr << "compare-worker: cannot set up its output\n";
    return exitCode(Exit::kInternal);
  }
  ::dup2(quiet, 1);
  EngineResources resources;  // the engine loads with the first job that runs
  while (!stop) {
    const std::optional<compare::WorkerRequest> r = compare::readRequest(0);
    if (!r) break;
    const std::string answer = compare::encodeResult(r->index, runJob(*r, resources, quiet, errors));
    if (::write(answers, answer.data(), answer.size()) != static_cast<ssize_t>(answer.size()))
      break;  // compare is gone
  }
  return stop ? exitCode(Exit::kInterrupted) : exitCode(Exit::kOk);
}

}  // namespace tcmpc::cli
