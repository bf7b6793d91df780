// Closed-loop behaviour of every controller in the geometric simulator,
// run in-process through the same runSimulation() the CLI uses. These servo for the whole
// run (mission off) on projected corners: they test the controllers and the filter, not
// the images or the mission (render_loop_test does).
#include <gtest/gtest.h>

#include <optional>
#include <random>
#include <string>

#include "flight_harness.h"
#include "tcmpc/common/angles.h"
#include "tcmpc/config/config.h"
#include "tcmpc/runner/simulate.h"

namespace tcmpc {
namespace {

// Servoing from start to end, on projected corners (or rendered images: the KF tests
// check the README's table, which is what the program runs).
config::AppConfig load(const std::string& file, std::vector<std::string> sets,
                       const char* camera_mode = "geometric") {
  sets.push_back(std::string("sim.camera_mode=") + camera_mode);
  sets.push_back("mission.enabled=false");
  return config::loadConfig(file, sets);
}

const std::vector<std::string> kPaperFormulation = testing_flights::paperFormulation();

config::AppConfig configFor(const std::string& controller, bool kf,
                            std::vector<std::string> extra = {}) {
  extra.push_back("control.controller=" + controller);
  extra.push_back(std::string("kf.enabled=") + (kf ? "true" : "false"));
  return load("", extra);
}

runner::RunSummary fly(const config::AppConfig& cfg, runner::RunOptions opt = {}) {
  opt.record_timing = false;
  opt.resources = &testing_flights::sharedResources();
  return runner::runSimulation(cfg, opt);
}

class EveryMpc : public ::testing::TestWithParam<std::string> {};

TEST_P(EveryMpc, GivenTheDefaultStartWhenFlyingThenConvergesWithin15sInsideTheInputBounds) {
  const runner::RunSummary s = fly(configFor(GetParam(), false, {"sim.duration=15"}));
  ASSERT_TRUE(s.convergence_time_s.has_value()) << s.toJson().dump(2);
  EXPECT_LE(*s.convergence_time_s, 15.0);
  ASSERT_TRUE(s.final_error_norm.has_value());
  EXPECT_LT(*s.final_error_norm, 0.1);
  ASSERT_TRUE(s.max_speed.has_value());
  EXPECT_LE(*s.max_speed, 1.0 + 1e-12);
  if (GetParam() != "mpc") {
    EXPECT_EQ(s.input_violations, 0) << s.toJson().dump(2);
  }
}

INSTANTIATE_TEST_SUITE_P(Controllers, EveryMpc, ::testing::Values("mpc", "mpc1", "mpc2", "tcmpc"));

// The settling metric: on the default start the MPC variants of the paper's formulation
// first cross |e| = 0.1 on the way in and rise above it again, so they settle more than
// 0.5 s later than they first cross (measured 1.0-2.3 s); IBVS approaches monotonically
// (equal). The 1 m/s limiter rescales TC-MPC's command on some steps (the QP box allows
// sqrt(3) m/s).
TEST(Metrics, GivenTheDefaultStartThenMpcVariantsSettleLaterThanTheyFirstCross) {
  for (const char* c : {"ibvs", "mpc", "mpc1", "mpc2", "tcmpc"}) {
    const runner::RunSummary s = fly(configFor(c, false, kPaperFormulation));
    ASSERT_TRUE(s.convergence_time_s && s.settling_time_s) << c;
    EXPECT_GE(*s.settling_time_s, *s.convergence_time_s) << c;
    if (std::string(c) == "ibvs") {
      EXPECT_EQ(*s.settling_time_s, *s.convergence_time_s);
    } else {
      EXPECT_GT(*s.settling_time_s - *s.convergence_time_s, 0.5) << c;
    }
    if (std::string(c) == "tcmpc") {
      EXPECT_GT(s.limited_steps, 20);
    }
  }
}

// GIVEN the default flight exactly as `tcmpc-ibvs simulate --seed 1
// --camera-mode geometric` flies it (mission on: acquire, servo, traverse the gate), WHEN
// the MPC plans inside the speed polytope of the limiter's max_speed, THEN the limiter
// never rescales a servo command (limited_steps = 0, u = u_raw) for mpc1, mpc2 and tcmpc,
// also with a lower limiter.max_speed (the MPC takes the limiter's number, not its own),
// and the gate is still crossed; WHEN tcmpc plans in the box, THEN the limiter does act.
TEST(TcMpc, GivenTheSpeedPolytopeThenTheLimiterNeverRescalesTheDefaultFlight) {
  const auto flight = [](const std::string& controller, const std::string& input_set,
                         const std::string& max_speed) {
    config::AppConfig cfg = config::loadConfig(
        "", {"sim.seed=1", "sim.camera_mode=geometric", "control.controller=" + controller,
             "control.mpc.input_set=" + input_set, "limiter.max_speed=" + max_speed});
    runner::RunOptions opt;
    int rescaled = 0;
    opt.on_step = [&](const pipeline::StepRecord& r) {
      const bool servo_phase =
          r.phase == pipeline::Phase::kAcquire || r.phase == pipeline::Phase::kServo;
      if (r.servoing && servo_phase && r.fault == pipeline::Fault::kNone)
        rescaled += r.u != r.u_raw;
    };
    const runner::RunSummary s = fly(cfg, opt);
    EXPECT_EQ(s.limited_steps > 0, rescaled > 0) << controller << " " << input_set;
    return s;
  };
  for (const char* c : {"mpc1", "mpc2", "tcmpc"}) {
    for (const char* v : {"1", "0.8"}) {
      const runner::RunSummary s = flight(c, "speed_polytope", v);
      EXPECT_EQ(s.limited_steps, 0) << c << " max_speed " << v << "\n" << s.toJson().dump(2);
      EXPECT_EQ(s.input_violations, 0) << c << " max_speed " << v;
      EXPECT_EQ(s.gate_crossed, std::optional<bool>(true)) << c << " max_speed " << v;
      ASSERT_TRUE(s.max_speed.has_value());
      EXPECT_LE(*s.max_speed, std::stod(v));
    }
  }
  EXPECT_GT(flight("tcmpc", "box", "1").limited_steps, 20);
  EXPECT_GT(flight("tcmpc", "box", "0.8").limited_steps, 20);
}

TEST(TcMpc, GivenFiftyRandomStartsThenNeverLeavesTheInputBoundsAndNeverStalls) {
  std::mt19937 rng(2026);
  std::uniform_real_distribution<double> dist(1.5, 3.5), lat(-0.6, 0.6), vert(-0.4, 0.4),
      yaw_extra(-8.0, 8.0);
  int converged = 0, softened_runs = 0;
  for (int run = 0; run < 50; ++run) {
    const double d = dist(rng), y = lat(rng), z = vert(rng);
    // Yaw the body towards the tag (bearing) plus a random offset, so it starts in view.
    const double yaw = -std::atan2(y, d) * 180.0 / common::kPi + yaw_extra(rng);
    config::AppConfig cfg = configFor("tcmpc", false,
                                      {"sim.duration=15", "sim.seed=" + std::to_string(run + 1),
                                       "sim.start_offset=[" + std::to_string(d) + "," +
                                           std::to_string(y) + "," + std::to_string(z) + "]",
                                       "sim.start_yaw_deg=" + std::to_string(yaw)});
    int stalled = 0;
    runner::RunOptions opt;
    const auto& mpc = cfg.control.mpc;
    opt.on_step = [&](const pipeline::StepRecord& r) {
      // Stall: far from the target (hard terminal set out of reach), yet not moving.
      if (r.control.softened && r.u.norm() < 1e-3) ++stalled;
      ASSERT_TRUE(r.u_raw.allFinite());
      if (!r.servoing) return;
      // The solver's own answer respects the bounds (the clamp after it only removes
      // round-off), and every QP is solved: hard, or softened when out of reach.
      ASSERT_TRUE(r.control.has_qp);
      ASSERT_EQ(r.control.qp_status, qp::Status::kSolved);
      ASSERT_LE(r.control.bound_excess, 1e-6);
      for (int i = 0; i < 4; ++i) {
        ASSERT_LE(r.u_raw[i], mpc.u_max[i]);
        ASSERT_GE(r.u_raw[i], mpc.u_min[i]);
      }
    };
    const runner::RunSummary s = fly(cfg, opt);
    EXPECT_EQ(s.input_violations, 0) << "run " << run;
    EXPECT_EQ(stalled, 0) << "run " << run;
    converged += s.convergence_time_s.has_value();
    softened_runs += s.softened_steps > 0;
  }
  EXPECT_EQ(converged, 50);
  EXPECT_GT(softened_runs, 0);  // the soft path was exercised
}

TEST(PaperModel, GivenThePrintedInteractionMatrixThenIbvsAndTcMpcConvergeInBothScenarios) {
  for (const std::string scenario : {"", "/config/sim_landing.yaml"}) {
    for (const char* c : {"ibvs", "tcmpc"}) {
      config::AppConfig cfg = load(
          scenario.empty() ? "" : std::string(TCMPC_SOURCE_DIR) + scenario,
          {std::string("control.controller=") + c, "features.model=paper", "kf.enabled=false"});
      const runner::RunSummary s = fly(cfg);
      EXPECT_TRUE(s.convergence_time_s.has_value()) << c << " " << scenario;
      EXPECT_LT(s.final_error_norm.value_or(1e9), 0.1) << c << " " << scenario;
    }
  }
}

struct Pair {
  double osc{0.0}, rmse_joint{0.0}, rmse_error{0.0};
  int converged{0};
};

// The README's KF comparison's runs (mission off, 10 s, seeds 1-10) with the geometric
// camera: what is asserted is the filter's effect on the closed loop (coasting through the
// lost frames, smoothing the noisy ones), which the geometric camera's corner noise and
// losses exercise in a tenth of the time; the rendered camera's own flights are
// render_loop_test's, and the README's rendered table is compare's. Measured over these
// seeds (compare, geometric): oscillation per input 0.46 / 3.69 1/s (nominal, with /
// without the filter) and 0.51 / 3.10 1/s (dropout); rmse_error 0.517 / 0.518 and
// 0.525 / 0.586.
Pair flySeeds(const std::string& config_file, bool kf) {
  Pair p;
  for (int seed = 1; seed <= 10; ++seed) {
    config::AppConfig cfg =
        load(config_file,
             {"control.controller=tcmpc", std::string("kf.enabled=") + (kf ? "true" : "false"),
              "sim.seed=" + std::to_string(seed), "sim.duration=10"});
    const runner::RunSummary s = fly(cfg);
    EXPECT_EQ(s.input_violations, 0) << "seed " << seed;
    p.osc += s.oscillation_hz.sum() / 10.0;
    p.rmse_joint += s.rmse_joint.value_or(1e9) / 10.0;
    p.rmse_error += s.rmse_error.value_or(1e9) / 10.0;
    p.converged += s.convergence_time_s.has_value();
  }
  return p;
}

TEST(KalmanFilter, GivenBurstyDropoutsThenTcMpcWithKfConvergesAndBeatsNoKf) {
  const std::string scenario = std::string(TCMPC_SOURCE_DIR) + "/config/sim_gate_dropout.yaml";
  const Pair with = flySeeds(scenario, true), without = flySeeds(scenario, false);
  EXPECT_GE(with.converged, 9);
  EXPECT_LT(with.osc, 0.5 * without.osc);
  EXPECT_LT(with.rmse_error, without.rmse_error);
  EXPECT_LT(with.rmse_joint, without.rmse_joint);
}

TEST(KalmanFilter, GivenTheNominalScenarioThenKfDoesNotWorsenTheErrorAndDampsTheCommands) {
  const Pair with = flySeeds("", true), without = flySeeds("", false);
  EXPECT_LE(with.rmse_error, 1.05 * without.rmse_error);
  EXPECT_LT(with.osc, without.osc);
}

// Latency (docs/filter.md): GIVEN images two frames old (sim.latency_frames
// = 2), WHEN the filter predicts them forward to the command time (kf.latency_s = 2/30 s)
// THEN TC-MPC in the paper's formulation settles clearly sooner than with the filter told
// there is none, and the gate rejects fewer clean frames (measured over seeds 1-10:
// settling 4.50 s against 5.75 s, 0.7 % of the detections rejected against 4.2 %). The
// default controller, which plans with the vehicle's lag, settles in 2.3 s either way
// (seeds 1-5: 11.6 s summed told, 11.3 s untold) and is not asserted on. The gate is the
// chi-square 99 % one (kf.nis_gate 13.28): the default's 80, over the rendered detector's
// heavy tails, rejects no clean frame told or untold here.
TEST(KalmanFilter, GivenTwoFramesOfLatencyThenPredictingOverItSettlesSooner) {
  double settle_on = 0.0, settle_off = 0.0;
  int rejected_on = 0, rejected_off = 0;
  for (int seed = 1; seed <= 5; ++seed) {
    const auto run = [&](const char* latency) {
      std::vector<std::string> sets = kPaperFormulation;
      for (const std::string& k : {"sim.seed=" + std::to_string(seed),
                                   std::string("sim.latency_frames=2"),
                                   std::string("kf.nis_gate=13.28"),
                                   std::string("kf.latency_s=") + latency})
        sets.push_back(k);
      return fly(load("", sets));
    };
    const runner::RunSummary on = run("0.0666666666666667"), off = run("0");
    ASSERT_TRUE(on.settling_time_s.has_value()) << "seed " << seed;
    ASSERT_TRUE(off.settling_time_s.has_value()) << "seed " << seed;
    settle_on += *on.settling_time_s;
    settle_off += *off.settling_time_s;
    rejected_on += on.rejected_measurements;
    rejected_off += off.rejected_measurements;
  }
  EXPECT_LT(settle_on, 0.9 * settle_off);
  EXPECT_LT(rejected_on, rejected_off);
}

// Search (mission.search_yaw_rate): GIVEN a start of the robustness envelope from which
// the tag is never in view (2.1 m ahead, 0.73 m right, 0.34 m high, yaw 13.6 deg: the
// tag sits beyond the image's edge), WHEN the vehicle hovers THEN it never sees the tag;
// WHEN it searches THEN it finds the tag, converges and settles, and the search command
// never exceeds the yaw-rate limit.
TEST(Search, GivenATagOutOfViewThenHoveringNeverFindsItAndSearchingConverges) {
  const std::vector<std::string> start = {
      "control.controller=tcmpc",         "kf.enabled=true",
      "sim.start_offset=[2.1181,0.7313,-0.3393]", "sim.start_yaw_deg=13.5675",
      "sim.pixel_noise=0.9159",           "sim.duration=12"};
  const runner::RunSummary hover = fly(load("", start));
  EXPECT_EQ(hover.detected_frames, 0);
  EXPECT_FALSE(hover.convergence_time_s.has_value());
  std::vector<std::string> searching = start;
  searching.push_back("mission.search_yaw_rate=0.5");
  const runner::RunSummary found = fly(load("", searching));
  EXPECT_GT(found.detected_frames, 0);
  EXPECT_TRUE(found.convergence_time_s.has_value()) << found.toJson().dump(2);
  EXPECT_TRUE(found.settling_time_s.has_value());
  EXPECT_LT(found.final_error_norm.value_or(1e9), 0.1);
  EXPECT_EQ(found.input_violations, 0);
}

}  // namespace
}  // namespace tcmpc
