// Frame-by-frame flights for the closed-loop tests that need more than the step records:
// the simulator's truth and the controller's last QP at every frame. The loop is the one
// of runner::runSimulation (geometric camera, as configured), written out.
#pragma once

#include <cmath>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "tcmpc/config/config.h"
#include "tcmpc/runner/resources.h"
#include "tcmpc/runner/simulate.h"

namespace tcmpc::testing_flights {

/// The detector and offscreen context every in-process flight of a test binary shares, as
/// a compare worker's runs do (the same bytes as a run that builds its own, which
/// compare_worker_test checks; the set-up they save is about 0.3 s of CPU a rendered run).
/// Never destroyed: the EGL context must not be torn down after Mesa's own exit handlers.
inline runner::RunResources& sharedResources() {
  static auto* r = new runner::RunResources;
  return *r;
}

/// RunOptions for a test flight: no timing columns (byte-identical records), the shared
/// resources.
inline runner::RunOptions flightOptions() {
  runner::RunOptions o;
  o.record_timing = false;
  o.resources = &sharedResources();
  return o;
}

/// Everything a per-frame check sees.
struct FrameView {
  int index{0};
  const sim::SimFrame& frame;
  const pipeline::StepRecord& record;
  const pipeline::Pipeline& pipeline;
};

/// Flies cfg for sim.duration and calls `on_frame` after every pipeline step.
inline void fly(const config::AppConfig& cfg, const std::function<void(const FrameView&)>& on_frame) {
  const pipeline::PipelineSettings ps = runner::pipelineSettingsFor(cfg);
  sim::Simulator simulator = runner::makeSimulator(cfg, ps.mount);
  pipeline::Pipeline pipeline(ps);
  const int frames = static_cast<int>(std::lround(cfg.sim.duration / cfg.control.ts));
  for (int i = 0; i < frames; ++i) {
    const sim::SimFrame f = simulator.capture();
    const pipeline::StepRecord r = pipeline.step(runner::observe(f));
    on_frame(FrameView{i, f, r, pipeline});
    simulator.apply(r.u, cfg.control.ts);
  }
}

/// A start: offset ahead / right / down of the tag (m) and yaw (deg).
struct Start {
  double ahead{2.5}, right{0.5}, down{0.3}, yaw_deg{-20.0};
  std::vector<std::string> sets() const {
    return {"sim.start_offset=[" + std::to_string(ahead) + "," + std::to_string(right) + "," +
                std::to_string(down) + "]",
            "sim.start_yaw_deg=" + std::to_string(yaw_deg)};
  }
};

/// `count` starts drawn uniformly from the compare envelope's ranges (distance 1.8-3.5 m,
/// lateral +-0.8 m, vertical +-0.4 m, yaw +-20 deg) with a generator seeded by `seed`.
inline std::vector<Start> envelopeStarts(int count, unsigned seed) {
  std::mt19937 gen(seed);
  std::uniform_real_distribution<double> d(1.8, 3.5), l(-0.8, 0.8), v(-0.4, 0.4), y(-20.0, 20.0);
  std::vector<Start> out;
  for (int i = 0; i < count; ++i) {
    Start s;
    s.ahead = d(gen);
    s.right = l(gen);
    s.down = v(gen);
    s.yaw_deg = y(gen);
    out.push_back(s);
  }
  return out;
}

/// The paper's formulation of the MPCs as config overrides, `extra` after them (later ones
/// win): the integrator prediction, the moment visibility rows with their 40 x 110 px
/// margin, no tilt, no rate bound, as config/compare_paper.yaml flies it (the defaults plan
/// with the vehicle's lag, the corners and the tilt, and a rate bound; docs/control.md).
inline std::vector<std::string> paperFormulation(const std::vector<std::string>& extra = {}) {
  std::vector<std::string> out = {
      "control.mpc.model=integrator", "control.mpc.state_set=visibility",
      "control.mpc.tilt_prediction=false", "control.mpc.du_max=[0,0,0,0]",
      "control.mpc.visibility_margin_px=[40,110]"};
  out.insert(out.end(), extra.begin(), extra.end());
  return out;
}

}  // namespace tcmpc::testing_flights
