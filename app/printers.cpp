#include "printers.h"

#include <cstdio>
#include <iostream>

namespace tcmpc::cli {

std::string fmt(const std::optional<double>& v, const char* format) {
  if (!v) return "n/a";  // not defined for this run
  char buf[64];
  std::snprintf(buf, sizeof buf, format, *v);
  return buf;
}

namespace {

/// What was detected, as the lines below name it: "tag" or "gate".
const char* targetNoun(const runner::RunSummary& s) { return s.target == "gate" ? "gate" : "tag"; }

/// A course's line: gates crossed, lap time, worst lateral miss.
void printCourse(const runner::RunSummary& s) {
  const runner::CourseSummary& c = s.course;
  if (!c.used) return;
  std::cout << "  course             " << c.gates_crossed << " of " << c.gates
            << " gates crossed, lap " << fmt(c.lap_time_s, "%.2f") << " s, worst lateral miss "
            << fmt(c.worst_lateral_m, "%.3f") << " m\n";
}

/// The Kalman filter's lines (runs with the filter on).
void printFilter(const runner::RunSummary& s) {
  if (!s.kf) return;
  std::cout << "  frames coasted     " << s.frames_coasted << " (longest "
            << fmt(s.max_coast_s, "%.2f") << " s), rejected measurements "
            << s.rejected_measurements << ", target lost " << (s.target_lost ? "yes" : "no")
            << "\n";
  if (s.nis_mean) {
    // NIS: 4 when the noise models are right (chi-square with 4 degrees of freedom).
    std::cout << "  filter NIS         mean " << fmt(*s.nis_mean, "%.2f") << " over "
              << s.kf_updates << " updates (4 when consistent)";
    if (s.kf_pixel_noise_std > 0.0)
      std::cout << ", corner noise " << fmt(s.kf_pixel_noise_std, "%.3f") << " px";
    if (s.outliers_planted > 0)
      std::cout << "; planted outliers fused " << s.outliers_fused << " of "
                << s.outliers_planted;
    std::cout << "\n";
  }
}

/// The mission's phases, the gate, faults and what to check when nothing was servoed.
void printOutcome(const runner::RunSummary& s) {
  std::cout << "  phases (start, s)  acquire " << fmt(s.phase_times.acquire, "%.2f") << ", servo "
            << fmt(s.phase_times.servo, "%.2f") << ", traverse " << fmt(s.phase_times.traverse, "%.2f")
            << ", done " << fmt(s.phase_times.done, "%.2f") << "\n";
  printCourse(s);
  if (s.gate_crossed && !s.course.used) {
    std::cout << "  gate crossed       " << (*s.gate_crossed ? "yes" : "no");
    if (s.gate_lateral_m) {
      std::cout << " (" << fmt(s.gate_lateral_m, "%+.3f") << " m right, "
                << fmt(s.gate_vertical_m, "%+.3f") << " m low of the opening centre)";
    }
    std::cout << "\n";
  }
  if (s.faults > 0) std::cout << "  faults             " << s.faults << " frames (see steps.csv)\n";
  if (s.detected_frames == 0) {
    std::cout << "  warning: the " << targetNoun(s)
              << " was never detected (out of view or too small in the image): check "
                 "sim.start_offset, sim.start_yaw_deg, "
              << (s.target == "gate" ? "target.gate_size" : "target.tag_size") << "\n";
  } else if (s.servoing_frames == 0) {
    std::cout << "  warning: the " << targetNoun(s)
              << " was detected but servoing never started (no two "
                 "consecutive detections agreed, or every frame was a fault): see steps.csv\n";
  }
}

}  // namespace

void printSummary(const runner::RunSummary& s, const std::string& out, bool images) {
  std::cout << "tcmpc-ibvs simulate: controller " << s.controller << ", kf "
            << (s.kf ? "on" : "off") << ", seed " << s.seed << ", " << fmt(s.duration_s, "%.1f")
            << " s (" << s.frames << " frames, " << s.detected_frames
            << " with the " << targetNoun(s) << " detected)\n";
  if (s.convergence_time_s) {
    std::cout << "  convergence time   " << fmt(s.convergence_time_s, "%.3f") << " s (|e| < 0.1)\n";
  } else {
    std::cout << "  convergence time   never (|e| stayed >= 0.1)\n";
  }
  if (s.settling_time_s) {
    std::cout << "  settling time      " << fmt(s.settling_time_s, "%.3f")
              << " s (|e| < 0.1 from then on)\n";
  } else {
    std::cout << "  settling time      never (|e| >= 0.1 at the end of the servo phase)\n";
  }
  std::cout << "  rmse_error         " << fmt(s.rmse_error, "%.4f") << "\n"
            << "  rmse_joint         " << fmt(s.rmse_joint, "%.4f") << "\n"
            << "  final |e|          " << fmt(s.final_error_norm, "%.4f") << "\n"
            << "  max speed          " << fmt(s.max_speed, "%.3f") << " m/s\n"
            << "  input violations   " << s.input_violations << " steps\n"
            << "  speed-limited      " << s.limited_steps << " steps (the 1 m/s limiter rescaled "
            << "the controller's command)\n"
            << "  state violations   " << s.state_violations << " steps\n";
  printFilter(s);
  if (s.qp_solves > 0) {
    std::cout << "  softened QPs       " << s.softened_steps << " of " << s.qp_solves << "\n"
              << "  QP solve           median " << fmt(s.qp_solve_us_median, "%.1f") << " us, p99 "
              << fmt(s.qp_solve_us_p99, "%.1f") << " us\n";
  }
  if (s.camera_mode == "render") {
    std::cout << "  detection          " << s.roi_detections << " in the region of interest, "
              << s.full_frame_detections << " in the full frame; median "
              << fmt(s.detect_us_median / 1000.0, "%.2f") << " ms, p99 "
              << fmt(s.detect_us_p99 / 1000.0, "%.2f") << " ms\n";
  }
  if (s.servo_frames > 0) {
    std::cout << "  servo phase        " << s.servo_frames << " frames, " << targetNoun(s)
              << " detected in "
              << fmt(100.0 * s.servo_detected_frames / s.servo_frames, "%.1f") << " %\n";
  }
  printOutcome(s);
  if (s.interrupted) std::cout << "  interrupted: the last command was hover\n";
  if (!out.empty()) {
    std::cout << "  wrote " << out << "/{config.yaml,steps.csv,summary.json,run.rawlog"
              << (images ? ",run_Images/" : "") << "}\n";
  }
}

void printLink(const runner::LinkSummary& l) {
  if (!l.used) return;
  std::cout << "  link               " << (l.dry_run ? "dry run (nothing sent)" : l.url) << ", "
            << l.setpoints_sent << " setpoints, " << l.heartbeats_sent << " heartbeats";
  if (l.zero_setpoints_stale > 0) std::cout << ", " << l.zero_setpoints_stale << " zero (stale)";
  if (l.commands_sent > 0) std::cout << ", " << l.commands_sent << " mode/arm commands";
  std::cout << "; autopilot frames heard " << l.frames_heard
            << (l.offboard ? ", OFFBOARD reached" : "") << "\n";
  std::cout << "  latency            capture -> setpoint on the socket: median "
            << fmt(l.latency_ms_median, "%.2f") << " ms, p99 " << fmt(l.latency_ms_p99, "%.2f")
            << " ms, max " << fmt(l.latency_ms_max, "%.2f") << " ms";
  if (l.frames_dropped > 0) std::cout << "; " << l.frames_dropped << " camera frames dropped";
  std::cout << "\n";
  if (!l.fault.empty()) std::cout << "  link fault         " << l.fault << "\n";
}

void printReplaySummary(const runner::RunSummary& s, const std::string& input,
                        const std::string& out) {
  std::cout << "tcmpc-ibvs replay: " << input << ", controller " << s.controller << ", kf "
            << (s.kf ? "on" : "off") << "\n"
            << "  frames             " << s.frames_read << " read, " << s.frames_skipped
            << " unreadable (skipped), " << targetNoun(s) << " detected in "
            << s.detected_frames << " of "
            << s.frames << "\n"
            << "  convergence time   " << fmt(s.convergence_time_s, "%.3f")
            << " s (|e| < 0.1, measured error)\n"
            << "  rmse_error         " << fmt(s.rmse_error, "%.4f") << "\n"
            << "  per frame (median) decode " << fmt(s.decode_us_median, "%.0f")
            << " us (decoded ahead on their own threads), detect "
            << fmt(s.detect_us_median, "%.0f") << " us, features + filter + control "
            << fmt(s.pipeline_us_median, "%.0f") << " us; " << fmt(s.replay_fps, "%.0f")
            << " frames/s\n"
            << "  wrote " << out << "/{config.yaml,steps.csv,summary.json,run.rawlog}\n";
  printLink(s.link);
}

void printLiveSummary(const runner::RunSummary& s, const std::string& device,
                      const std::string& out, const std::string& files) {
  std::cout << "tcmpc-ibvs live: " << device << ", controller " << s.controller << ", kf "
            << (s.kf ? "on" : "off") << "\n"
            << "  frames             " << s.frames << " processed, " << targetNoun(s)
            << " detected in "
            << s.detected_frames << "\n"
            << "  convergence time   " << fmt(s.convergence_time_s, "%.3f")
            << " s (|e| < 0.1, measured error)\n"
            << "  final |e|          " << fmt(s.final_error_norm, "%.4f") << "\n"
            << "  rmse_error         " << fmt(s.rmse_error, "%.4f") << "\n";
  printLink(s.link);
  std::cout << "  wrote " << out << "/" << files << "\n";
}

}  // namespace tcmpc::cli
