// The typed summary of one run (summary.json, DESIGN section 10). The CLI printout and the
// tests read this struct; toJson() is the only place the JSON keys are spelled.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

namespace tcmpc::runner {

/// The autopilot link of a run (live, replay --px4); `used` false elsewhere (JSON null).
struct LinkSummary {
  bool used{false};
  std::string url{};  // udp://HOST:PORT ("" in a dry run)
  bool dry_run{false};
  bool arm{false};
  std::string state{};   // the session's state at the end (stopped, ...)
  std::string fault{};   // why the link ended early ("" when it did not)
  bool offboard{false};  // the autopilot reported OFFBOARD at some point
  uint64_t heartbeats_sent{0}, setpoints_sent{0}, zero_setpoints_stale{0}, commands_sent{0};
  uint64_t send_errors{0};
  uint64_t frames_heard{0}, crc_errors{0};  // autopilot frames parsed, and dropped for CRC
  /// Per camera frame: capture -> setpoint left the socket, and capture -> processing
  /// starts, ms (median, p99, max; null with --no-timing or no frame).
  std::optional<double> latency_ms_median{}, latency_ms_p99{}, latency_ms_max{};
  std::optional<double> image_age_ms_median{};
  int frames_dropped{0};        // camera frames replaced by a newer one before processing,
                                // plus those the driver dropped (V4L2 sequence gaps)
  int frames_dropped_driver{0};  // of which the driver's (gaps in its sequence numbers)
  int frames_with_attitude{0};  // frames whose roll and pitch came from ATTITUDE
  nlohmann::json toJson() const;
};

struct RunSummary {
  std::string controller{};  // control.controller
  bool kf{false};            // the Kalman filter ran
  std::string kf_input{"commands"};  // what it predicted with: commands | flown | none
  int seed{0};               // sim.seed
  std::string scenario{};    // sim.scenario
  double duration_s{0.0};    // frames * control.ts, s
  int frames{0};             // frames run (fewer than planned when interrupted or aborted)
  int detected_frames{0};
  int servoing_frames{0};  // frames where the controller ran
  /// Metrics over the servoing phase (paper Sec. 3, metrics::RunMetrics); nullopt when
  /// not defined (never converged; no servoing frame with a known error).
  std::optional<double> convergence_time_s{};
  std::optional<double> settling_time_s{};  // |e| stays below the threshold from then on
  std::optional<double> rmse_error{};
  std::optional<double> rmse_joint{};
  std::optional<double> max_speed{};  // m/s
  std::string error_source{};         // "truth": metrics on the true feature error
  std::optional<double> final_error_norm{};
  Eigen::Vector4d oscillation_hz{Eigen::Vector4d::Zero()};  // (vx, vy, vz, wz), 1/s
  int input_violations{0};
  int limited_steps{0};  // servo frames whose command the 1 m/s safety limiter reduced
  int state_violations{0};
  int softened_steps{0};
  std::size_t qp_solves{0};
  double qp_solve_us_median{0.0};  // 0 with --no-timing
  double qp_solve_us_p99{0.0};
  int faults{0};  // frames with a fault (interruption excluded)
  int frames_coasted{0};
  double max_coast_s{0.0};  // longest run of coasted frames, s
  int rejected_measurements{0};
  bool target_lost{false};
  /// Estimator consistency (DESIGN section 7), frames before the mission is done.
  double kf_pixel_noise_std{0.0};    // corner noise the filter assumed (pixels model), px
  int kf_updates{0};                 // measurements the filter fused (gate passed)
  std::optional<double> nis_mean{};  // their mean NIS: 4 (the dof) when Q and R are right
  /// Simulator only (against the truth at capture time):
  int outliers_planted{0};  // detections with a corner displaced by sim.loss
  int outliers_fused{0};    // of them, fused by the filter (or a (re)start on one)
  int clean_rejected{0};    // detections without a planted outlier that the gate rejected
  /// Median of (z - q_true)' R^-1 (z - q_true) over clean detections: 3.36 (the median of
  /// chi-square with 4 dof) when R describes the measurement noise.
  std::optional<double> meas_nees_median{};
  /// The detector's corner error against the true projection in the servo phase, px per
  /// axis: rms (gross errors included), and its frame-to-frame part (robust std of the
  /// change between consecutive frames / sqrt 2), the white noise the filter sees.
  std::optional<double> corner_error_px_rms{};
  std::optional<double> corner_jitter_px{};
  /// The mission (mission.h): when each phase began, s (null: not reached), and whether
  /// the vehicle crossed the gate plane inside the opening (gate scenario; null: it did
  /// not reach the plane or the scene has no gate).
  std::string camera_mode{};  // sim.camera_mode ("" outside simulation)
  std::optional<double> phase_acquire_s{}, phase_servo_s{}, phase_traverse_s{}, phase_done_s{};
  std::optional<bool> gate_crossed{};
  std::optional<double> gate_lateral_m{}, gate_vertical_m{};  // body centre off the opening
                                                              // centre at the crossing, m
  int servo_frames{0};                                        // frames in the servo phase
  int servo_detected_frames{0};                               // of them, with a detection
  int tag_out_of_view_frames{0};  // of them, the tag not wholly in the image (simulation)
  double detect_us_median{0.0};  // the detector's time per image, us (0: no images or
  double detect_us_p99{0.0};     // --no-timing)
  int roi_detections{0};         // detections found in the region of interest
  int full_frame_detections{0};  // and in the whole frame
  /// Replay only (0 elsewhere): frames the source delivered between --start and --end,
  /// of them unreadable (skipped with a warning); detection_rate in the JSON is
  /// detected_frames over the frames processed. Stage times per frame, median, us (0 with
  /// --no-timing): decoding (on the reader thread), features + filter + control; and the
  /// frames per second of wall time.
  int frames_read{0};
  int frames_skipped{0};
  double decode_us_median{0.0};
  double pipeline_us_median{0.0};
  double replay_fps{0.0};
  LinkSummary link{};
  bool interrupted{false};     // SIGINT/SIGTERM ended the run (after a hover command)
  std::string abort_reason{};  // non-empty: the run was stopped early for this reason

  /// The summary.json object. NaN never appears: undefined values are null.
  nlohmann::json toJson() const;
};

}  // namespace tcmpc::runner
