// The typed summary of one run (summary.json; docs/outputs.md). Its fields are listed once,
// in `fields()`, with key, unit and meaning, as the settings are (common/params.h): the
// JSON writer, the reader compare uses and the document are visitors of that list, so a
// key cannot be written but not read, or exist but not be documented.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <type_traits>
#include <vector>

namespace tcmpc::runner {

/// Describes one record field: its key, unit ("" for none) and meaning.
struct RecordField {
  const char* key;
  const char* unit;
  const char* meaning;
};

/// A text field whose empty value is written as null ("no fault").
template <class Str>
struct EmptyIsNull {
  Str& text;
};
template <class Str>
EmptyIsNull<Str> emptyIsNull(Str& s) {
  return {s};
}

/// When each mission phase began (mission.h), s; null: not reached.
struct PhaseTimes {
  std::optional<double> acquire{}, servo{}, traverse{}, done{};

  template <class S, class V>
  static void fields(S& s, V& v) {
    v({"acquire", "s", "start of the acquire phase (hover until the tag is seen)"}, s.acquire);
    v({"servo", "s", "start of the servo phase (the controller runs)"}, s.servo);
    v({"traverse", "s", "start of the traverse (flying through the gate)"}, s.traverse);
    v({"done", "s", "start of the final hover"}, s.done);
  }
};

/// A course of gates (sim.course); `used` false without one (JSON null). The per-gate
/// lists are in the course's order; a gate not reached has crossed false and null values.
struct CourseSummary {
  bool used{false};
  int gates{0};
  int gates_crossed{0};
  std::optional<double> lap_time_s{};
  std::optional<double> worst_lateral_m{};
  std::vector<bool> crossed{};
  std::vector<double> time_s{};     // NaN (null): the gate's plane was not reached
  std::vector<double> lateral_m{};
  std::vector<double> vertical_m{};
  template <class S, class V>
  static void fields(S& s, V& v) {
    v({"gates", "", "gates in the course"}, s.gates);
    v({"gates_crossed", "", "gates crossed inside their opening"}, s.gates_crossed);
    v({"lap_time_s", "s", "time of the last gate's crossing (null: not every gate was crossed)"},
      s.lap_time_s);
    v({"worst_lateral_m", "m", "largest |lateral miss| over the gates reached (null: none)"},
      s.worst_lateral_m);
    v({"crossed", "", "per gate: crossed its plane inside the opening"}, s.crossed);
    v({"time_s", "s", "per gate: time of the crossing (null: its plane not reached)"}, s.time_s);
    v({"lateral_m", "m", "per gate: body centre right of the opening centre at the crossing"},
      s.lateral_m);
    v({"vertical_m", "m", "per gate: body centre below the opening centre at the crossing"},
      s.vertical_m);
  }
};

/// The autopilot link of a run (live, replay --px4); `used` false elsewhere (JSON null).
struct LinkSummary {
  bool used{false};
  std::string url{};
  bool dry_run{false};
  bool arm{false};
  std::string state{};
  std::string fault{};
  bool offboard{false};
  uint64_t heartbeats_sent{0}, setpoints_sent{0}, zero_setpoints_stale{0}, commands_sent{0};
  uint64_t send_errors{0};
  uint64_t frames_heard{0}, crc_errors{0};
  std::optional<double> latency_ms_median{}, latency_ms_p99{}, latency_ms_max{};
  std::optional<double> image_age_ms_median{};
  int frames_dropped{0};
  int frames_dropped_driver{0};
  int frames_with_attitude{0};

  template <class S, class V>
  static void fields(S& s, V& v) {
    v({"url", "", "udp://HOST:PORT of the autopilot (\"\" in a dry run)"}, s.url);
    v({"dry_run", "", "nothing was sent"}, s.dry_run);
    v({"arm", "", "OFFBOARD and arming were requested (--arm)"}, s.arm);
    v({"state", "", "the offboard session's state at the end"}, s.state);
    v({"fault", "", "why the link ended early (null: it did not)"}, emptyIsNull(s.fault));
    v({"offboard", "", "a HEARTBEAT of the autopilot said OFFBOARD at some point"}, s.offboard);
    v({"heartbeats_sent", "", "HEARTBEAT messages sent"}, s.heartbeats_sent);
    v({"setpoints_sent", "", "velocity setpoints sent (commands, repeats and zeros)"},
      s.setpoints_sent);
    v({"zero_setpoints_stale", "", "setpoints sent as zero because the command was stale"},
      s.zero_setpoints_stale);
    v({"commands_sent", "", "COMMAND_LONG messages sent (mode, arm)"}, s.commands_sent);
    v({"send_errors", "", "datagrams the socket refused"}, s.send_errors);
    v({"frames_heard", "", "MAVLink frames parsed from the autopilot"}, s.frames_heard);
    v({"crc_errors", "", "frames from the autopilot dropped for a bad CRC"}, s.crc_errors);
    v({"latency_ms_median", "ms", "capture -> setpoint left the socket, median (null: --no-timing)"},
      s.latency_ms_median);
    v({"latency_ms_p99", "ms", "the same, 99th percentile"}, s.latency_ms_p99);
    v({"latency_ms_max", "ms", "the same, largest"}, s.latency_ms_max);
    v({"image_age_ms_median", "ms", "capture -> the pipeline started on the frame, median"},
      s.image_age_ms_median);
    v({"frames_dropped", "", "camera frames not processed: replaced by a newer one, or dropped by the driver"},
      s.frames_dropped);
    v({"frames_dropped_driver", "", "of them, the driver's (gaps in its V4L2 sequence numbers)"},
      s.frames_dropped_driver);
    v({"frames_with_attitude", "", "frames levelled with ATTITUDE's roll and pitch"},
      s.frames_with_attitude);
  }
};

struct RunSummary {
  std::string controller{};
  bool kf{false};
  std::string kf_input{"commands"};
  int seed{0};
  std::string scenario{};
  std::string camera_mode{};
  std::string target{"apriltag"};
  std::string error_source{};
  double duration_s{0.0};
  int frames{0};
  int detected_frames{0};
  int servoing_frames{0};
  std::optional<double> convergence_time_s{};
  std::optional<double> settling_time_s{};
  std::optional<double> rmse_error{};
  std::optional<double> rmse_joint{};
  std::optional<double> rmse_joint_generated{};
  std::optional<double> max_speed{};
  std::optional<double> final_error_norm{};
  Eigen::Vector4d oscillation_hz{Eigen::Vector4d::Zero()};
  int input_violations{0};
  int limited_steps{0};
  int state_violations{0};
  int softened_steps{0};
  std::size_t qp_solves{0};
  double qp_solve_us_median{0.0};
  double qp_solve_us_p99{0.0};
  int faults{0};
  int frames_coasted{0};
  double max_coast_s{0.0};
  int rejected_measurements{0};
  bool target_lost{false};
  double kf_pixel_noise_std{0.0};
  int kf_updates{0};
  std::optional<double> nis_mean{};
  Eigen::Vector4d innovation_var{Eigen::Vector4d::Zero()};
  Eigen::Vector4d innovation_lag1{Eigen::Vector4d::Zero()};
  int outliers_planted{0};
  int outliers_fused{0};
  int clean_rejected{0};
  std::optional<double> meas_nees_median{};
  std::optional<double> corner_error_px_rms{};
  std::optional<double> corner_jitter_px{};
  PhaseTimes phase_times{};
  std::optional<bool> gate_crossed{};
  std::optional<double> gate_lateral_m{}, gate_vertical_m{};
  CourseSummary course{};
  int servo_frames{0};
  int servo_detected_frames{0};
  std::optional<double> servo_detection_rate{};  // derived: deriveRates()
  int tag_out_of_view_frames{0};
  double detect_us_median{0.0};
  double detect_us_p99{0.0};
  int roi_detections{0};
  int full_frame_detections{0};
  int frames_read{0};
  int frames_skipped{0};
  bool truncated{false};
  std::optional<double> detection_rate{};  // derived: deriveRates()
  double decode_us_median{0.0};
  double pipeline_us_median{0.0};
  double replay_fps{0.0};
  LinkSummary link{};
  bool interrupted{false};
  std::string abort_reason{};

  /// The one list of summary.json's keys (see the file comment).
  template <class S, class V>
  static void fields(S& s, V& v) {
    identity(s, v);
    metrics(s, v);
    estimator(s, v);
    mission(s, v);
    io(s, v);
    v.section({"link", "", "the autopilot link (live, replay --px4; null elsewhere)"}, s.link,
              s.link.used);
    v({"interrupted", "", "SIGINT/SIGTERM ended the run (after a hover command)"},
      s.interrupted);
    v({"abort_reason", "", "why the run was stopped early (null: it was not)"},
      emptyIsNull(s.abort_reason));
  }

  /// detection_rate and servo_detection_rate from the counts (before writing).
  void deriveRates();

  /// The summary.json object. NaN never appears: undefined values are null.
  nlohmann::json toJson() const;
  /// The summary of a summary.json object. @throws std::invalid_argument naming the key
  /// that is missing or of the wrong type.
  static RunSummary fromJson(const nlohmann::json& j);

 private:
  template <class S, class V>
  static void identity(S& s, V& v) {
    v({"controller", "", "control.controller: ibvs, mpc, mpc1, mpc2 or tcmpc"}, s.controller);
    v({"kf", "", "the Kalman filter ran"}, s.kf);
    v({"kf_input", "", "what the filter predicted with: commands (ours, flown), flown (a recording's), none (constant feature rate)"},
      s.kf_input);
    v({"seed", "", "sim.seed"}, s.seed);
    v({"scenario", "", "sim.scenario (simulate), replay, live or live sim"}, s.scenario);
    v({"camera_mode", "", "sim.camera_mode (\"\" outside simulation)"}, s.camera_mode);
    v({"target", "", "target.kind: apriltag or gate (what was detected and servoed on)"},
      s.target);
    v({"error_source", "", "truth: metrics on the true feature error; measured: on the filter's"},
      s.error_source);
    v({"duration_s", "s", "frames x control.ts"}, s.duration_s);
    v({"frames", "", "frames run (fewer than planned when interrupted or aborted)"}, s.frames);
    v({"detected_frames", "", "frames with a measurement of q"}, s.detected_frames);
    v({"servoing_frames", "", "frames where the controller ran"}, s.servoing_frames);
  }
  template <class S, class V>
  static void metrics(S& s, V& v) {
    v({"convergence_time_s", "s", "first time |e| < metrics.threshold in the servo phase (null: never)"},
      s.convergence_time_s);
    v({"settling_time_s", "s", "time after which |e| stays below the threshold (null: never)"},
      s.settling_time_s);
    v({"rmse_error", "", "RMSE of |e| over the servo phase (the paper's RMSE_e)"}, s.rmse_error);
    v({"rmse_joint", "", "RMSE of (e, v) over the servo phase, v the translational command flown (after the limiter)"},
      s.rmse_joint);
    v({"rmse_joint_generated", "",
       "the same with the command the controller generated (before the limiter): the paper's RMSE_joint"},
      s.rmse_joint_generated);
    v({"max_speed", "m/s", "largest translational speed commanded in the servo phase"},
      s.max_speed);
    v({"final_error_norm", "", "|e| at the last scored frame"}, s.final_error_norm);
    v({"oscillation_hz", "1/s", "sign changes per second of (vx, vy, vz, wz)"}, s.oscillation_hz);
    v({"input_violations", "", "servo frames whose command left the input bounds"},
      s.input_violations);
    v({"limited_steps", "", "servo frames whose command the safety limiter reduced"},
      s.limited_steps);
    v({"state_violations", "", "servo frames whose scored error left the state bounds"},
      s.state_violations);
    v({"softened_steps", "", "QPs solved with softened constraints"}, s.softened_steps);
    v({"qp_solves", "", "QPs solved"}, s.qp_solves);
    v({"qp_solve_us_median", "us", "QP solve time, median (0 with --no-timing)"},
      s.qp_solve_us_median);
    v({"qp_solve_us_p99", "us", "QP solve time, 99th percentile (0 with --no-timing)"},
      s.qp_solve_us_p99);
    v({"faults", "", "frames with a fault (interruption excluded)"}, s.faults);
  }
  template <class S, class V>
  static void estimator(S& s, V& v) {
    v({"frames_coasted", "", "frames commanded from the filter's prediction"}, s.frames_coasted);
    v({"max_coast_s", "s", "longest run of coasted frames"}, s.max_coast_s);
    v({"rejected_measurements", "", "detections the filter's gate rejected"},
      s.rejected_measurements);
    v({"target_lost", "", "the filter declared the target lost at some point"}, s.target_lost);
    v({"kf_pixel_noise_std", "px", "corner noise the filter assumed (pixels model)"},
      s.kf_pixel_noise_std);
    v({"kf_updates", "", "measurements the filter fused"}, s.kf_updates);
    v({"nis_mean", "", "their mean NIS (4 when the noise models are right)"}, s.nis_mean);
    v({"innovation_var", "", "their normalised innovations' mean square per feature (1: right; 0: none)"},
      s.innovation_var);
    v({"innovation_lag1", "", "their lag-1 autocorrelation over consecutive updates (0: white)"},
      s.innovation_lag1);
    v({"outliers_planted", "", "simulation: detections with a corner displaced by sim.loss"},
      s.outliers_planted);
    v({"outliers_fused", "", "simulation: of them, fused by the filter"}, s.outliers_fused);
    v({"clean_rejected", "", "simulation: clean detections the gate rejected while acquiring or servoing"},
      s.clean_rejected);
    v({"meas_nees_median", "", "simulation: median (z - q_true)' R^-1 (z - q_true) (3.36 when R is right)"},
      s.meas_nees_median);
    v({"corner_error_px_rms", "px", "simulation: detected minus true corners, rms per axis"},
      s.corner_error_px_rms);
    v({"corner_jitter_px", "px", "simulation: their frame-to-frame part (robust std / sqrt 2)"},
      s.corner_jitter_px);
  }
  template <class S, class V>
  static void mission(S& s, V& v) {
    v.section({"phase_times", "s", "when each mission phase began (null: not reached)"},
              s.phase_times, true);
    v({"gate_crossed", "", "crossed the gate plane inside the opening (null: no gate or not reached; a course: every gate)"},
      s.gate_crossed);
    v({"gate_lateral_m", "m", "body centre right of the opening centre at the crossing (a course: the worst gate's)"},
      s.gate_lateral_m);
    v({"gate_vertical_m", "m", "body centre below the opening centre at the crossing (a course: that gate's)"},
      s.gate_vertical_m);
    v.section({"course", "", "the course of gates (sim.course; null without one)"}, s.course,
              s.course.used);
    v({"servo_frames", "", "frames in the servo phase"}, s.servo_frames);
    v({"servo_detected_frames", "", "of them, with a detection"}, s.servo_detected_frames);
    v({"servo_detection_rate", "", "servo_detected_frames / servo_frames (null: none)"},
      s.servo_detection_rate);
    v({"tag_out_of_view_frames", "", "simulation: servo frames with the tag not wholly in view"},
      s.tag_out_of_view_frames);
  }
  template <class S, class V>
  static void io(S& s, V& v) {
    v({"detect_us_median", "us", "detector time per image, median (0: no images or --no-timing)"},
      s.detect_us_median);
    v({"detect_us_p99", "us", "detector time per image, 99th percentile"}, s.detect_us_p99);
    v({"roi_detections", "", "detections found in the region of interest"}, s.roi_detections);
    v({"full_frame_detections", "", "detections found in the whole frame"},
      s.full_frame_detections);
    v({"frames_read", "", "replay, live: frames the source delivered (replay: in --start..--end)"},
      s.frames_read);
    v({"frames_skipped", "", "replay: of them, unreadable (skipped with a warning)"},
      s.frames_skipped);
    v({"truncated", "", "replay: the recording ends inside a record (cut short): what followed is lost"},
      s.truncated);
    v({"detection_rate", "", "replay, live: detected_frames / frames (null elsewhere)"},
      s.detection_rate);
    v({"decode_us_median", "us", "replay: decoding time per frame, median (0: --no-timing)"},
      s.decode_us_median);
    v({"pipeline_us_median", "us", "features + filter + control per frame, median (0: --no-timing)"},
      s.pipeline_us_median);
    v({"replay_fps", "1/s", "replay: frames per second of wall time (0: --no-timing)"},
      s.replay_fps);
  }
};

/// The summary.json keys as markdown table rows (`| key | unit | meaning |`), nested
/// objects' keys dotted (`link.url`): docs/outputs.md holds them.
std::string summaryKeysMarkdown();

}  // namespace tcmpc::runner
