// The runner's records without a run: the run folder's hygiene and lock, the statistics
// every front end shares, steps.csv and summary.json field by field, and the fields' doc
// (docs/outputs.md). A program of its own, without the detection, rendering and replay
// stack: it starts in milliseconds, where runner_test's 300 shared libraries take 0.26 s.
#include "tcmpc/runner/records.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "tcmpc/runner/run_folder.h"
#include "tcmpc/runner/stats.h"
#include "tcmpc/runner/summary.h"
#include "tcmpc/testing/cli.h"
#include "tcmpc/testing/files.h"

namespace tcmpc::runner {
namespace {

namespace fs = std::filesystem;
using tcmpc::testing::csvFields;
using tcmpc::testing::slurp;
using tcmpc::testing::touch;

// The test's own scratch folder: TempDir/tcmpc_records_test_<test>_<name>, removed first.
fs::path freshDir(const std::string& name) {
  return tcmpc::testing::freshDir("tcmpc_records_test", name);
}

TEST(RunFolder, OpeningRemovesTheRunFilesOfAnEarlierRunAndKeepsOtherFiles) {
  const fs::path d = freshDir("clear");
  fs::create_directories(d);
  for (const char* f :
       {"config.yaml", "steps.csv", "summary.json", "run.rawlog", "summary.json.tmp"})
    touch(d / f);
  touch(d / "notes.txt");
  const RunFolder folder(d.string());
  for (const char* f :
       {"config.yaml", "steps.csv", "summary.json", "run.rawlog", "summary.json.tmp"})
    EXPECT_FALSE(fs::exists(d / f)) << f;
  EXPECT_TRUE(fs::exists(d / "notes.txt"));
}

TEST(RunFolder, APathThatIsAFileIsRefusedNamingIt) {
  const fs::path d = freshDir("file");
  fs::create_directories(d.parent_path());
  touch(d);
  try {
    const RunFolder folder(d.string());
    FAIL() << "a file was accepted as a run folder";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(d.string()), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("not a folder"), std::string::npos) << e.what();
  }
  fs::remove(d);
}

TEST(RunFolder, WriteAtomicallyLeavesNoTemporaryFile) {
  const fs::path d = freshDir("atomic");
  const RunFolder folder(d.string());
  folder.writeAtomically("summary.json", "{}\n");
  EXPECT_EQ(slurp(d / "summary.json"), "{}\n");
  EXPECT_FALSE(fs::exists(d / "summary.json.tmp"));
}

pipeline::StepRecord servoingStep(double t) {
  pipeline::StepRecord r;
  r.t = t;
  r.detected = true;
  r.servoing = true;
  return r;
}

TEST(RunStats, AQpSolutionOutsideTheInputBoundsCountsAsAnInputViolation) {
  const control::MpcSettings bounds;
  RunStats stats(bounds, metrics::MetricsSettings{});
  pipeline::StepRecord r = servoingStep(0.0);
  r.control.has_qp = true;
  r.control.bound_excess = 1e-3;  // the solver's u(k) left [u_min, u_max] by 1 mm/s
  stats.add(r, std::nullopt);
  r.control.bound_excess = 1e-9;  // within solver tolerance: not a violation
  stats.add(r, std::nullopt);
  RunSummary s;
  stats.fill(&s, 1.0 / 30.0, true);
  EXPECT_EQ(s.input_violations, 1);
}

// GIVEN fused updates with normalised innovations nu = 1, -1, (a frame without one), 2,
// 2 in x_n THEN innovation_var is their mean square (10 / 4) and innovation_lag1 pairs
// only consecutive updates: (1)(-1) + (2)(2) over sqrt((1 + 4)(1 + 4)) = 3 / 5.
TEST(RunStats, InnovationStatisticsPairOnlyConsecutiveFusedUpdates) {
  RunStats stats(control::MpcSettings{}, metrics::MetricsSettings{});
  int frame = 0;
  for (const double nu : {1.0, -1.0, 0.0, 2.0, 2.0}) {
    pipeline::StepRecord r = servoingStep(frame++ / 30.0);
    r.kf_status =
        nu == 0.0 ? estimation::KfStatus::kNoMeasurement : estimation::KfStatus::kAccepted;
    if (nu != 0.0) r.innovation = Eigen::Vector4d(nu, 0.0, 0.0, 0.0);
    stats.add(r, std::nullopt);
  }
  RunSummary s;
  stats.fill(&s, 1.0 / 30.0, true);
  EXPECT_EQ(s.kf_updates, 4);
  EXPECT_DOUBLE_EQ(s.innovation_var[0], 2.5);
  EXPECT_DOUBLE_EQ(s.innovation_lag1[0], 0.6);
  EXPECT_EQ(s.innovation_lag1[1], 0.0);  // no variance: 0, not NaN
}

TEST(RunStats, ARawCommandOutsideTheBoundsCountsForControllersWithoutAQp) {
  const control::MpcSettings bounds;  // u in [-1, 1]
  RunStats stats(bounds, metrics::MetricsSettings{});
  pipeline::StepRecord r = servoingStep(0.0);
  r.u_raw = Eigen::Vector4d(0.0, 0.0, 0.0, -1.5);  // yaw rate below u_min
  stats.add(r, std::nullopt);
  r.u_raw = Eigen::Vector4d(0.9, -0.9, 0.9, 1.0);  // inside (u_max is inclusive)
  stats.add(r, std::nullopt);
  pipeline::StepRecord hover;  // not servoing: the controller did not run
  hover.u_raw = Eigen::Vector4d(5.0, 0.0, 0.0, 0.0);
  stats.add(hover, std::nullopt);
  RunSummary s;
  stats.fill(&s, 1.0 / 30.0, true);
  EXPECT_EQ(s.input_violations, 1);
}

TEST(RunStats, TheScoredErrorOutsideTheStateBoundsCountsAsAStateViolationOnceServoing) {
  const control::MpcSettings bounds;  // e_max = (0.8, 0.6, 3.0, 0.8)
  RunStats stats(bounds, metrics::MetricsSettings{});
  const Eigen::Vector4d outside(0.0, 0.7, 0.0, 0.0);
  pipeline::StepRecord before;  // before the first servoing frame: not counted
  stats.add(before, outside);
  stats.add(servoingStep(0.1), outside);
  stats.add(servoingStep(0.2), Eigen::Vector4d(0.0, 0.0, 0.0, -0.9));
  stats.add(servoingStep(0.3), Eigen::Vector4d(0.1, 0.1, 0.1, 0.1));
  RunSummary s;
  stats.fill(&s, 0.1, true);
  EXPECT_EQ(s.state_violations, 2);
  ASSERT_TRUE(s.final_error_norm.has_value());
  EXPECT_DOUBLE_EQ(*s.final_error_norm, 0.2);
}

TEST(RunStats, CoastingFaultsAndInterruptionsAreCountedApart) {
  RunStats stats(control::MpcSettings{}, metrics::MetricsSettings{});
  pipeline::StepRecord r = servoingStep(0.0);
  r.predicted = true;
  stats.add(r, std::nullopt);
  stats.add(r, std::nullopt);
  r.predicted = false;
  r.fault = pipeline::Fault::kQpFailed;
  stats.add(r, std::nullopt);
  r.fault = pipeline::Fault::kInterrupted;
  stats.add(r, std::nullopt);
  RunSummary s;
  stats.fill(&s, 0.5, true);
  EXPECT_EQ(s.frames, 4);
  EXPECT_EQ(s.frames_coasted, 2);
  EXPECT_DOUBLE_EQ(s.max_coast_s, 1.0);
  EXPECT_EQ(s.faults, 1);  // the interruption is not a fault
  EXPECT_TRUE(s.interrupted);
}

// max_coast_s is the longest run of consecutive coasted frames, not their total: GIVEN
// coasting for 3 frames, one fused frame, then 2 more coasted frames, THEN 5 frames
// coasted and the longest run 3 frames.
TEST(RunStats, MaxCoastIsTheLongestRunOfCoastedFramesNotTheirTotal) {
  RunStats stats(control::MpcSettings{}, metrics::MetricsSettings{});
  for (const bool predicted : {true, true, true, false, true, true}) {
    pipeline::StepRecord r = servoingStep(0.0);
    r.predicted = predicted;
    stats.add(r, std::nullopt);
  }
  RunSummary s;
  stats.fill(&s, 0.25, true);
  EXPECT_EQ(s.frames_coasted, 5);
  EXPECT_DOUBLE_EQ(s.max_coast_s, 0.75);
}

// The metrics score the servo phase only: GIVEN two servo frames with |e| = 0.3 and 0.4,
// then traverse frames with a large error (the vehicle flies at the tag on purpose), THEN
// rmse_error is that of the servo frames alone and the traverse counts no violations.
TEST(RunStats, TheMissionsTraverseIsNotScored) {
  RunStats stats(control::MpcSettings{}, metrics::MetricsSettings{});
  for (const double e : {0.3, 0.4}) {
    pipeline::StepRecord r = servoingStep(0.0);
    r.limited = e > 0.35;
    stats.add(r, Eigen::Vector4d(e, 0, 0, 0));
  }
  for (int k = 0; k < 5; ++k) {
    pipeline::StepRecord r = servoingStep(0.0);
    r.limited = true;
    r.phase = pipeline::Phase::kTraverse;
    stats.add(r, Eigen::Vector4d(0, 0, 5.0, 0));  // far outside e_max too
  }
  RunSummary s;
  stats.fill(&s, 0.1, true);
  ASSERT_TRUE(s.rmse_error.has_value());
  EXPECT_NEAR(*s.rmse_error, std::sqrt((0.09 + 0.16) / 2.0), 1e-12);
  EXPECT_EQ(s.state_violations, 0);
  EXPECT_EQ(s.limited_steps, 1);  // the second servo frame; not the traverse
  EXPECT_EQ(s.frames, 7);
  EXPECT_EQ(s.servo_frames, 2);
  EXPECT_EQ(s.servo_detected_frames, 2);
}

// After the mission is done (hover before the tag, which has left the view) the filter's
// coasting and loss are not the run's: GIVEN coasted frames in servo and in done, THEN only
// the servo ones count and the target is not lost.
TEST(RunStats, CoastingAfterTheMissionIsDoneIsNotCounted) {
  RunStats stats(control::MpcSettings{}, metrics::MetricsSettings{});
  pipeline::StepRecord r = servoingStep(0.0);
  r.predicted = true;
  stats.add(r, std::nullopt);
  r.phase = pipeline::Phase::kDone;
  r.lost = true;
  for (int k = 0; k < 4; ++k) stats.add(r, std::nullopt);
  RunSummary s;
  stats.fill(&s, 0.1, true);
  EXPECT_EQ(s.frames_coasted, 1);
  EXPECT_FALSE(s.target_lost);
}

// Every column of steps.csv holds the field its header names. GIVEN a record and a truth
// row with a different value in every field, WHEN written and read back by header name,
// THEN each column has its own field's value.
TEST(StepsCsv, EveryColumnHoldsTheFieldItsHeaderNames) {
  const fs::path d = freshDir("csv");
  fs::create_directories(d);
  pipeline::StepRecord r;
  r.t = 1.25;
  r.frame = 7;
  r.detected = true;
  r.predicted = false;
  r.servoing = true;
  r.hover = false;
  r.q = Eigen::Vector4d(0.11, 0.12, 0.13, 0.14);
  r.e = Eigen::Vector4d(0.21, 0.22, 0.23, 0.24);
  r.e_norm = 0.3;
  r.u = Eigen::Vector4d(0.31, 0.32, 0.33, 0.34);
  r.u_raw = Eigen::Vector4d(0.41, 0.42, 0.43, 0.44);
  r.limited = true;
  r.control.qp_status = qp::Status::kMaxIterations;
  r.control.qp_iterations = 9;
  r.control.qp_solve_us = 12.5;
  r.control.softened = true;
  r.kf_trace = 0.51;
  r.nis = 0.52;
  r.innovation = Eigen::Vector4d(0.53, 0.54, 0.55, 0.56);
  r.z = Eigen::Vector4d(0.71, 0.72, 0.73, 0.74);
  r.kf_status = estimation::KfStatus::kReinitialized;
  r.fault = pipeline::Fault::kQpFailed;
  r.phase = pipeline::Phase::kTraverse;
  r.plane = features::PlaneSource::kTag;
  DetectionRow det;
  det.ran = true;
  det.source = detection::Source::kRoi;
  det.detect_us = 812.5;
  det.tags_seen = 2;
  TruthRow truth;
  truth.valid = true;
  truth.x = 1.5;
  truth.y = -2.5;
  truth.z = -1.25;
  truth.yaw = 0.75;
  truth.roll = 0.05;
  truth.pitch = -0.06;
  truth.v_body = Eigen::Vector3d(0.7, -0.8, 0.9);
  truth.yaw_rate = -0.35;
  truth.outlier = true;
  truth.meas_nees = 4.25;
  truth.tag_in_fov = true;
  truth.e_valid = true;
  truth.e = Eigen::Vector4d(0.61, 0.62, 0.63, 0.64);
  LinkRow link;
  link.valid = true;
  link.image_age_ms = 4.25;
  link.latency_ms = 5.75;
  link.sent = true;
  link.attitude = true;
  {
    StepsCsvWriter w((d / "steps.csv").string(), /*record_timing=*/true);
    w.write(r, truth, det, link);
    w.close();
  }
  std::ifstream in(d / "steps.csv");
  std::string header, line;
  ASSERT_TRUE(std::getline(in, header));
  ASSERT_TRUE(std::getline(in, line));
  const std::vector<std::string> names = csvFields(header), values = csvFields(line);
  ASSERT_EQ(values.size(), names.size()) << line;
  std::map<std::string, std::string> row;
  for (size_t i = 0; i < names.size(); ++i) row[names[i]] = values[i];
  const std::map<std::string, double> numbers = {
      {"t", 1.25},           {"frame", 7},           {"detected", 1},
      {"predicted", 0},      {"servoing", 1},        {"hover", 0},
      {"q_xn", 0.11},        {"q_yn", 0.12},         {"q_an", 0.13},
      {"q_theta", 0.14},     {"e_xn", 0.21},         {"e_yn", 0.22},
      {"e_an", 0.23},        {"e_theta", 0.24},      {"e_norm", 0.3},
      {"u_vx", 0.31},        {"u_vy", 0.32},         {"u_vz", 0.33},
      {"u_wz", 0.34},        {"u_raw_vx", 0.41},     {"u_raw_vy", 0.42},
      {"u_raw_vz", 0.43},    {"u_raw_wz", 0.44},     {"limited", 1},
      {"qp_iterations", 9},  {"qp_solve_us", 12.5},  {"softened", 1},
      {"kf_trace", 0.51},    {"nis", 0.52},          {"true_x", 1.5},
      {"true_y", -2.5},      {"true_z", -1.25},      {"true_yaw", 0.75},
      {"tag_in_fov", 1},     {"true_e_xn", 0.61},    {"true_e_yn", 0.62},
      {"true_e_an", 0.63},   {"true_e_theta", 0.64}, {"true_e_norm", truth.e.norm()},
      {"det_us", 812.5},     {"tags_seen", 2},       {"true_roll", 0.05},
      {"true_pitch", -0.06}, {"true_vx", 0.7},       {"true_vy", -0.8},
      {"true_vz", 0.9},      {"true_wz", -0.35},     {"outlier", 1},
      {"meas_nees", 4.25},   {"z_xn", 0.71},         {"z_yn", 0.72},
      {"z_an", 0.73},        {"z_theta", 0.74},      {"image_age_ms", 4.25},
      {"latency_ms", 5.75},  {"setpoint_sent", 1},   {"attitude", 1},
      {"nu_xn", 0.53},       {"nu_yn", 0.54},        {"nu_an", 0.55},
      {"nu_theta", 0.56}};
  for (const auto& [name, want] : numbers) {
    ASSERT_EQ(row.count(name), 1u) << "no column " << name;
    EXPECT_NEAR(std::stod(row[name]), want, 1e-6) << name;
  }
  EXPECT_EQ(row["qp_status"], "MaxIterations");
  EXPECT_EQ(row["fault"], "\"QP failed\"");
  EXPECT_EQ(row["phase"], "traverse");
  EXPECT_EQ(row["det_source"], "roi");
  EXPECT_EQ(row["plane"], "tag");
  EXPECT_EQ(row["kf_status"], "reinitialized");
  EXPECT_EQ(numbers.size() + 6, names.size());  // every column checked
}

// summary.json spells each field under its own key (scripts read them by name). GIVEN a
// summary with a different value in every field, THEN each key holds its field's value.
TEST(RunSummary, EveryKeyHoldsItsOwnField) {
  RunSummary s;
  s.controller = "mpc2";
  s.kf = true;
  s.kf_input = "flown";
  s.seed = 3;
  s.scenario = "landing";
  s.duration_s = 4.5;
  s.frames = 5;
  s.detected_frames = 6;
  s.servoing_frames = 7;
  s.convergence_time_s = 8.5;
  s.rmse_error = 9.5;
  s.rmse_joint = 10.5;
  s.rmse_joint_generated = 10.75;
  s.max_speed = 11.5;
  s.error_source = "truth";
  s.final_error_norm = 12.5;
  s.oscillation_hz = Eigen::Vector4d(13.5, 14.5, 15.5, 16.5);
  s.input_violations = 17;
  s.state_violations = 18;
  s.softened_steps = 19;
  s.qp_solves = 20;
  s.qp_solve_us_median = 21.5;
  s.qp_solve_us_p99 = 22.5;
  s.faults = 23;
  s.frames_coasted = 24;
  s.max_coast_s = 25.5;
  s.rejected_measurements = 26;
  s.target_lost = true;
  s.interrupted = false;
  s.abort_reason = "why";
  s.camera_mode = "render";
  s.settling_time_s = 36.5;
  s.limited_steps = 37;
  s.phase_times.acquire = 27.5;
  s.phase_times.servo = 28.5;
  s.phase_times.traverse = 29.5;
  s.gate_crossed = true;
  s.gate_lateral_m = 30.5;
  s.gate_vertical_m = 31.5;
  s.servo_frames = 40;
  s.servo_detected_frames = 30;
  s.detect_us_median = 32.5;
  s.detect_us_p99 = 33.5;
  s.roi_detections = 34;
  s.full_frame_detections = 35;
  s.kf_pixel_noise_std = 41.5;
  s.kf_updates = 42;
  s.nis_mean = 43.5;
  s.innovation_var = Eigen::Vector4d(43.1, 43.2, 43.3, 43.4);
  s.innovation_lag1 = Eigen::Vector4d(43.6, 43.7, 43.8, 43.9);
  s.outliers_planted = 44;
  s.outliers_fused = 45;
  s.clean_rejected = 46;
  s.meas_nees_median = 47.5;
  s.corner_error_px_rms = 48.5;
  s.corner_jitter_px = 49.5;
  s.tag_out_of_view_frames = 50;
  const nlohmann::json j = s.toJson();
  EXPECT_EQ(j["controller"], "mpc2");
  EXPECT_EQ(j["kf"], true);
  EXPECT_EQ(j["kf_input"], "flown");
  EXPECT_EQ(j["seed"], 3);
  EXPECT_EQ(j["scenario"], "landing");
  EXPECT_EQ(j["duration_s"], 4.5);
  EXPECT_EQ(j["frames"], 5);
  EXPECT_EQ(j["detected_frames"], 6);
  EXPECT_EQ(j["servoing_frames"], 7);
  EXPECT_EQ(j["convergence_time_s"], 8.5);
  EXPECT_EQ(j["rmse_error"], 9.5);
  EXPECT_EQ(j["rmse_joint"], 10.5);
  EXPECT_EQ(j["rmse_joint_generated"], 10.75);
  EXPECT_EQ(j["max_speed"], 11.5);
  EXPECT_EQ(j["error_source"], "truth");
  EXPECT_EQ(j["final_error_norm"], 12.5);
  EXPECT_EQ(j["oscillation_hz"], nlohmann::json({13.5, 14.5, 15.5, 16.5}));
  EXPECT_EQ(j["input_violations"], 17);
  EXPECT_EQ(j["state_violations"], 18);
  EXPECT_EQ(j["softened_steps"], 19);
  EXPECT_EQ(j["qp_solves"], 20);
  EXPECT_EQ(j["qp_solve_us_median"], 21.5);
  EXPECT_EQ(j["qp_solve_us_p99"], 22.5);
  EXPECT_EQ(j["faults"], 23);
  EXPECT_EQ(j["frames_coasted"], 24);
  EXPECT_EQ(j["max_coast_s"], 25.5);
  EXPECT_EQ(j["rejected_measurements"], 26);
  EXPECT_EQ(j["target_lost"], true);
  EXPECT_EQ(j["interrupted"], false);
  EXPECT_EQ(j["abort_reason"], "why");
  EXPECT_EQ(j["camera_mode"], "render");
  EXPECT_EQ(j["settling_time_s"], 36.5);
  EXPECT_EQ(j["limited_steps"], 37);
  EXPECT_EQ(
      j["phase_times"],
      nlohmann::json({{"acquire", 27.5}, {"servo", 28.5}, {"traverse", 29.5}, {"done", nullptr}}));
  EXPECT_EQ(j["gate_crossed"], true);
  EXPECT_EQ(j["gate_lateral_m"], 30.5);
  EXPECT_EQ(j["gate_vertical_m"], 31.5);
  EXPECT_EQ(j["servo_frames"], 40);
  EXPECT_EQ(j["servo_detected_frames"], 30);
  EXPECT_EQ(j["servo_detection_rate"], 0.75);
  EXPECT_EQ(j["detect_us_median"], 32.5);
  EXPECT_EQ(j["detect_us_p99"], 33.5);
  EXPECT_EQ(j["roi_detections"], 34);
  EXPECT_EQ(j["full_frame_detections"], 35);
  EXPECT_EQ(j["kf_pixel_noise_std"], 41.5);
  EXPECT_EQ(j["kf_updates"], 42);
  EXPECT_EQ(j["nis_mean"], 43.5);
  EXPECT_EQ(j["innovation_var"], nlohmann::json({43.1, 43.2, 43.3, 43.4}));
  EXPECT_EQ(j["innovation_lag1"], nlohmann::json({43.6, 43.7, 43.8, 43.9}));
  EXPECT_EQ(j["outliers_planted"], 44);
  EXPECT_EQ(j["outliers_fused"], 45);
  EXPECT_EQ(j["clean_rejected"], 46);
  EXPECT_EQ(j["meas_nees_median"], 47.5);
  EXPECT_EQ(j["corner_error_px_rms"], 48.5);
  EXPECT_EQ(j["corner_jitter_px"], 49.5);
  EXPECT_EQ(j["tag_out_of_view_frames"], 50);
  s.frames_read = 52;
  s.frames_skipped = 53;
  s.truncated = true;
  s.decode_us_median = 54.5;
  s.pipeline_us_median = 55.5;
  s.replay_fps = 56.5;
  const nlohmann::json r = s.toJson();
  EXPECT_EQ(r["frames_read"], 52);
  EXPECT_EQ(r["frames_skipped"], 53);
  EXPECT_EQ(r["truncated"], true);
  EXPECT_EQ(r["detection_rate"], 6.0 / 5.0);  // detected_frames / frames
  EXPECT_EQ(r["decode_us_median"], 54.5);
  EXPECT_EQ(r["pipeline_us_median"], 55.5);
  EXPECT_EQ(r["replay_fps"], 56.5);
  EXPECT_TRUE(j["detection_rate"].is_null());  // not a replay
  EXPECT_TRUE(j["link"].is_null());            // no autopilot link
  s.link.used = true;
  s.link.url = "udp://127.0.0.1:14580";
  s.link.arm = true;
  s.link.state = "stopped";
  s.link.fault = "silent";
  s.link.offboard = true;
  s.link.heartbeats_sent = 61;
  s.link.setpoints_sent = 62;
  s.link.zero_setpoints_stale = 63;
  s.link.commands_sent = 64;
  s.link.send_errors = 65;
  s.link.frames_heard = 66;
  s.link.crc_errors = 67;
  s.link.latency_ms_median = 68.5;
  s.link.latency_ms_p99 = 69.5;
  s.link.latency_ms_max = 70.5;
  s.link.image_age_ms_median = 71.5;
  s.link.frames_dropped = 72;
  s.link.frames_with_attitude = 73;
  s.link.frames_dropped_driver = 74;
  const nlohmann::json l = s.toJson()["link"];
  EXPECT_EQ(l["url"], "udp://127.0.0.1:14580");
  EXPECT_EQ(l["dry_run"], false);
  EXPECT_EQ(l["arm"], true);
  EXPECT_EQ(l["state"], "stopped");
  EXPECT_EQ(l["fault"], "silent");
  EXPECT_EQ(l["offboard"], true);
  EXPECT_EQ(l["heartbeats_sent"], 61);
  EXPECT_EQ(l["setpoints_sent"], 62);
  EXPECT_EQ(l["zero_setpoints_stale"], 63);
  EXPECT_EQ(l["commands_sent"], 64);
  EXPECT_EQ(l["send_errors"], 65);
  EXPECT_EQ(l["frames_heard"], 66);
  EXPECT_EQ(l["crc_errors"], 67);
  EXPECT_EQ(l["latency_ms_median"], 68.5);
  EXPECT_EQ(l["latency_ms_p99"], 69.5);
  EXPECT_EQ(l["latency_ms_max"], 70.5);
  EXPECT_EQ(l["image_age_ms_median"], 71.5);
  EXPECT_EQ(l["frames_dropped"], 72);
  EXPECT_EQ(l["frames_with_attitude"], 73);
  EXPECT_EQ(l["frames_dropped_driver"], 74);
  EXPECT_EQ(l.size(), 20u);  // every link key checked
  s.target = "gate";
  s.course.used = true;
  s.course.gates = 2;
  s.course.gates_crossed = 1;
  s.course.lap_time_s = 75.5;
  s.course.worst_lateral_m = 76.5;
  s.course.crossed = {true, false};
  s.course.time_s = {77.5, std::numeric_limits<double>::quiet_NaN()};
  s.course.lateral_m = {78.5, std::numeric_limits<double>::quiet_NaN()};
  s.course.vertical_m = {79.5, std::numeric_limits<double>::quiet_NaN()};
  const nlohmann::json t = s.toJson();
  EXPECT_EQ(t["target"], "gate");
  const nlohmann::json c = t["course"];
  EXPECT_EQ(c["gates"], 2);
  EXPECT_EQ(c["gates_crossed"], 1);
  EXPECT_EQ(c["lap_time_s"], 75.5);
  EXPECT_EQ(c["worst_lateral_m"], 76.5);
  EXPECT_EQ(c["crossed"], nlohmann::json({true, false}));
  EXPECT_EQ(c["time_s"], nlohmann::json({77.5, nullptr}));  // not reached: null
  EXPECT_EQ(c["lateral_m"], nlohmann::json({78.5, nullptr}));
  EXPECT_EQ(c["vertical_m"], nlohmann::json({79.5, nullptr}));
  EXPECT_EQ(c.size(), 8u);   // every course key checked
  EXPECT_EQ(r.size(), 66u);  // every key checked
}

TEST(RunSummary, UndefinedMetricsAreNullNeverNaN) {
  RunStats stats(control::MpcSettings{}, metrics::MetricsSettings{});
  pipeline::StepRecord blind;  // never detected, never servoing
  stats.add(blind, std::nullopt);
  RunSummary s;
  stats.fill(&s, 1.0 / 30.0, true);
  EXPECT_FALSE(s.rmse_error.has_value());
  EXPECT_FALSE(s.max_speed.has_value());
  const std::string text = s.toJson().dump();
  for (const char* bad : {"nan", "NaN", "inf"})
    EXPECT_EQ(text.find(bad), std::string::npos) << bad << " in " << text;
  EXPECT_TRUE(s.toJson()["rmse_error"].is_null());
  EXPECT_TRUE(s.toJson()["convergence_time_s"].is_null());
}

TEST(Percentile, IsTheNearestRank) {
  EXPECT_EQ(percentile({}, 0.5), 0.0);
  EXPECT_EQ(percentile({3.0, 1.0, 2.0}, 0.5), 2.0);
  EXPECT_EQ(percentile({1.0, 2.0, 3.0, 4.0}, 0.5), 2.0);
  EXPECT_EQ(percentile({1.0, 2.0, 3.0, 4.0}, 0.99), 4.0);
}

// The ends of the documented range p in [0, 1]: p = 0 is the smallest value, p = 1 the
// largest, and a p just above 0 is rank 1 (the smallest) too.
TEST(Percentile, ZeroIsTheSmallestValueAndOneTheLargest) {
  EXPECT_EQ(percentile({3.0, 1.0, 2.0}, 0.0), 1.0);
  EXPECT_EQ(percentile({3.0, 1.0, 2.0}, 1e-9), 1.0);
  EXPECT_EQ(percentile({3.0, 1.0, 2.0}, 1.0), 3.0);
  EXPECT_EQ(percentile({5.0}, 0.0), 5.0);
}

/// Gives every field of a record a value of its own (test-only visitor of fields()).
class DistinctFiller {
 public:
  void operator()(const RecordField&, std::string& v) { v = "text" + std::to_string(++n_); }
  void operator()(const RecordField&, EmptyIsNull<std::string> t) {
    t.text = "why" + std::to_string(++n_);
  }
  void operator()(const RecordField&, bool& v) { v = (++n_ % 2) == 0; }
  void operator()(const RecordField&, int& v) { v = ++n_; }
  void operator()(const RecordField&, uint64_t& v) { v = static_cast<uint64_t>(++n_); }
  void operator()(const RecordField&, double& v) { v = ++n_ + 0.25; }
  void operator()(const RecordField&, std::optional<double>& v) { v = ++n_ + 0.5; }
  void operator()(const RecordField&, std::optional<bool>& v) { v = (++n_ % 2) == 1; }
  void operator()(const RecordField&, Eigen::Vector4d& v) {
    for (int i = 0; i < 4; ++i) v[i] = ++n_ + 0.125;
  }
  void operator()(const RecordField&, std::vector<bool>& v) { v = {true, (++n_ % 2) == 0}; }
  void operator()(const RecordField&, std::vector<double>& v) { v = {++n_ + 0.75, ++n_ + 0.5}; }
  template <class S, class P>
  void section(const RecordField&, S& sub, P&& present) {
    if constexpr (std::is_same_v<P, bool&>) present = true;
    S::fields(sub, *this);
  }

 private:
  int n_{0};
};

// The JSON reader and writer are visitors of one list: whatever toJson writes, fromJson
// reads back into the same fields (every key, the link object included).
TEST(RunSummary, FromJsonReadsBackEveryFieldToJsonWrote) {
  RunSummary s;
  DistinctFiller fill;
  RunSummary::fields(s, fill);
  ASSERT_TRUE(s.link.used);
  const nlohmann::json j = s.toJson();
  const RunSummary back = RunSummary::fromJson(j);
  EXPECT_EQ(back.toJson(), j);
  EXPECT_EQ(back.settling_time_s, s.settling_time_s);
  EXPECT_NE(back.settling_time_s, back.convergence_time_s);
  EXPECT_EQ(back.abort_reason, s.abort_reason);
  EXPECT_EQ(back.link.url, s.link.url);
  EXPECT_EQ(back.phase_times.done, s.phase_times.done);
  RunSummary none;  // no link, no abort: null in the JSON, empty when read back
  const RunSummary none_back = RunSummary::fromJson(none.toJson());
  EXPECT_FALSE(none_back.link.used);
  EXPECT_TRUE(none_back.abort_reason.empty());
}

TEST(RunSummary, FromJsonNamesAMissingOrMistypedKey) {
  nlohmann::json j = RunSummary{}.toJson();
  j.erase("settling_time_s");
  try {
    (void)RunSummary::fromJson(j);
    FAIL() << "a summary without settling_time_s was read";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("settling_time_s: missing"), std::string::npos)
        << e.what();
  }
  j = RunSummary{}.toJson();
  j["frames"] = "many";
  try {
    (void)RunSummary::fromJson(j);
    FAIL() << "a text in frames was read";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("frames: must be an integer"), std::string::npos)
        << e.what();
  }
}

/// The text between `<!-- begin NAME -->` and `<!-- end NAME -->` lines of a document.
std::string docSection(const std::string& doc, const std::string& name) {
  const std::string begin = "<!-- begin " + name + " -->\n", end = "<!-- end " + name + " -->";
  const size_t a = doc.find(begin), b = doc.find(end);
  if (a == std::string::npos || b == std::string::npos || b < a) return "(no section " + name + ")";
  return doc.substr(a + begin.size(), b - a - begin.size());
}

std::string withSection(std::string doc, const std::string& name, const std::string& text) {
  const std::string begin = "<!-- begin " + name + " -->\n", end = "<!-- end " + name + " -->";
  const size_t a = doc.find(begin), b = doc.find(end);
  if (a == std::string::npos || b == std::string::npos || b < a) return doc;
  return doc.replace(a + begin.size(), b - a - begin.size(), text);
}

// docs/outputs.md documents every steps.csv column and summary.json key, as the field
// lists describe them. Regenerate with TCMPC_UPDATE_DOCS=1 build/tests/records_test
// --gtest_filter=OutputsDoc.*
TEST(OutputsDoc, ListsEveryStepsColumnAndSummaryKeyAsTheFieldListsDo) {
  const fs::path p = fs::path(TCMPC_SOURCE_DIR) / "docs" / "outputs.md";
  std::string doc = slurp(p);
  ASSERT_FALSE(doc.empty()) << p << " is missing";
  if (std::getenv("TCMPC_UPDATE_DOCS")) {
    doc = withSection(doc, "steps.csv columns", stepColumnsMarkdown());
    doc = withSection(doc, "summary.json keys", summaryKeysMarkdown());
    std::ofstream(p, std::ios::binary) << doc;
  }
  EXPECT_EQ(docSection(doc, "steps.csv columns"), stepColumnsMarkdown())
      << p << " is out of date: regenerate it (see this test's comment)";
  EXPECT_EQ(docSection(doc, "summary.json keys"), summaryKeysMarkdown())
      << p << " is out of date: regenerate it (see this test's comment)";
  // Every column is in the header, in the same order.
  std::string names;
  for (const StepColumn& c : stepColumns()) names += std::string(names.empty() ? "" : ",") + c.name;
  EXPECT_EQ(StepsCsvWriter::header(), names + "\n");
}

// Settling and convergence are different times: GIVEN an error that dips below the
// threshold, rises above it and only then stays below, THEN the summary's settling time
// is the later crossing and its convergence time the first.
TEST(RunStats, SettlingTimeIsTheLastCrossingAndConvergenceTheFirst) {
  RunStats stats(control::MpcSettings{}, metrics::MetricsSettings{});
  const double ts = 0.1;
  const std::vector<double> norms = {0.5, 0.3, 0.05, 0.2, 0.3, 0.08, 0.05, 0.02};
  for (size_t k = 0; k < norms.size(); ++k) {
    pipeline::StepRecord r;
    r.t = k * ts;
    r.frame = static_cast<int>(k);
    r.servoing = true;
    r.detected = true;
    stats.add(r, Eigen::Vector4d(norms[k], 0, 0, 0));
  }
  RunSummary s;
  stats.fill(&s, ts, true);
  ASSERT_TRUE(s.convergence_time_s && s.settling_time_s);
  EXPECT_NEAR(*s.convergence_time_s, 0.2, 1e-9);
  EXPECT_NEAR(*s.settling_time_s, 0.5, 1e-9);
  EXPECT_EQ(RunSummary::fromJson(s.toJson()).settling_time_s, s.settling_time_s);
}

TEST(RunFolder, ASecondWriterIsRefusedNamingTheHolder) {
  const fs::path d = freshDir("busy");
  const RunFolder first(d.string());
  try {
    const RunFolder second(d.string());
    FAIL() << "two writers opened one run folder";
  } catch (const FolderBusy& e) {
    EXPECT_NE(std::string(e.what()).find("pid " + std::to_string(::getpid())), std::string::npos)
        << e.what();
  }
}

TEST(RunFolder, TheLockIsReleasedWhenTheRunEnds) {
  const fs::path d = freshDir("released");
  { const RunFolder first(d.string()); }
  EXPECT_NO_THROW(const RunFolder again(d.string()));
}

TEST(RunFolder, AnEarlierLiveRunsAutopilotLogIsRemoved) {
  const fs::path d = freshDir("autopilot");
  fs::create_directories(d);
  touch(d / "autopilot.csv");
  const RunFolder folder(d.string());
  EXPECT_FALSE(fs::exists(d / "autopilot.csv"));
}

}  // namespace
}  // namespace tcmpc::runner
