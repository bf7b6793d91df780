// The filter's innovations as its design target (docs/filter.md): on geometric flights of
// the nominal and the dropout scenario (seeds 1-10, mission off, 10 s), the fused updates'
// normalised innovations are unit and white. The projected corners carry exactly the
// noise the filter assumes (sim.pixel_noise), so what is left is the process model.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "tcmpc/config/config.h"
#include "tcmpc/runner/simulate.h"

namespace tcmpc {
namespace {

struct InnovationSums {
  int updates{0};
  double nis{0.0};
  Eigen::Vector4d sq{Eigen::Vector4d::Zero()};       // sum nu_i^2
  Eigen::Vector4d lag{Eigen::Vector4d::Zero()};      // sum nu_i(k) nu_i(k-1), consecutive
  Eigen::Vector4d lag_a{Eigen::Vector4d::Zero()};    // sum nu_i(k-1)^2 over those pairs
  Eigen::Vector4d lag_b{Eigen::Vector4d::Zero()};    // sum nu_i(k)^2 over those pairs
};

void flyAndSum(const std::string& config_file, int seed, InnovationSums* s) {
  const config::AppConfig cfg = config::loadConfig(
      config_file, {"sim.camera_mode=geometric", "mission.enabled=false", "sim.duration=10",
                    "control.controller=tcmpc", "kf.enabled=true", "sim.seed=" + std::to_string(seed),
                    // The tracking error as a state, with its calibrated white parts.
                    "kf.tracking_error=gauss_markov", "kf.velocity_noise_std=[0, 0, 0, 0]",
                    "kf.process_noise_std=[0.0003, 0.0003, 0.0003, 0.01]"});
  bool have_prev = false;
  Eigen::Vector4d prev = Eigen::Vector4d::Zero();
  // runSimulation's loop (flight_harness.h) with its geometric-mode rule: the filter is
  // told the corner noise the simulator adds.
  pipeline::PipelineSettings ps = runner::pipelineSettingsFor(cfg);
  ps.kf.pixel_noise_std = std::max(1e-3, cfg.sim.pixel_noise);
  sim::Simulator simulator = runner::makeSimulator(cfg, ps.mount);
  pipeline::Pipeline pipeline(ps);
  const int frames = static_cast<int>(std::lround(cfg.sim.duration / cfg.control.ts));
  for (int i = 0; i < frames; ++i) {
    const pipeline::StepRecord r = pipeline.step(runner::observe(simulator.capture()));
    simulator.apply(r.u, cfg.control.ts);
    const bool fused = r.kf_status == estimation::KfStatus::kAccepted && r.innovation.allFinite();
    if (fused) {
      ++s->updates;
      s->nis += r.nis;
      s->sq += r.innovation.cwiseAbs2();
      if (have_prev) {
        s->lag += r.innovation.cwiseProduct(prev);
        s->lag_a += prev.cwiseAbs2();
        s->lag_b += r.innovation.cwiseAbs2();
      }
      prev = r.innovation;
    }
    have_prev = fused;
  }
}

// GIVEN the nominal and the dropout scenario, ten seeds each, geometric camera, WHEN
// TC-MPC flies them with the tracking error as a state (kf.tracking_error gauss_markov,
// velocity_noise_std 0, process_noise_std 0.0003, 0.0003, 0.0003, 0.01) THEN, pooled
// over the fused updates, the mean NIS is in [3.5, 4.5], each component's normalised innovation variance in
// [0.7, 1.4] and its lag-1 autocorrelation at most 0.3 (the white model, the default:
// NIS 3.25-3.75, x_n variance 0.60-0.65, x_n autocorrelation 0.74-0.87).
TEST(KalmanFilterInnovations, GivenGeometricNominalAndDropoutFlightsThenTheyAreUnitAndWhite) {
  InnovationSums s;
  for (const std::string file : {std::string(), std::string(TCMPC_SOURCE_DIR) + "/config/sim_gate_dropout.yaml"})
    for (int seed = 1; seed <= 10; ++seed) flyAndSum(file, seed, &s);
  ASSERT_GT(s.updates, 3000);
  const double nis = s.nis / s.updates;
  std::printf("%d updates, NIS %.2f\n", s.updates, nis);
  EXPECT_GE(nis, 3.5);
  EXPECT_LE(nis, 4.5);
  const char* names[] = {"x_n", "y_n", "a_n", "theta"};
  for (int i = 0; i < 4; ++i) {
    const double var = s.sq[i] / s.updates;
    const double ac = s.lag[i] / std::sqrt(s.lag_a[i] * s.lag_b[i]);
    std::printf("%s: variance %.2f, lag-1 autocorrelation %.2f\n", names[i], var, ac);
    EXPECT_GE(var, 0.7) << names[i];
    EXPECT_LE(var, 1.4) << names[i];
    EXPECT_LE(ac, 0.3) << names[i];
  }
}

}  // namespace
}  // namespace tcmpc
