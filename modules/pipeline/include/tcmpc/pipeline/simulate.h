// The `simulate` front end: the simulator as source and sink around the one Pipeline,
// writing config.yaml, steps.csv and summary.json (DESIGN section 10).
#pragma once

#include <functional>
#include <nlohmann/json.hpp>
#include <string>

#include "tcmpc/config/config.h"
#include "tcmpc/pipeline/pipeline.h"
#include "tcmpc/sim/simulator.h"

namespace tcmpc::pipeline {

struct RunOptions {
  std::string out_dir{};     // created if missing; empty: write nothing
  bool record_timing{true};  // false: qp_solve_us columns are written as 0, so the run's
                             // files are byte-identical for the same seed and config
  std::string dump_qp{};     // JSON-lines file of every QP solved; empty: none
  /// Called about once per simulated second with (t, duration), for progress output.
  std::function<void(double, double)> progress{};
  /// Called with every frame's record (tests, live plots); may be empty.
  std::function<void(const StepRecord&)> on_step{};
};

/// The pipeline wiring of a configuration (what every front end builds).
PipelineSettings pipelineSettingsFor(const config::AppConfig& cfg);

/// The simulator of a configuration, on the pipeline's camera mount.
sim::Simulator makeSimulator(const config::AppConfig& cfg, const features::CameraMount& mount);

/// What the pipeline sees of one simulated frame (corners, detection, IMU roll and pitch).
Observation observe(const sim::SimFrame& frame);

/// Runs one simulated flight. Returns the summary (also written as summary.json).
/// @throws std::invalid_argument for settings the simulator cannot run,
///         std::runtime_error when an output file cannot be written.
nlohmann::json runSimulation(config::AppConfig& cfg, const RunOptions& options);

}  // namespace tcmpc::pipeline
