// The flight engine: what runs a simulation, a replay or a live flight, and makes a compare
// worker's resources. It is a library of its own, libtcmpc-ibvs-engine.so beside the
// program, which the front end loads only when a command has parsed and its configuration
// has loaded. The engine brings ViSP, MRPT, OpenCV and the hundreds of shared libraries
// behind them, which the dynamic loader takes a noticeable time over; the front end needs a
// few dozen of them, so that --help, a mistyped flag or a bad config value is answered at
// once (docs/cli.md has the figures).
#pragma once

#include <string>
#include <vector>

#include "tcmpc/config/config.h"
#include "tcmpc/runner/live.h"
#include "tcmpc/runner/replay.h"
#include "tcmpc/runner/runner.h"

namespace tcmpc::cli {

/// The engine's entry points: the runner's functions of the same names (runner/*.h).
struct Engine {
  runner::RunSummary (*simulation_identity)(const config::AppConfig& cfg);
  runner::RunSummary (*run_simulation)(const config::AppConfig& cfg,
                                       const runner::RunOptions& options);
  runner::RunSummary (*replay_identity)(const config::AppConfig& cfg);
  runner::RunSummary (*run_replay)(const config::AppConfig& cfg,
                                   const runner::ReplayOptions& replay,
                                   const runner::RunOptions& options);
  runner::RunSummary (*live_identity)(const config::AppConfig& cfg,
                                      const runner::LiveOptions& live);
  runner::LiveResult (*run_live)(const config::AppConfig& cfg, const runner::LiveOptions& live,
                                 const runner::RunOptions& options);
  void (*record_failed_run)(const std::string& out_dir, const std::vector<std::string>& inputs,
                            runner::RunSummary identity, const std::string& why, bool usage_error);
  runner::RunResources* (*new_resources)();
  void (*delete_resources)(runner::RunResources* resources);
  /// `live --list-devices`: replay::describeDevices of the V4L2 cameras found.
  std::string (*describe_cameras)();
};

/// Bumped whenever Engine or a type it passes changes; the front end refuses an engine
/// built with another (a program and a library from two different builds).
inline constexpr int kEngineAbi = 1;

/// The engine, loaded on the first call (the same one afterwards).
/// @throws common::Error of kind internal when the library is missing or does not match
/// this program, naming its path and the loader's reason.
const Engine& engine();

/// A compare worker's RunResources, made by the engine on first use and kept for all of
/// the worker's jobs (a job that ends in a usage error never loads the engine).
class EngineResources {
 public:
  EngineResources() = default;
  EngineResources(const EngineResources&) = delete;
  EngineResources& operator=(const EngineResources&) = delete;
  ~EngineResources();

  runner::RunResources* get();

 private:
  runner::RunResources* resources_{nullptr};
};

}  // namespace tcmpc::cli
