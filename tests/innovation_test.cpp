// The filter's innovations as its design target (docs/filter.md): on flights of the
// nominal and the dropout scenario (mission off, 10 s), the fused updates' normalised
// innovations are unit and white with the filter's defaults. Geometric (seeds 1-10): the
// projected corners carry exactly the noise the filter assumes (sim.pixel_noise), so what
// is left is the process model. Rendered (seeds 1-3, each flight ~1.5 s): the detector's
// error too.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "flight_harness.h"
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
                    "control.controller=tcmpc", "kf.enabled=true", "sim.seed=" + std::to_string(seed)});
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

// The design target, pooled over `updates` fused updates: mean NIS in [3.5, 4.5], each
// component's normalised innovation variance in [0.7, 1.4] and lag-1 autocorrelation at
// most 0.3 (printed, so that a run shows its figures).
void expectUnitAndWhite(int updates, double nis, const Eigen::Vector4d& var,
                        const Eigen::Vector4d& lag1) {
  std::printf("%d updates, NIS %.2f\n", updates, nis);
  EXPECT_GE(nis, 3.5);
  EXPECT_LE(nis, 4.5);
  const char* names[] = {"x_n", "y_n", "a_n", "theta"};
  for (int i = 0; i < 4; ++i) {
    std::printf("%s: variance %.2f, lag-1 autocorrelation %.2f\n", names[i], var[i], lag1[i]);
    EXPECT_GE(var[i], 0.7) << names[i];
    EXPECT_LE(var[i], 1.4) << names[i];
    EXPECT_LE(lag1[i], 0.3) << names[i];
  }
}

// GIVEN the nominal and the dropout scenario, ten seeds each, geometric camera, WHEN
// TC-MPC flies them with the filter's defaults THEN, pooled over the fused updates, the
// mean NIS is in [3.5, 4.5], each component's normalised innovation variance in
// [0.7, 1.4] and its lag-1 autocorrelation at most 0.3 (the white model, the default
// before: NIS 3.25-3.75, x_n variance 0.60-0.65, x_n autocorrelation 0.74-0.87).
TEST(KalmanFilterInnovations, GivenGeometricNominalAndDropoutFlightsThenTheyAreUnitAndWhite) {
  InnovationSums s;
  for (const std::string& file : {std::string(), std::string(TCMPC_SOURCE_DIR) + "/config/sim_gate_dropout.yaml"})
    for (int seed = 1; seed <= 10; ++seed) flyAndSum(file, seed, &s);
  ASSERT_GT(s.updates, 3000);
  const Eigen::Vector4d lag1 = s.lag.array() / (s.lag_a.array() * s.lag_b.array()).sqrt();
  expectUnitAndWhite(s.updates, s.nis / s.updates, s.sq / s.updates, lag1);
}

// GIVEN the nominal and the dropout scenario, seeds 1-3 each, the rendered camera (the
// default), WHEN TC-MPC flies them with the filter's defaults THEN, pooled over the fused
// updates (each run's statistics weighted by its updates), NIS is in [3.5, 4.5], each
// variance in [0.7, 1.4] and each lag-1 autocorrelation at most 0.3, and no planted
// outlier is fused (the white model, the default before: NIS 1.7-1.8, variances
// 0.25-0.66, x_n autocorrelation 0.98-0.99).
TEST(KalmanFilterInnovations, GivenRenderedNominalAndDropoutFlightsThenTheyAreUnitAndWhite) {
  int updates = 0, outliers_fused = 0;
  double nis = 0.0;
  Eigen::Vector4d var = Eigen::Vector4d::Zero(), lag = Eigen::Vector4d::Zero();
  for (const std::string& file : {std::string(), std::string(TCMPC_SOURCE_DIR) + "/config/sim_gate_dropout.yaml"})
    for (int seed = 1; seed <= 3; ++seed) {
      const config::AppConfig cfg = config::loadConfig(
          file, {"mission.enabled=false", "sim.duration=10", "control.controller=tcmpc",
                 "kf.enabled=true", "sim.seed=" + std::to_string(seed)});
      const runner::RunSummary r = runner::runSimulation(cfg, testing_flights::flightOptions());
      ASSERT_TRUE(r.nis_mean.has_value());
      updates += r.kf_updates;
      nis += r.kf_updates * *r.nis_mean;
      var += r.kf_updates * r.innovation_var;
      lag += r.kf_updates * r.innovation_lag1;
      outliers_fused += r.outliers_fused;
    }
  ASSERT_GT(updates, 1200);
  EXPECT_EQ(outliers_fused, 0);
  expectUnitAndWhite(updates, nis / updates, var / updates, lag / updates);
}

}  // namespace
}  // namespace tcmpc
