// The subcommands: each declares its flags on the CLI11 app and returns what runs it.
#pragma once

#include <CLI/CLI.hpp>
#include <functional>
#include <string>

namespace tcmpc::cli {

class EngineResources;  // engine.h

/// A subcommand: its CLI11 node and what runs it after a successful parse. `run` returns
/// the exit code (common::exitCode) or throws (failure.h maps what it throws).
struct Command {
  CLI::App* cli{nullptr};
  std::function<int()> run;
};

/// @param resources what the run takes from outside (a compare worker's; engine.h); may be
/// null.
Command addSimulate(CLI::App& app, EngineResources* resources);
Command addReplay(CLI::App& app, EngineResources* resources);
Command addLive(CLI::App& app);
/// @param program this executable, which runs each of the sweep's runs.
Command addCompare(CLI::App& app, const std::string& program);
Command addCompareMerge(CLI::App& app);
/// The hidden worker subcommand compare starts (cli.h, runWorker).
Command addCompareWorker(CLI::App& app);

}  // namespace tcmpc::cli
