// The flags simulate, replay and live share, declared once (docs/cli.md, "Shared flags").
#pragma once

#include <CLI/CLI.hpp>
#include <exception>
#include <string>
#include <vector>

#include "engine.h"
#include "tcmpc/config/config.h"
#include "tcmpc/runner/runner.h"

namespace tcmpc::cli {

/// --config, --set, --controller, --target, --kf/--no-kf, --out, --no-timing and -q of a run
/// command.
struct RunFlags {
  std::string config_file;
  std::vector<std::string> sets;  // --set key=value, in the order given
  std::string controller;
  std::string target;
  bool kf_on{false};
  bool kf_off{false};
  std::string out;
  bool no_timing{false};
  bool quiet{false};
  CLI::Option* config_option{nullptr};
  CLI::Option* out_option{nullptr};
  EngineResources* resources{
      nullptr};  // a compare worker's, passed on in runOptions(); may be null

  /// Declares the flags on `cmd`; --out defaults to `default_out`.
  void add(CLI::App& cmd, const std::string& default_out);

  /// Throws common::Error (usage) for an empty --config or --out: an unset shell variable
  /// must not silently run the defaults or write nowhere.
  void check() const;

  /// The --set list followed by the keys the flags stand for (--controller, --target,
  /// --kf, --no-kf): flags win over the file and over --set.
  std::vector<std::string> overrides() const;

  /// RunOptions with the run folder, --no-timing and the Ctrl-C handlers.
  runner::RunOptions runOptions() const;
};

/// The failure `error` in the run folder's summary.json (see recordingFailure).
void noteFailedRun(const runner::RunOptions& options, const runner::RunSummary& identity,
                   std::exception_ptr error);

/// Runs `run` (a front end's runner::run... call); when it throws, the run folder of
/// `options` gets a summary.json that says why (runner::recordFailedRun), then the error
/// goes on to the exit-code mapping.
template <class Run>
auto recordingFailure(const runner::RunOptions& options, const runner::RunSummary& identity,
                      Run&& run) -> decltype(run()) {
  try {
    return run();
  } catch (...) {
    noteFailedRun(options, identity, std::current_exception());
    throw;
  }
}

/// A number as YAML spells it for `--set` (".nan", ".inf", or 17 digits), so that the
/// validator names the rule rather than "must be a number".
std::string exact(double v);

/// The configuration with --camera F: a ViSP XML (through camera.calibration_file) or the
/// camera section of a YAML.
config::AppConfig loadWithCamera(const std::string& config_file, std::vector<std::string> sets,
                                 const std::string& camera);

}  // namespace tcmpc::cli
