// libtcmpc-ibvs-engine.so: the runner's entry points as the table the front end loads
// (engine.h). Nothing else is exported.
#include "engine.h"
#include "tcmpc/replay/v4l2.h"
#include "tcmpc/runner/resources.h"
#include "tcmpc/runner/simulate.h"

namespace {

using namespace tcmpc;

runner::RunResources* newResources() { return new runner::RunResources(); }

void deleteResources(runner::RunResources* r) { delete r; }

std::string describeCameras() { return replay::describeDevices(replay::listV4l2Devices()); }

const cli::Engine kEngine{&runner::simulationIdentity,
                          &runner::runSimulation,
                          &runner::replayIdentity,
                          &runner::runReplay,
                          &runner::liveIdentity,
                          &runner::runLive,
                          &runner::recordFailedRun,
                          &newResources,
                          &deleteResources,
                          &describeCameras};

}  // namespace

/// The engine table, or null when the caller was built against another Engine.
extern "C" __attribute__((visibility("default"))) const tcmpc::cli::Engine* tcmpc_ibvs_engine(
    int abi, unsigned long engine_size) {
  if (abi != tcmpc::cli::kEngineAbi || engine_size != sizeof(tcmpc::cli::Engine)) return nullptr;
  return &kEngine;
}
