// The visibility constraint in closed loop (docs/control.md): on
// config/sim_gate_edge.yaml the tag starts near the top edge of the image, and the first
// forward acceleration pitches the real camera down. In-process, geometric camera,
// mission off (servoing for the whole run), as closed_loop_test. The loop is the one of
// runner::runSimulation, written out here because the test needs each frame's truth (the
// true corners in the real, tilted camera), which the step records do not carry.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

#include "tcmpc/config/config.h"
#include "tcmpc/runner/simulate.h"

namespace tcmpc {
namespace {

const std::string kEdge = std::string(TCMPC_SOURCE_DIR) + "/config/sim_gate_edge.yaml";

config::AppConfig edgeConfig(const std::string& controller, int seed, bool kf,
                             const std::string& file = kEdge) {
  return config::loadConfig(file, {"sim.camera_mode=geometric", "mission.enabled=false",
                                   "sim.duration=12", "control.controller=" + controller,
                                   std::string("kf.enabled=") + (kf ? "true" : "false"),
                                   "sim.seed=" + std::to_string(seed)});
}

struct Flight {
  int out_of_view{0};    // servoing frames whose true corners leave the real image
  int servo_frames{0};   // frames from the first servoing one on
  double margin_x{0.0};  // px: how far the real corners reach past the model's corners
  double margin_y{0.0};  // (virtual level camera, fronto-parallel square), worst frame
  double max_tilt_deg{0.0};
  std::vector<double> u;  // every command sent (vx, vy, vz, wz), to compare two runs
  runner::RunSummary summary{};
};

// Flies cfg frame by frame as runSimulation does (geometric mode, no mission) and then
// once more through runSimulation for the summary (same seed: the same flight).
Flight fly(const config::AppConfig& cfg) {
  Flight out;
  const pipeline::PipelineSettings ps = runner::pipelineSettingsFor(cfg);
  sim::Simulator simulator = runner::makeSimulator(cfg, ps.mount);
  pipeline::Pipeline pipeline(ps);
  const features::CameraIntrinsics& k = cfg.camera.intrinsics;
  const double half = 0.5 * ps.desired.z_star * std::sqrt(ps.desired.a_star);  // S/2
  const int frames = static_cast<int>(std::lround(cfg.sim.duration / cfg.control.ts));
  bool servo = false;
  for (int i = 0; i < frames; ++i) {
    const sim::SimFrame f = simulator.capture();
    const pipeline::StepRecord r = pipeline.step(runner::observe(f));
    simulator.apply(r.u, cfg.control.ts);
    for (int d = 0; d < 4; ++d) out.u.push_back(r.u[d]);
    servo = servo || r.servoing;
    if (!servo) continue;
    ++out.servo_frames;
    out.out_of_view += !f.truth.tag_in_fov;
    out.max_tilt_deg = std::max(
        out.max_tilt_deg, std::max(std::abs(f.truth.roll), std::abs(f.truth.pitch)) * 180.0 / M_PI);
    if (!f.truth.corners_valid) continue;
    // Margin the constraint would have needed at this frame: the model puts the extreme
    // corners at (x_n +- S/2) / a_n in the virtual camera; the truth is the real corners.
    const features::Corners level =
        features::levelCorners(f.truth.corners, f.truth.roll, f.truth.pitch, ps.mount);
    const auto m = pipeline.featureModel().measure(level);
    if (!m) continue;
    const Eigen::Vector4d q = m->q;
    const features::Corners real = features::toPixels(f.truth.corners, k);
    double u_min = 1e9, u_max = -1e9, v_min = 1e9, v_max = -1e9;
    for (const auto& c : real) {
      u_min = std::min(u_min, c.x());
      u_max = std::max(u_max, c.x());
      v_min = std::min(v_min, c.y());
      v_max = std::max(v_max, c.y());
    }
    out.margin_x = std::max({out.margin_x, u_max - (k.u0 + k.px * (q[0] + half) / q[2]),
                             (k.u0 + k.px * (q[0] - half) / q[2]) - u_min});
    out.margin_y = std::max({out.margin_y, v_max - (k.v0 + k.py * (q[1] + half) / q[2]),
                             (k.v0 + k.py * (q[1] - half) / q[2]) - v_min});
  }
  runner::RunOptions opt;
  opt.record_timing = false;
  out.summary = runner::runSimulation(cfg, opt);
  return out;
}

std::string fmt(const std::optional<double>& v) {
  char b[32];
  if (!v) return "-";
  std::snprintf(b, sizeof b, "%.3f", *v);
  return b;
}

// GIVEN the edge start, seeds 1-5, without the filter (the paper's baselines: a lost tag
// is a hover), WHEN each controller flies, THEN ibvs and mpc lose the tag in some frames,
// mpc2 and tcmpc (visibility rows, the default) keep all four true corners inside the
// real tilted image in every servoing frame and converge, and mpc1 and mpc2 fly
// different runs. Prints the table of the note.
TEST(Visibility, GivenTheEdgeStartThenMpc2AndTcMpcKeepTheTagInViewAndConverge) {
  std::printf("%-6s %-3s %4s %5s %6s %8s %8s %7s %7s %6s\n", "ctrl", "kf", "seed", "out", "servo",
              "t_conv", "rmse_e", "mx_px", "my_px", "tilt");
  for (const bool kf : {false, true}) {
    int lost_baselines = 0;
    for (int seed = 1; seed <= 5; ++seed) {
      Flight f1;
      for (const char* c : {"ibvs", "mpc", "mpc1", "mpc2", "tcmpc"}) {
        const Flight f = fly(edgeConfig(c, seed, kf));
        const std::string name = c;
        std::printf("%-6s %-3s %4d %5d %6d %8s %8s %7.1f %7.1f %6.1f\n", c, kf ? "on" : "off", seed,
                    f.out_of_view, f.servo_frames, fmt(f.summary.convergence_time_s).c_str(),
                    fmt(f.summary.rmse_error).c_str(), f.margin_x, f.margin_y, f.max_tilt_deg);
        EXPECT_GT(f.servo_frames, 300) << c << " seed " << seed;
        if (name == "ibvs" || name == "mpc") lost_baselines += f.out_of_view > 0;
        if (name == "mpc1") f1 = f;
        if (name == "mpc2" || name == "tcmpc") {
          EXPECT_EQ(f.out_of_view, 0) << c << " seed " << seed << " kf " << kf;
          EXPECT_TRUE(f.summary.convergence_time_s.has_value()) << c << " seed " << seed;
          EXPECT_LT(f.summary.final_error_norm.value_or(1e9), 0.1) << c << " seed " << seed;
          EXPECT_EQ(f.summary.input_violations, 0) << c << " seed " << seed;
        }
        if (name == "mpc2") {
          ASSERT_EQ(f.u.size(), f1.u.size());
          double diff = 0.0;
          for (size_t i = 0; i < f.u.size(); ++i) diff = std::max(diff, std::abs(f.u[i] - f1.u[i]));
          EXPECT_GT(diff, 0.05) << "mpc1 and mpc2 fly the same commands, seed " << seed;
        }
      }
    }
    // Both baselines lose the tag on every seed without the filter; with it, at least on
    // some (the filter coasts, but what it coasts with is the same unconstrained law).
    if (kf) {
      EXPECT_GT(lost_baselines, 0);
    } else {
      EXPECT_EQ(lost_baselines, 10);
    }
  }
}

// GIVEN the default gate start (2.5 m ahead, the tag small and near the centre), WHEN
// mpc2 and tcmpc fly it, THEN the tag stays in view throughout; the difference between
// mpc1 and mpc2 there is printed (the window is not reached: it binds on the edge start).
TEST(Visibility, GivenTheDefaultStartThenTheTagStaysInView) {
  const Flight f1 = fly(edgeConfig("mpc1", 1, false, ""));
  const Flight f2 = fly(edgeConfig("mpc2", 1, false, ""));
  const Flight ft = fly(edgeConfig("tcmpc", 1, false, ""));
  ASSERT_EQ(f1.u.size(), f2.u.size());
  double diff = 0.0;
  for (size_t i = 0; i < f1.u.size(); ++i) diff = std::max(diff, std::abs(f1.u[i] - f2.u[i]));
  std::printf(
      "default start: max |u_mpc1 - u_mpc2| = %.4f; out of view mpc1 %d, mpc2 %d, tcmpc %d\n", diff,
      f1.out_of_view, f2.out_of_view, ft.out_of_view);
  EXPECT_EQ(f2.out_of_view, 0);
  EXPECT_EQ(ft.out_of_view, 0);
  EXPECT_TRUE(f2.summary.convergence_time_s.has_value());
  EXPECT_TRUE(ft.summary.convergence_time_s.has_value());
}

// GIVEN state_set = box (the paper's literal box), THEN mpc1 and mpc2 fly bit-identical
// runs on the edge start, as before the visibility rows: the selection reaches the loop.
TEST(Visibility, GivenThePapersBoxThenMpc2IsMpc1) {
  config::AppConfig c1 = edgeConfig("mpc1", 1, false), c2 = edgeConfig("mpc2", 1, false);
  c2.control.mpc.state_set = control::StateSet::kBox;
  const Flight f1 = fly(c1), f2 = fly(c2);
  EXPECT_EQ(f1.u, f2.u);
  EXPECT_GT(f2.out_of_view, 0);
}

}  // namespace
}  // namespace tcmpc
