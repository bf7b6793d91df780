// Images in the loop: the rendered camera through ViSP's AprilTag detector, and
// whole rendered flights through the same runSimulation() the CLI uses. These run
// headless (EGL on Mesa's llvmpipe), in CI too.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "flight_harness.h"
#include "tcmpc/common/angles.h"
#include "tcmpc/config/config.h"
#include "tcmpc/detection/detector.h"
#include "tcmpc/features/features.h"
#include "tcmpc/io/rawlog.h"
#include "tcmpc/render/renderer.h"
#include "tcmpc/runner/simulate.h"
#include "tcmpc/sim/simulator.h"
#include "tcmpc/testing/files.h"

namespace tcmpc {
namespace {

namespace fs = std::filesystem;
using common::kDegToRad;

struct TagPose {
  double distance, yaw_deg, roll_deg, pitch_deg, x, y;  // m, deg, deg, deg, m, m
};

// The tag seen from a camera at a known pose relative to it: the detector's corners
// against the pinhole projection of the tag's corners (sensor noise off).
TEST(RenderedCamera, DetectedCornersMatchTheProjectionWithinHalfAPixel) {
  const config::AppConfig cfg = config::loadConfig("", {});
  render::Scene scene = sim::Simulator::sceneFor(cfg.sim, cfg.target, runner::tagPattern(cfg));
  scene.boxes.clear();  // the gate would hide the tag from some of these poses
  render::Renderer renderer(scene, cfg.camera.intrinsics);
  detection::DetectorSettings ds = cfg.detection;
  ds.roi = false;
  detection::TagDetector detector(ds, -1);
  const std::vector<TagPose> poses = {{0.7, 0, 0, 0, 0, 0},         {0.7, 25, 10, -10, 0.05, 0.03},
                                      {1.0, -40, 0, 0, 0, 0},       {1.0, 40, 15, 15, -0.1, 0},
                                      {1.5, 20, -15, 5, 0.2, -0.1}, {2.0, 0, 15, -15, 0, 0.2},
                                      {2.5, -30, 5, 10, -0.3, 0},   {3.0, 35, -10, -15, 0.4, 0.2},
                                      {4.0, 0, 0, 0, 0, 0},         {4.0, 40, 15, 15, -0.5, -0.3}};
  double worst = 0.0;
  for (const TagPose& p : poses) {
    const Eigen::Matrix3d c_R_tag =
        (Eigen::AngleAxisd(p.roll_deg * kDegToRad, Eigen::Vector3d::UnitZ()) *
         Eigen::AngleAxisd(p.yaw_deg * kDegToRad, Eigen::Vector3d::UnitY()) *
         Eigen::AngleAxisd(p.pitch_deg * kDegToRad, Eigen::Vector3d::UnitX()))
            .toRotationMatrix();
    const Eigen::Vector3d c_t_tag(p.x, p.y, p.distance);
    // Camera in the world: w_T_c = w_T_tag * (c_T_tag)^-1.
    const Eigen::Matrix3d w_R_c = scene.tag.w_R_tag * c_R_tag.transpose();
    const Eigen::Vector3d w_p_c = scene.tag.w_t_tag - w_R_c * c_t_tag;
    vpImage<unsigned char> image;
    renderer.render(w_R_c, w_p_c, &image);
    const detection::Detection d = detector.detect(image);
    ASSERT_TRUE(d.found) << "distance " << p.distance << " yaw " << p.yaw_deg;
    const features::Corners want = features::toPixels(
        features::projectTag(c_R_tag, c_t_tag, cfg.target.tag_size), cfg.camera.intrinsics);
    for (int i = 0; i < 4; ++i) {
      const double err = (d.pixels[i] - want[i]).norm();
      worst = std::max(worst, err);
      EXPECT_LT(err, 0.5) << "corner " << i << " at distance " << p.distance << " yaw " << p.yaw_deg
                          << " roll " << p.roll_deg << " pitch " << p.pitch_deg;
    }
  }
  std::cout << "largest corner error " << worst << " px over " << poses.size() << " poses\n";
}

runner::RunSummary fly(const std::string& file, int seed, runner::RunOptions opt = {},
                       std::vector<std::string> sets = {}) {
  sets.push_back("sim.seed=" + std::to_string(seed));
  const config::AppConfig cfg = config::loadConfig(file, sets);
  opt.record_timing = false;
  opt.resources = &testing_flights::sharedResources();
  return runner::runSimulation(cfg, opt);
}

// The acceptance: the defaults (rendered camera, TC-MPC, KF, the mission) detect
// the tag in >= 95 % of the servo frames, converge, and cross the gate in >= 9 of 10.
// The filter is consistent: the mean NIS of its updates is near 4 (the
// measurement dof) and its gate rejects at most 2 % of the clean detections while the
// controller flies on them (acquire and servo; measured: 10 of 1375, 0.7 %; the
// traverse's onset, a pitch transient the prediction does not model, adds 20 at NIS
// 200-1000, and is not counted).
TEST(RenderedFlight, DefaultsOverTenSeedsDetectConvergeAndCrossTheGate) {
  int crossed = 0;
  double nis_sum = 0.0;
  int updates = 0, clean_rejected = 0;
  for (int seed = 1; seed <= 10; ++seed) {
    const runner::RunSummary s = fly("", seed);
    ASSERT_TRUE(s.nis_mean.has_value()) << "seed " << seed;
    nis_sum += *s.nis_mean;
    updates += s.kf_updates;
    clean_rejected += s.clean_rejected;
    EXPECT_EQ(s.outliers_planted, 0);
    EXPECT_EQ(s.camera_mode, "render");
    ASSERT_GT(s.servo_frames, 0) << "seed " << seed;
    EXPECT_GE(static_cast<double>(s.servo_detected_frames) / s.servo_frames, 0.95)
        << "seed " << seed;
    EXPECT_TRUE(s.convergence_time_s.has_value()) << "seed " << seed;
    EXPECT_TRUE(s.phase_times.done.has_value()) << "seed " << seed;
    // The region of interest finds the tag while servoing (the full frame only at the
    // start and once the tag outgrows the image after the traverse).
    EXPECT_GT(s.roi_detections, s.servo_frames) << "seed " << seed;
    ASSERT_TRUE(s.gate_crossed.has_value());
    crossed += *s.gate_crossed;
  }
  EXPECT_GE(crossed, 9);
  EXPECT_GE(nis_sum / 10, 3.0);
  EXPECT_LE(nis_sum / 10, 5.0);
  EXPECT_LE(clean_rejected, 0.02 * (updates + clean_rejected))
      << clean_rejected << " of " << updates + clean_rejected << " clean detections rejected";
}

// Every planted outlier of the dropout scenario is kept out of the filter, down to a
// 20 px displacement of one corner (the scenario's own are 40 px): rejected by the gate,
// or only held while the filter waits for a second, agreeing measurement.
TEST(RenderedFlight, TheDropoutScenarioFusesNoPlantedOutlierOf20PxOrMore) {
  const std::string dropout = std::string(TCMPC_SOURCE_DIR) + "/config/sim_gate_dropout.yaml";
  int planted = 0;
  for (int seed = 1; seed <= 10; ++seed) {
    const config::AppConfig cfg =
        config::loadConfig(dropout, {"sim.seed=" + std::to_string(seed), "sim.loss.outlier_px=20"});
    runner::RunOptions opt = testing_flights::flightOptions();
    const runner::RunSummary s = runner::runSimulation(cfg, opt);
    planted += s.outliers_planted;
    EXPECT_EQ(s.outliers_fused, 0) << "seed " << seed;
  }
  EXPECT_GE(planted, 30);  // 45 over the ten seeds
}

// The flights end at the mission's done, without the 1.5 s hover after it (a third of
// each flight; the frames up to done are the same): done is what it asserts.
TEST(RenderedFlight, LandingConvergesOverTenSeeds) {
  const std::string landing = std::string(TCMPC_SOURCE_DIR) + "/config/sim_landing.yaml";
  for (int seed = 1; seed <= 10; ++seed) {
    const runner::RunSummary s = fly(landing, seed, {}, {"mission.done_hover_s=0"});
    EXPECT_TRUE(s.convergence_time_s.has_value()) << "seed " << seed;
    EXPECT_TRUE(s.phase_times.done.has_value()) << "seed " << seed;
    EXPECT_FALSE(s.gate_crossed.has_value());  // no gate over a landing pad
    EXPECT_FALSE(s.phase_times.traverse.has_value());
  }
}

// The loss model reaches the rendered path: a displaced corner is added to what the
// detector found (the filter's gate rejects it), a dropout hides the tag from the detector.
TEST(RenderedFlight, OutliersAndDropoutsReachTheDetectedCorners) {
  const auto run = [](const std::string& loss) {
    const config::AppConfig cfg =
        config::loadConfig("", {"sim.duration=5", "mission.enabled=false", loss});
    runner::RunOptions opt = testing_flights::flightOptions();
    return runner::runSimulation(cfg, opt);
  };
  const runner::RunSummary clean = run("sim.loss.outlier_rate=0");
  // The gate rejects few of the clean frames (at most 2 %; the planted ones below it rejects).
  EXPECT_LE(clean.rejected_measurements, 3);
  EXPECT_EQ(clean.outliers_planted, 0);
  EXPECT_EQ(clean.detected_frames, clean.frames);
  const runner::RunSummary outliers = run("sim.loss.outlier_rate=0.3");
  EXPECT_GT(outliers.outliers_planted, 30);  // about 45 of 150 frames
  EXPECT_EQ(outliers.outliers_fused, 0);
  EXPECT_GT(outliers.rejected_measurements, outliers.outliers_planted / 2);
  const runner::RunSummary dropouts = run("sim.loss.dropout_rate=0.3");
  EXPECT_LE(dropouts.detected_frames, dropouts.frames - 15);  // 21 of 150 lost (seed 1)
  EXPECT_GT(dropouts.frames_coasted, 10);
}

// run.rawlog, read back with the project's reader, holds the config and every command
// that steps.csv logged, frame by frame.
TEST(RenderedFlight, RawlogReadsBackTheLoggedCommands) {
  const fs::path dir = fs::path(::testing::TempDir()) / "render_rawlog";
  runner::RunOptions opt;
  opt.out_dir = dir.string();
  opt.save_images = true;
  const config::AppConfig cfg = config::loadConfig("", {"sim.duration=2"});
  opt.record_timing = false;
  const runner::RunSummary s = runner::runSimulation(cfg, opt);

  io::RawlogReader reader((dir / "run.rawlog").string());
  EXPECT_EQ(reader.config(), testing::slurp(dir / "config.yaml"));
  const std::vector<std::string> rows = testing::lines(testing::slurp(dir / "steps.csv"));
  const std::vector<std::string> header = testing::csvFields(rows.at(0));
  std::map<std::string, size_t> col;
  for (size_t i = 0; i < header.size(); ++i) col[header[i]] = i;
  io::RawlogRecord r;
  size_t n = 0;
  while (reader.next(&r)) {
    ASSERT_LT(n + 1, rows.size());
    const std::vector<std::string> v = testing::csvFields(rows[n + 1]);
    EXPECT_EQ(r.frame, std::stoi(v[col["frame"]]));
    EXPECT_NEAR(r.u[0], std::stod(v[col["u_vx"]]), 1e-8);
    EXPECT_NEAR(r.u[1], std::stod(v[col["u_vy"]]), 1e-8);
    EXPECT_NEAR(r.u[2], std::stod(v[col["u_vz"]]), 1e-8);
    EXPECT_NEAR(r.u[3], std::stod(v[col["u_wz"]]), 1e-8);
    EXPECT_EQ(r.detected, v[col["detected"]] == "1");
    ASSERT_TRUE(r.truth.has_value());
    EXPECT_NEAR(r.truth->x, std::stod(v[col["true_x"]]), 1e-6);
    EXPECT_FALSE(r.image_file.empty());
    EXPECT_TRUE(fs::exists(r.image_file)) << r.image_file;
    ASSERT_TRUE(r.intrinsics.has_value());
    EXPECT_EQ(r.intrinsics->width, 640);
    ++n;
  }
  EXPECT_FALSE(reader.truncated());
  EXPECT_EQ(n, static_cast<size_t>(s.frames));
  EXPECT_EQ(n + 1, rows.size());
}

}  // namespace
}  // namespace tcmpc
