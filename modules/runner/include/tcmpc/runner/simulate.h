// The `simulate` front end: the simulator as source and sink around the one Pipeline,
// recorded by the Runner (docs/design.md, docs/outputs.md).
#pragma once

#include "tcmpc/config/config.h"
#include "tcmpc/pipeline/pipeline.h"
#include "tcmpc/runner/runner.h"
#include "tcmpc/sim/simulator.h"

namespace tcmpc::runner {

/// The pipeline wiring of a configuration (what every front end builds).
pipeline::PipelineSettings pipelineSettingsFor(const config::AppConfig& cfg);

/// The tag the rendered camera draws (detection.family, target.tag_id, 0 for -1) on gate
/// `gate` of a course (courseTagId).
/// @throws std::invalid_argument for an id outside the family.
render::Tag tagPattern(const config::AppConfig& cfg, int gate = 0);
/// The tag id on gate `gate` of a course (target.tag_id on the first, -1 counting as 0; then
/// one more per gate).
int courseTagId(const config::AppConfig& cfg, int gate);

/// The simulator of a configuration, on the pipeline's camera mount.
sim::Simulator makeSimulator(const config::AppConfig& cfg, const features::CameraMount& mount,
                             RunResources* resources = nullptr);

/// What the pipeline sees of one simulated frame (corners, detection, IMU roll and pitch).
pipeline::Observation observe(const sim::SimFrame& frame);

/// Runs one simulated flight: capture -> pipeline -> simulator -> runner, frame after
/// frame, until sim.duration, a stop request (the last command is hover; summary
/// interrupted) or a diverged simulation (summary abort_reason). Returns the summary,
/// also written as summary.json.
/// @throws std::invalid_argument for settings the simulator cannot run,
///         std::runtime_error when an output file cannot be written.
RunSummary runSimulation(const config::AppConfig& cfg, const RunOptions& options);

/// The identity fields runSimulation's summary starts from (also the summary of a
/// simulation that fails before it ends: the front end's recordFailedRun).
RunSummary simulationIdentity(const config::AppConfig& cfg);

}  // namespace tcmpc::runner
