// The subcommands: each declares its flags on the CLI11 app and returns what runs it.
#pragma once

#include <CLI/CLI.hpp>
#include <functional>
#include <string>

namespace tcmpc::cli {

/// A subcommand: its CLI11 node and what runs it after a successful parse. `run` returns
/// the exit code (common::exitCode) or throws (failure.h maps what it throws).
struct Command {
  CLI::App* cli{nullptr};
  std::function<int()> run;
};

Command addSimulate(CLI::App& app);
Command addReplay(CLI::App& app);
Command addLive(CLI::App& app);
/// @param program this executable, which runs each of the sweep's runs.
Command addCompare(CLI::App& app, const std::string& program);
Command addCompareMerge(CLI::App& app);

}  // namespace tcmpc::cli
