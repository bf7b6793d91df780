#include "tcmpc/runner/summary.h"

#include <cmath>

namespace tcmpc::runner {
namespace {

nlohmann::json orNull(const std::optional<double>& v) {
  if (!v || !std::isfinite(*v)) return nullptr;
  return *v;
}

}  // namespace

nlohmann::json LinkSummary::toJson() const {
  if (!used) return nullptr;
  nlohmann::json j;
  j["url"] = url;
  j["dry_run"] = dry_run;
  j["arm"] = arm;
  j["state"] = state;
  j["fault"] = fault.empty() ? nlohmann::json(nullptr) : nlohmann::json(fault);
  j["offboard"] = offboard;
  j["heartbeats_sent"] = heartbeats_sent;
  j["setpoints_sent"] = setpoints_sent;
  j["zero_setpoints_stale"] = zero_setpoints_stale;
  j["commands_sent"] = commands_sent;
  j["send_errors"] = send_errors;
  j["frames_heard"] = frames_heard;
  j["crc_errors"] = crc_errors;
  j["latency_ms_median"] = orNull(latency_ms_median);
  j["latency_ms_p99"] = orNull(latency_ms_p99);
  j["latency_ms_max"] = orNull(latency_ms_max);
  j["image_age_ms_median"] = orNull(image_age_ms_median);
  j["frames_dropped"] = frames_dropped;
  j["frames_dropped_driver"] = frames_dropped_driver;
  j["frames_with_attitude"] = frames_with_attitude;
  return j;
}

nlohmann::json RunSummary::toJson() const {
  nlohmann::json s;
  s["controller"] = controller;
  s["kf"] = kf;
  s["kf_input"] = kf_input;
  s["seed"] = seed;
  s["scenario"] = scenario;
  s["duration_s"] = duration_s;
  s["frames"] = frames;
  s["detected_frames"] = detected_frames;
  s["servoing_frames"] = servoing_frames;
  s["convergence_time_s"] = orNull(convergence_time_s);
  s["settling_time_s"] = orNull(settling_time_s);
  s["rmse_error"] = orNull(rmse_error);
  s["rmse_joint"] = orNull(rmse_joint);
  s["max_speed"] = orNull(max_speed);
  s["error_source"] = error_source;
  s["final_error_norm"] = orNull(final_error_norm);
  s["oscillation_hz"] = {oscillation_hz[0], oscillation_hz[1], oscillation_hz[2],
                         oscillation_hz[3]};
  s["input_violations"] = input_violations;
  s["limited_steps"] = limited_steps;
  s["frames_read"] = frames_read;
  s["frames_skipped"] = frames_skipped;
  s["detection_rate"] = frames_read > 0 && frames > 0
                            ? nlohmann::json(static_cast<double>(detected_frames) / frames)
                            : nlohmann::json(nullptr);
  s["decode_us_median"] = decode_us_median;
  s["pipeline_us_median"] = pipeline_us_median;
  s["replay_fps"] = replay_fps;
  s["kf_pixel_noise_std"] = kf_pixel_noise_std;
  s["kf_updates"] = kf_updates;
  s["nis_mean"] = orNull(nis_mean);
  s["outliers_planted"] = outliers_planted;
  s["outliers_fused"] = outliers_fused;
  s["clean_rejected"] = clean_rejected;
  s["meas_nees_median"] = orNull(meas_nees_median);
  s["corner_error_px_rms"] = orNull(corner_error_px_rms);
  s["corner_jitter_px"] = orNull(corner_jitter_px);
  s["state_violations"] = state_violations;
  s["softened_steps"] = softened_steps;
  s["qp_solves"] = qp_solves;
  s["qp_solve_us_median"] = qp_solve_us_median;
  s["qp_solve_us_p99"] = qp_solve_us_p99;
  s["faults"] = faults;
  s["frames_coasted"] = frames_coasted;
  s["max_coast_s"] = max_coast_s;
  s["rejected_measurements"] = rejected_measurements;
  s["target_lost"] = target_lost;
  s["camera_mode"] = camera_mode;
  s["phase_times"] = {{"acquire", orNull(phase_acquire_s)},
                      {"servo", orNull(phase_servo_s)},
                      {"traverse", orNull(phase_traverse_s)},
                      {"done", orNull(phase_done_s)}};
  s["gate_crossed"] = gate_crossed ? nlohmann::json(*gate_crossed) : nlohmann::json(nullptr);
  s["gate_lateral_m"] = orNull(gate_lateral_m);
  s["gate_vertical_m"] = orNull(gate_vertical_m);
  s["servo_frames"] = servo_frames;
  s["servo_detected_frames"] = servo_detected_frames;
  s["tag_out_of_view_frames"] = tag_out_of_view_frames;
  s["servo_detection_rate"] =
      servo_frames > 0 ? nlohmann::json(static_cast<double>(servo_detected_frames) / servo_frames)
                       : nlohmann::json(nullptr);
  s["detect_us_median"] = detect_us_median;
  s["detect_us_p99"] = detect_us_p99;
  s["roi_detections"] = roi_detections;
  s["full_frame_detections"] = full_frame_detections;
  s["link"] = link.toJson();
  s["interrupted"] = interrupted;
  s["abort_reason"] = abort_reason.empty() ? nlohmann::json(nullptr) : nlohmann::json(abort_reason);
  return s;
}

}  // namespace tcmpc::runner
