// control_bench: the per-frame control path without detection (docs/results.md):
// moment features, one IBVS step, one TC-MPC update (warm, replaying a closed
// loop) and the whole Pipeline::step.
//
// Inputs come from a recorded closed-loop flight (geometric camera, default gate scenario,
// seed 1, 20 s = 600 frames), so every benchmark cycles through realistic corners, errors
// and interaction matrices instead of one frozen sample. Replaying a recorded sequence
// through a fresh controller or pipeline reproduces the flight exactly (both are
// deterministic), so warm starts are the ones of the real loop.
//
//   BM_Features       FeatureModel::measure + inputInteraction (corners already
//                     normalised and levelled, as the pipeline passes them)
//   BM_IbvsStep       IbvsController::update
//   BM_MpcUpdate/N    tcmpc MpcController::update on the (e, L_u) sequence of a tcmpc
//                     flight at horizon N flown without the Kalman filter (so the sequence
//                     is exactly what that controller saw); counter qp_us = mean QP time
//                     inside the update, softened = fraction of softened frames
//   BM_MpcUpdatePolytope/N  the same with control.mpc.input_set = speed_polytope, on the
//                     sequence of a flight flown with it
//   BM_PipelineStep   Pipeline::step (features, Kalman filter, tcmpc N = 10, limiter) on the
//                     observations of the default flight (Kalman filter on)
// At the end of the sequence the controller is reset / the pipeline rebuilt (untimed for
// the pipeline) and the replay starts again, cold, as a new flight would.

#include <benchmark/benchmark.h>

#include <Eigen/Core>
#include <cmath>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "tcmpc/config/config.h"
#include "tcmpc/control/controller.h"
#include "tcmpc/control/ibvs.h"
#include "tcmpc/features/features.h"
#include "tcmpc/features/target.h"
#include "tcmpc/pipeline/pipeline.h"
#include "tcmpc/runner/simulate.h"
#include "tcmpc/sim/simulator.h"

namespace {

using namespace tcmpc;

struct Flight {
  config::AppConfig cfg{};
  pipeline::PipelineSettings ps{};
  std::vector<pipeline::Observation> obs{};
  std::vector<features::Corners> corners{};     // normalised, levelled (detected frames)
  std::vector<control::ControlInput> inputs{};  // (e, L_u) from the raw measurement
};

// Flies one closed loop and records what each stage sees.
Flight fly(int horizon, bool kf, const std::string& input_set = "box") {
  Flight fl;
  fl.cfg = config::loadConfig(
      "", {"control.controller=tcmpc", "control.mpc.horizon=" + std::to_string(horizon),
           "control.mpc.input_set=" + input_set, "sim.camera_mode=geometric", "sim.seed=1",
           "sim.duration=20", std::string("kf.enabled=") + (kf ? "true" : "false")});
  fl.ps = runner::pipelineSettingsFor(fl.cfg);
  sim::Simulator simulator = runner::makeSimulator(fl.cfg, fl.ps.mount);
  pipeline::Pipeline pipe(fl.ps);
  const features::FeatureModel& model = pipe.featureModel();
  const double ts = fl.cfg.control.ts;
  const int frames = static_cast<int>(std::lround(fl.cfg.sim.duration / ts));
  for (int k = 0; k < frames; ++k) {
    const pipeline::Observation o = runner::observe(simulator.capture());
    fl.obs.push_back(o);
    if (o.detected) {
      features::Corners c = features::toNormalized(o.pixels, fl.ps.intrinsics);
      if (fl.ps.features.virtual_camera)
        c = features::levelCorners(c, o.roll, o.pitch, fl.ps.mount);
      if (const std::optional<features::Measurement> m = model.measure(c)) {
        fl.corners.push_back(c);
        fl.inputs.push_back({model.error(m->q), model.inputInteraction(*m).L_u});
      }
    }
    simulator.apply(pipe.step(o).u, ts);
  }
  return fl;
}

const Flight& defaultFlight() {
  static const Flight fl = fly(10, true);
  return fl;
}

const Flight& rawFlight(int horizon, const std::string& input_set) {
  static std::map<std::pair<int, std::string>, Flight> flights;
  const auto key = std::make_pair(horizon, input_set);
  auto it = flights.find(key);
  if (it == flights.end()) it = flights.emplace(key, fly(horizon, false, input_set)).first;
  return it->second;
}

void BM_Features(benchmark::State& state) {
  const Flight& fl = defaultFlight();
  const features::FeatureModel model(fl.ps.features, fl.ps.mount, fl.ps.desired);
  size_t i = 0;
  for (auto _ : state) {
    const std::optional<features::Measurement> m = model.measure(fl.corners[i]);
    features::Interaction L = model.inputInteraction(*m);
    benchmark::DoNotOptimize(L);
    if (++i == fl.corners.size()) i = 0;
  }
}
BENCHMARK(BM_Features);

void BM_IbvsStep(benchmark::State& state) {
  const Flight& fl = defaultFlight();
  control::IbvsController ibvs(fl.cfg.control.ibvs);
  size_t i = 0;
  for (auto _ : state) {
    control::ControlOutput out = ibvs.update(fl.inputs[i]);
    benchmark::DoNotOptimize(out.u);
    if (++i == fl.inputs.size()) i = 0;
  }
}
BENCHMARK(BM_IbvsStep);

void mpcUpdate(benchmark::State& state, const std::string& input_set) {
  const Flight& fl = rawFlight(static_cast<int>(state.range(0)), input_set);
  const std::unique_ptr<control::Controller> mpc =
      control::makeController(fl.cfg.control, control::ImageGeometry{}, fl.cfg.limiter,
                              control::VelocityLag{fl.cfg.kf.filter.velocity_lag_s});
  size_t i = 0;
  double qp_us = 0.0;
  int64_t softened = 0;
  for (auto _ : state) {
    control::ControlOutput out = mpc->update(fl.inputs[i]);
    benchmark::DoNotOptimize(out.u);
    qp_us += out.qp_solve_us;
    softened += out.softened;
    if (++i == fl.inputs.size()) {
      i = 0;
      mpc->reset();
    }
  }
  const double n = static_cast<double>(state.iterations());
  state.counters["qp_us"] = qp_us / n;
  state.counters["softened"] = static_cast<double>(softened) / n;
}

void BM_MpcUpdate(benchmark::State& state) { mpcUpdate(state, "box"); }
BENCHMARK(BM_MpcUpdate)->Arg(10)->Arg(20)->Arg(30)->Unit(benchmark::kMicrosecond);

void BM_MpcUpdatePolytope(benchmark::State& state) { mpcUpdate(state, "speed_polytope"); }
BENCHMARK(BM_MpcUpdatePolytope)->Arg(10)->Arg(20)->Arg(30)->Unit(benchmark::kMicrosecond);

void BM_PipelineStep(benchmark::State& state) {
  const Flight& fl = defaultFlight();
  auto pipe = std::make_unique<pipeline::Pipeline>(fl.ps);
  size_t i = 0;
  for (auto _ : state) {
    pipeline::StepRecord r = pipe->step(fl.obs[i]);
    benchmark::DoNotOptimize(r.u);
    if (++i == fl.obs.size()) {
      state.PauseTiming();
      i = 0;
      pipe = std::make_unique<pipeline::Pipeline>(fl.ps);
      state.ResumeTiming();
    }
  }
}
BENCHMARK(BM_PipelineStep)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
