// tcmpc-ibvs: the command-line front end. It parses, loads the configuration, wires the
// modules and maps failures to the documented exit codes; nothing else.
//
// Exit codes: 0 done, 2 bad usage or config (also a camera XML value that breaks a rule, or
//             a simulation the configuration made diverge),
//             3 bad input (file, camera; a camera XML file that is missing or unreadable)
//             or an output that cannot be written or a live camera lost, 4 autopilot link
//             (not heard, silent, refusing), 130 interrupted (SIGINT/SIGTERM, after
//             commanding hover; zero velocity for px4.stop_hold_s on a link).
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "tcmpc/common/enum_names.h"
#include "tcmpc/compare/compare.h"
#include "tcmpc/config/config.h"
#include "tcmpc/control/controller.h"
#include "tcmpc/mavlink/udp.h"
#include "tcmpc/replay/v4l2.h"
#include "tcmpc/runner/live.h"
#include "tcmpc/runner/replay.h"
#include "tcmpc/runner/simulate.h"
#include "tcmpc/runner/stop.h"
#include "tcmpc/sitl/sitl.h"

namespace {

constexpr int kExitOk = 0;
constexpr int kExitUsage = 2;
constexpr int kExitInput = 3;
constexpr int kExitLink = 4;
constexpr int kExitRegression = 5;
constexpr int kExitInterrupted = 130;

struct SimulateArgs {
  std::string config_file;
  std::string controller;
  bool kf_on{false};
  bool kf_off{false};
  std::optional<int> seed;
  std::optional<double> duration;
  std::string camera_mode;
  std::vector<std::string> sets;
  std::string out{"runs/simulate"};
  std::string dump_qp;
  bool no_timing{false};
  bool save_images{false};
  bool quiet{false};
};

std::string fmt(const std::optional<double>& v, const char* format) {
  if (!v) return "n/a";  // not defined for this run
  char buf[64];
  std::snprintf(buf, sizeof buf, format, *v);
  return buf;
}

void printSummary(const tcmpc::runner::RunSummary& s, const std::string& out, bool images) {
  std::cout << "tcmpc-ibvs simulate: controller " << s.controller << ", kf "
            << (s.kf ? "on" : "off") << ", seed " << s.seed << ", " << fmt(s.duration_s, "%.1f")
            << " s (" << s.frames << " frames, " << s.detected_frames
            << " with the tag detected)\n";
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
  if (s.kf) {
    std::cout << "  frames coasted     " << s.frames_coasted << " (longest "
              << fmt(s.max_coast_s, "%.2f") << " s), rejected measurements "
              << s.rejected_measurements << ", target lost " << (s.target_lost ? "yes" : "no")
              << "\n";
    if (s.nis_mean) {
      // Consistency: 4 when the noise models are right (DESIGN section 7).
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
    std::cout << "  servo phase        " << s.servo_frames << " frames, tag detected in "
              << fmt(100.0 * s.servo_detected_frames / s.servo_frames, "%.1f") << " %\n";
  }
  std::cout << "  phases (start, s)  acquire " << fmt(s.phase_acquire_s, "%.2f") << ", servo "
            << fmt(s.phase_servo_s, "%.2f") << ", traverse " << fmt(s.phase_traverse_s, "%.2f")
            << ", done " << fmt(s.phase_done_s, "%.2f") << "\n";
  if (s.gate_crossed) {
    std::cout << "  gate crossed       " << (*s.gate_crossed ? "yes" : "no");
    if (s.gate_lateral_m) {
      std::cout << " (" << fmt(s.gate_lateral_m, "%+.3f") << " m right, "
                << fmt(s.gate_vertical_m, "%+.3f") << " m low of the opening centre)";
    }
    std::cout << "\n";
  }
  if (s.faults > 0) std::cout << "  faults             " << s.faults << " frames (see steps.csv)\n";
  if (s.detected_frames == 0) {
    std::cout << "  warning: the tag was never detected (out of view or too small in the "
                 "image): check sim.start_offset, sim.start_yaw_deg, target.tag_size\n";
  } else if (s.servoing_frames == 0) {
    std::cout << "  warning: the tag was detected but servoing never started (no two "
                 "consecutive detections agreed, or every frame was a fault): see steps.csv\n";
  }
  if (s.interrupted) std::cout << "  interrupted: the last command was hover\n";
  if (!out.empty()) {
    std::cout << "  wrote " << out << "/{config.yaml,steps.csv,summary.json,run.rawlog"
              << (images ? ",run_Images/" : "") << "}\n";
  }
}

std::string exact(double v) {
  // YAML's spellings, so that the validator names the rule rather than "must be a number".
  if (std::isnan(v)) return ".nan";
  if (std::isinf(v)) return v > 0 ? ".inf" : "-.inf";
  std::ostringstream os;
  os.precision(17);
  os << v;
  return os.str();
}

int runSimulate(const SimulateArgs& a, bool config_given, bool dump_given) {
  if (a.out.empty()) {
    std::cerr << "error: --out: must name a folder\n";
    return kExitUsage;
  }
  // An empty --config "$F" (unset variable) would otherwise silently run the defaults.
  if (config_given && a.config_file.empty()) {
    std::cerr << "error: --config: must name a file\n";
    return kExitUsage;
  }
  if (dump_given && a.dump_qp.empty()) {
    std::cerr << "error: --dump-qp: must name a file\n";
    return kExitUsage;
  }
  std::vector<std::string> sets = a.sets;
  // Flags are shorthands for config keys; they win over the file and over --set.
  if (!a.controller.empty()) sets.push_back("control.controller=" + a.controller);
  if (a.seed) sets.push_back("sim.seed=" + std::to_string(*a.seed));
  if (a.duration) sets.push_back("sim.duration=" + exact(*a.duration));
  if (!a.camera_mode.empty()) sets.push_back("sim.camera_mode=" + a.camera_mode);
  if (a.kf_on) sets.push_back("kf.enabled=true");
  if (a.kf_off) sets.push_back("kf.enabled=false");
  tcmpc::config::AppConfig cfg = tcmpc::config::loadConfig(a.config_file, sets);
  if (a.save_images && cfg.sim.camera_mode != tcmpc::sim::CameraMode::kRender) {
    std::cerr << "error: --save-images: the geometric camera makes no images (it projects "
                 "the corners); use --camera-mode render\n";
    return kExitUsage;
  }
  tcmpc::runner::RunOptions opt;
  opt.out_dir = a.out;
  opt.record_timing = !a.no_timing;
  opt.dump_qp = a.dump_qp;
  opt.save_images = a.save_images;
  opt.stop = &tcmpc::runner::installStopHandlers();
  // Progress on a terminal only (scripts and tests read a clean stderr), for runs that
  // take more than a moment: long ones, or rendered ones (a few ms per frame).
  const bool slow =
      cfg.sim.duration >= 30.0 || cfg.sim.camera_mode == tcmpc::sim::CameraMode::kRender;
  if (!a.quiet && slow && isatty(fileno(stderr))) {
    opt.progress = [](double t, double total) {
      std::fprintf(stderr,
                   "\r  simulated %.0f / %.0f s (at most; the mission may end it "
                   "sooner)",
                   t, total);
    };
  }
  const tcmpc::runner::RunSummary summary = tcmpc::runner::runSimulation(cfg, opt);
  if (opt.progress) std::fprintf(stderr, "\r\033[K");  // clear the progress line
  if (!a.quiet) printSummary(summary, a.out, a.save_images);
  if (summary.interrupted) {
    std::cerr << "interrupted: commanded hover, flushed " << a.out << " (summary.json marked "
              << "interrupted)\n";
    return kExitInterrupted;
  }
  if (!summary.abort_reason.empty()) {
    std::cerr << "error: " << summary.abort_reason << " (run stopped; " << a.out
              << "/summary.json has abort_reason)\n";
    return kExitUsage;
  }
  return kExitOk;
}

struct ReplayArgs {
  std::string input;
  std::string camera;
  std::string topic;
  std::string sensor_label;
  std::string stereo{"left"};
  double fps{0.0};
  std::string pace{"fast"};
  double start{0.0};
  double end{std::numeric_limits<double>::infinity()};
  std::string config_file;
  std::string controller;
  bool kf_on{false};
  bool kf_off{false};
  std::vector<std::string> sets;
  std::string out{"runs/replay"};
  std::string px4;
  bool no_timing{false};
  bool quiet{false};
};

/// The link lines of a run that talked to an autopilot (live, replay --px4).
void printLink(const tcmpc::runner::LinkSummary& l) {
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

struct LiveArgs {
  std::string device;
  bool list_devices{false};
  std::string camera;
  std::string px4;
  bool dry_run{false};
  bool arm{false};
  std::string pixel_format;
  std::string size;
  double fps{0.0};
  double duration{std::numeric_limits<double>::infinity()};
  std::string config_file;
  std::string controller;
  bool kf_on{false};
  bool kf_off{false};
  std::vector<std::string> sets;
  std::string out{"runs/live"};
  bool save_images{false};
  bool no_timing{false};
  bool quiet{false};
};

/// --camera: a ViSP XML (through camera.calibration_file) or the camera section of a YAML.
tcmpc::config::AppConfig loadWithCamera(const std::string& config_file,
                                        std::vector<std::string> sets, const std::string& camera) {
  const std::string ext = std::filesystem::path(camera).extension().string();
  if (ext == ".xml") sets.push_back("camera.calibration_file=" + camera);
  tcmpc::config::AppConfig cfg = tcmpc::config::loadConfig(config_file, sets);
  if (!camera.empty() && ext != ".xml") cfg.camera = tcmpc::config::loadConfig(camera, {}).camera;
  return cfg;
}

int runLiveCommand(const LiveArgs& a) {
  using tcmpc::runner::LiveEnd;
  if (a.list_devices) {
    std::cout << tcmpc::replay::describeDevices(tcmpc::replay::listV4l2Devices());
    return kExitOk;
  }
  if (a.device.empty()) {
    std::cerr << "error: live: --device is required (/dev/videoN, or sim:// for the simulated "
                 "vehicle); --list-devices shows the cameras\n";
    return kExitUsage;
  }
  if (a.px4.empty() == !a.dry_run) {
    std::cerr << (a.dry_run ? "error: live: --px4 and --dry-run exclude each other (a dry run "
                              "sends nothing)\n"
                            : "error: live: give --px4 udp://HOST:PORT to fly (e.g. "
                              "udp://127.0.0.1:14540 for PX4 SITL), or --dry-run to run "
                              "everything without sending\n");
    return kExitUsage;
  }
  if (a.arm && a.dry_run) {
    std::cerr << "error: live: --arm needs --px4 (a dry run has no autopilot to arm)\n";
    return kExitUsage;
  }
  const bool simulated = tcmpc::sitl::isSimDevice(a.device);
  std::vector<std::string> sets = a.sets;
  if (!a.controller.empty()) sets.push_back("control.controller=" + a.controller);
  if (a.kf_on) sets.push_back("kf.enabled=true");
  if (a.kf_off) sets.push_back("kf.enabled=false");
  // The controller's model step is the camera's frame period.
  if (a.fps > 0.0) sets.push_back("control.ts=" + exact(1.0 / a.fps));
  tcmpc::runner::LiveOptions live;
  live.device = a.device;
  live.px4_url = a.px4;
  live.dry_run = a.dry_run;
  live.arm = a.arm;
  live.duration_s = a.duration;
  live.quiet = a.quiet;
  if (!a.size.empty()) {
    int w = 0, h = 0;
    char x = 0;
    std::istringstream is(a.size);
    if (!(is >> w >> x >> h) || x != 'x' || w <= 0 || h <= 0 || !is.eof()) {
      std::cerr << "error: --size " << a.size << ": expected WIDTHxHEIGHT, e.g. 640x480\n";
      return kExitUsage;
    }
    live.v4l2.width = w;
    live.v4l2.height = h;
  }
  live.v4l2.pixel_format = a.pixel_format;
  tcmpc::config::AppConfig cfg = loadWithCamera(a.config_file, sets, a.camera);
  if (!simulated && a.camera.empty() && cfg.camera.calibration_file.empty()) {
    std::cerr << "error: live: --camera F is required for " << a.device
              << " (a ViSP camera XML, e.g. from visp-calibrate-camera, or a YAML with a "
                 "camera: section); the default intrinsics are the simulator's\n";
    return kExitUsage;
  }
  live.v4l2.fps = 1.0 / cfg.control.ts;
  if (a.size.empty()) {
    live.v4l2.width = cfg.camera.intrinsics.width;
    live.v4l2.height = cfg.camera.intrinsics.height;
  }
  tcmpc::runner::RunOptions opt;
  opt.out_dir = a.out;
  opt.record_timing = !a.no_timing;
  opt.save_images = a.save_images;
  opt.stop = &tcmpc::runner::installStopHandlers();
  if (!a.quiet && isatty(fileno(stderr))) {
    opt.progress = [](double t, double) { std::fprintf(stderr, "\r  live %.0f s", t); };
  }
  const tcmpc::runner::LiveResult res = tcmpc::runner::runLive(cfg, live, opt);
  if (opt.progress) std::fprintf(stderr, "\r\033[K");
  const tcmpc::runner::RunSummary& s = res.summary;
  if (!a.quiet) {
    std::cout << "tcmpc-ibvs live: " << a.device << ", controller " << s.controller << ", kf "
              << (s.kf ? "on" : "off") << "\n"
              << "  frames             " << s.frames << " processed, tag detected in "
              << s.detected_frames << "\n"
              << "  convergence time   " << fmt(s.convergence_time_s, "%.3f")
              << " s (|e| < 0.1, measured error)\n"
              << "  final |e|          " << fmt(s.final_error_norm, "%.4f") << "\n"
              << "  rmse_error         " << fmt(s.rmse_error, "%.4f") << "\n";
    printLink(s.link);
    std::cout << "  wrote " << a.out << "/{config.yaml,steps.csv,summary.json,run.rawlog"
              << (a.save_images ? ",run_Images/" : "")
              << (simulated && !a.dry_run ? ",autopilot.csv" : "") << "}\n";
  }
  switch (res.end) {
    case LiveEnd::kDone:
      return kExitOk;
    case LiveEnd::kInterrupted:
      std::cerr << "interrupted: commanded zero velocity for " << cfg.px4.stop_hold_s
                << " s, flushed " << a.out << "\n";
      return kExitInterrupted;
    case LiveEnd::kLinkLost:
      std::cerr << "error: autopilot link: " << res.why << "\n";
      return kExitLink;
    case LiveEnd::kCameraLost:
      std::cerr << "error: " << res.why << " (commanded zero velocity)\n";
      return kExitInput;
  }
  return kExitOk;
}

int runReplayCommand(const ReplayArgs& a) {
  std::vector<std::string> sets = a.sets;
  if (!a.controller.empty()) sets.push_back("control.controller=" + a.controller);
  if (a.kf_on) sets.push_back("kf.enabled=true");
  if (a.kf_off) sets.push_back("kf.enabled=false");
  const tcmpc::config::AppConfig cfg = loadWithCamera(a.config_file, sets, a.camera);
  tcmpc::runner::ReplayOptions r;
  r.input = a.input;
  r.source.topic = a.topic;
  r.source.sensor_label = a.sensor_label;
  r.source.stereo_right = a.stereo == "right";
  r.source.fps = a.fps;
  r.realtime = a.pace == "realtime";
  r.start_s = a.start;
  r.end_s = a.end;
  r.camera_given = !a.camera.empty() || !cfg.camera.calibration_file.empty();
  r.px4_url = a.px4;
  r.quiet = a.quiet;
  tcmpc::runner::RunOptions opt;
  opt.out_dir = a.out;
  opt.record_timing = !a.no_timing;
  opt.stop = &tcmpc::runner::installStopHandlers();
  // Progress on a terminal only (scripts and tests read a clean stderr).
  if (!a.quiet && isatty(fileno(stderr))) {
    opt.progress = [](double t, double) {
      std::fprintf(stderr, "\r  replayed %.0f s of the sequence", t);
    };
  }
  const tcmpc::runner::RunSummary s = tcmpc::runner::runReplay(cfg, r, opt);
  if (opt.progress) std::fprintf(stderr, "\r\033[K");  // clear the progress line
  if (!a.quiet) {
    std::cout << "tcmpc-ibvs replay: " << a.input << ", controller " << s.controller << ", kf "
              << (s.kf ? "on" : "off") << "\n"
              << "  frames             " << s.frames_read << " read, " << s.frames_skipped
              << " unreadable (skipped), tag detected in " << s.detected_frames << " of "
              << s.frames << "\n"
              << "  convergence time   " << fmt(s.convergence_time_s, "%.3f")
              << " s (|e| < 0.1, measured error)\n"
              << "  rmse_error         " << fmt(s.rmse_error, "%.4f") << "\n"
              << "  per frame (median) decode " << fmt(s.decode_us_median, "%.0f")
              << " us (decoded ahead on their own threads), detect "
              << fmt(s.detect_us_median, "%.0f") << " us, features + filter + control "
              << fmt(s.pipeline_us_median, "%.0f") << " us; " << fmt(s.replay_fps, "%.0f")
              << " frames/s\n"
              << "  wrote " << a.out << "/{config.yaml,steps.csv,summary.json,run.rawlog}\n";
    printLink(s.link);
  }
  if (s.interrupted) {
    std::cerr << "interrupted: commanded hover" << (s.link.used ? " (zero velocity streamed)" : "")
              << ", flushed " << a.out << " (summary.json marked interrupted)\n";
    return kExitInterrupted;
  }
  if (!s.link.fault.empty()) {
    std::cerr << "error: autopilot link: " << s.link.fault << " (replay stopped)\n";
    return kExitLink;
  }
  return kExitOk;
}

struct CompareArgs {
  std::string config_file;
  int repeats{0};
  int jobs{0};
  std::string shard;
  std::string baseline;
  std::string tolerance;
  std::string out{"runs/compare"};
  bool timing{false};
  bool no_plots{false};
  bool quiet{false};
  std::vector<std::string> merge_dirs;
  std::vector<std::string> scenarios;
};

std::string selfPath(const char* argv0) {
  std::error_code ec;
  const auto p = std::filesystem::read_symlink("/proc/self/exe", ec);
  return ec ? std::string(argv0) : p.string();
}

/// Plots with scripts/plot.py (python3-matplotlib); a missing plotter is a warning.
void plotCompare(const std::string& out, bool quiet) {
  const std::string script = std::string(TCMPC_SCRIPTS_DIR) + "/plot.py";
  if (!std::filesystem::exists(script)) {
    std::cerr << "warning: no plots: " << script << " not found\n";
    return;
  }
  // Run directly: its #! is Debian's /usr/bin/python3, which has python3-matplotlib (a
  // python3 earlier on PATH may not).
  const std::string cmd = "'" + script + "' compare '" + out + "' >'" + out + "/plot_log.txt' 2>&1";
  if (std::system(cmd.c_str()) != 0)
    std::cerr << "warning: plotting failed (" << out << "/plot_log.txt)\n";
  else if (!quiet)
    std::cout << "  plots in " << out << "/plots/\n";
}

/// The regression gate's inputs, read before any run so that a bad file fails at once.
struct Gate {
  std::optional<tcmpc::compare::Baseline> baseline;
  std::map<std::string, tcmpc::compare::Tolerance> tolerances;
};
Gate loadGate(const CompareArgs& a) {
  Gate g;
  if (a.baseline.empty()) return g;
  g.baseline = tcmpc::compare::loadBaseline(a.baseline);
  g.tolerances = tcmpc::compare::loadTolerances(a.tolerance);
  return g;
}

/// The regression gate over a finished table. @return the exit code.
int gate(const std::vector<tcmpc::compare::Row>& rows, const CompareArgs& a, const Gate& g) {
  if (!g.baseline) return kExitOk;
  const auto problems = tcmpc::compare::regressions(rows, *g.baseline, g.tolerances);
  for (const auto& p : problems) std::cerr << "regression: " << p << "\n";
  if (!problems.empty()) return kExitRegression;
  if (!a.quiet) std::cout << "  no regression against " << a.baseline << "\n";
  return kExitOk;
}

int runCompareCommand(const CompareArgs& a, const char* argv0) {
  namespace cmp = tcmpc::compare;
  cmp::CompareConfig cfg = cmp::loadCompareConfig(a.config_file, a.repeats);
  const Gate g = loadGate(a);
  if (!a.scenarios.empty()) {  // --scenario: only these, in the config's order
    std::vector<cmp::Scenario> keep;
    for (const auto& name : a.scenarios) {
      const auto it = std::find_if(cfg.scenarios.begin(), cfg.scenarios.end(),
                                   [&](const cmp::Scenario& s) { return s.name == name; });
      if (it == cfg.scenarios.end()) {
        std::cerr << "error: --scenario " << name << ": not in " << a.config_file << "\n";
        return kExitUsage;
      }
    }
    for (const auto& s : cfg.scenarios)
      if (std::find(a.scenarios.begin(), a.scenarios.end(), s.name) != a.scenarios.end())
        keep.push_back(s);
    cfg.scenarios = keep;
  }
  // Every (scenario, variant) must make a valid configuration before anything runs.
  for (const auto& s : cfg.scenarios)
    for (const auto& v : cfg.variants) {
      std::vector<std::string> sets = s.sets;
      sets.insert(sets.end(), v.sets.begin(), v.sets.end());
      sets.push_back("control.controller=" + v.controller);
      try {
        (void)tcmpc::config::loadConfig(s.config, sets);
      } catch (const tcmpc::config::ConfigError& e) {
        for (const auto& m : e.messages())
          std::cerr << "config error: variant " << v.name << " on " << s.name << ": " << m << "\n";
        return kExitUsage;
      }
    }
  const std::vector<cmp::Job> all = cmp::expand(cfg, a.timing);
  std::vector<cmp::Job> mine = all;
  if (!a.shard.empty()) {
    const auto [i, n] = cmp::parseShard(a.shard);
    mine = cmp::shard(all, i, n);
  }
  std::filesystem::create_directories(a.out);
  {
    std::ofstream f(std::filesystem::path(a.out) / "compare.yaml", std::ios::binary);
    f << cfg.text;
  }
  cmp::writeJobs((std::filesystem::path(a.out) / "jobs.csv").string(), all);
  cmp::SweepOptions o;
  o.program = selfPath(argv0);
  o.out = a.out;
  o.jobs =
      a.jobs > 0 ? a.jobs : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  o.stop = &tcmpc::runner::installStopHandlers();
  const auto t0 = std::chrono::steady_clock::now();
  if (!a.quiet && isatty(fileno(stderr))) {
    o.progress = [t0](int done, int total, int failed) {
      const double el =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      const double eta = done > 0 ? el / done * (total - done) : 0.0;
      std::fprintf(stderr, "\r\033[K  compare: %d/%d runs (%d failed), %.0f s elapsed, ETA %.0f s",
                   done, total, failed, el, eta);
    };
  }
  const std::map<int, int> codes = cmp::runSweep(mine, o);
  if (o.progress) std::fprintf(stderr, "\r\033[K");
  const auto rows = cmp::writeResults(a.out, all, codes);
  int failed = 0;
  for (const auto& [i, c] : codes) failed += c != 0;
  const double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (!a.quiet) {
    std::cout << "tcmpc-ibvs compare: " << codes.size() << " runs";
    if (!a.shard.empty()) std::cout << " (shard " << a.shard << " of " << all.size() << ")";
    std::cout << " in " << fmt(el, "%.1f") << " s with " << o.jobs << " jobs, " << failed
              << " failed\n  wrote " << a.out
              << "/{table.md,table.csv,runs.csv,jobs.csv,compare.yaml,runs/}\n";
    std::ifstream md(std::filesystem::path(a.out) / "table.md");
    std::cout << md.rdbuf();
  }
  for (const auto& j : mine)
    if (codes.at(j.index) != 0 && codes.at(j.index) != -1)
      std::cerr << "failed: " << j.dir << " (exit " << codes.at(j.index) << "; see " << a.out << "/"
                << j.dir << "/log.txt)\n";
  if (o.stop->load()) {
    std::cerr << "interrupted: wrote the table of the runs that finished\n";
    return kExitInterrupted;
  }
  if (!a.no_plots && a.shard.empty()) plotCompare(a.out, a.quiet);
  return gate(rows, a, g);
}

int runMergeCommand(const CompareArgs& a) {
  const Gate g = loadGate(a);
  const auto rows = tcmpc::compare::merge(a.merge_dirs, a.out);
  if (!a.quiet) {
    std::cout << "tcmpc-ibvs compare-merge: " << a.merge_dirs.size() << " folders into " << a.out
              << "\n";
    std::ifstream md(std::filesystem::path(a.out) / "table.md");
    std::cout << md.rdbuf();
  }
  if (!a.no_plots) plotCompare(a.out, a.quiet);
  return gate(rows, a, g);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "tcmpc-ibvs: image-moment visual servoing of a quadrotor with terminal-constraint MPC "
      "and a Kalman filter for moment loss.\n"
      "Exit codes: 0 done; 2 bad usage or config (also a value in the camera XML file that "
      "breaks a rule, or a simulation the configuration made diverge); 3 bad input (file, "
      "camera: also a camera XML file that is missing or unreadable) or an output that cannot "
      "be written, or a live camera lost (no frame for 3 s); 4 autopilot link (not heard, "
      "silent, refusing OFFBOARD or arming); 130 interrupted (SIGINT or SIGTERM: the run ends "
      "after commanding hover, zero velocity for 0.5 s on a link, with every file flushed); "
      "5 compare --baseline found a regression."};
  app.require_subcommand(1);
  app.set_version_flag("--version", "tcmpc-ibvs 0.1.0");
  app.set_help_all_flag("--help-all", "Show help for every subcommand");

  SimulateArgs sa;
  CLI::App* sim = app.add_subcommand(
      "simulate",
      "Fly the simulated quadrotor to the AprilTag and write config.yaml, steps.csv and "
      "summary.json to --out.");
  sim->add_option("--config", sa.config_file,
                  "YAML config file layered over the built-in defaults (see config/)");
  sim->add_option("--controller", sa.controller,
                  "Control law: ibvs | mpc (no constraints) | mpc1 (input bounds) | mpc2 (input "
                  "and state bounds) | tcmpc (mpc2 + terminal constraint and cost). "
                  "Default: control.controller")
      ->check(CLI::IsMember(tcmpc::common::enumNames<tcmpc::control::ControllerKind>()));
  CLI::Option* kf_on =
      sim->add_flag("--kf", sa.kf_on,
                    "Run the Kalman filter on the features: coast through lost frames (default)");
  CLI::Option* kf_off = sim->add_flag(
      "--no-kf", sa.kf_off, "No filter (paper baselines): raw features, hover on a lost frame");
  kf_on->excludes(kf_off);
  sim->add_option("--seed", sa.seed, "Seed of the simulator's random generator (integer >= 0)");
  sim->add_option("--duration", sa.duration, "Simulated time, s (default sim.duration = 20)");
  sim->add_option(
         "--camera-mode", sa.camera_mode,
         "render (default): draw each camera image (MRPT, offscreen through EGL: no display "
         "needed) and find the tag with ViSP's AprilTag detector; geometric: project the tag "
         "corners directly (about 10x faster, for Monte Carlo sweeps; no image effects)")
      ->check(CLI::IsMember(tcmpc::common::enumNames<tcmpc::sim::CameraMode>()));
  sim->add_option("--set", sa.sets,
                  "Override one config key, e.g. --set control.mpc.horizon=20 or "
                  "--set control.mpc.q=[10,10,10,10] (repeatable)");
  sim->add_option("--out", sa.out, "Output folder, created if missing")->capture_default_str();
  sim->add_option("--dump-qp", sa.dump_qp,
                  "Write every QP solved as one JSON object per line to this file");
  sim->add_flag("--no-timing", sa.no_timing,
                "Write solve times as 0 so that repeated runs give byte-identical files");
  sim->add_flag("--save-images", sa.save_images,
                "Store every camera image (render mode) as a PNG in DIR/run_Images, referenced "
                "from DIR/run.rawlog (MRPT CObservationImage with the intrinsics), for replay");
  sim->add_flag("--quiet,-q", sa.quiet, "Print nothing on success");

  ReplayArgs ra;
  CLI::App* rep = app.add_subcommand(
      "replay",
      "Run a recorded image sequence through the pipeline (open loop: detection, features, "
      "filter, controller, limiter on every frame) and write the run folder to --out.");
  rep->add_option("--input", ra.input,
                  "A folder of images (png, jpg, pgm, ppm; natural order), a pattern "
                  "(img-%04d.png), a video, an MRPT .rawlog (e.g. from simulate --save-images) "
                  "or a ROS 1 .bag")
      ->required();
  rep->add_option("--camera", ra.camera,
                  "Calibration: a ViSP camera XML (camera.calibration_name picks the camera) "
                  "or a YAML with a camera: section (a run's config.yaml). Default: the "
                  "container's (rawlog camera parameters, bag CameraInfo)");
  rep->add_option("--topic", ra.topic, "ROS bag: the image topic (default: the only one)");
  rep->add_option("--sensor-label", ra.sensor_label,
                  "MRPT rawlog: the image sensor's label (default: the only one)");
  rep->add_option("--stereo", ra.stereo, "Stereo pairs: the left (default) or right image")
      ->check(CLI::IsMember({"left", "right"}));
  rep->add_option("--fps", ra.fps,
                  "Frame rate for images without timestamps (no timestamps.txt beside them), "
                  "frames/s")
      ->check(CLI::PositiveNumber);
  rep->add_option("--pace", ra.pace,
                  "fast (default): as fast as the machine goes; realtime: follow the timestamps")
      ->check(CLI::IsMember({"fast", "realtime"}));
  rep->add_option("--start", ra.start, "Skip the frames before this time, s from the first");
  rep->add_option("--end", ra.end, "Stop after this time, s from the first");
  rep->add_option("--config", ra.config_file, "YAML config file layered over the defaults");
  rep->add_option("--controller", ra.controller, "Control law (see simulate --help)")
      ->check(CLI::IsMember(tcmpc::common::enumNames<tcmpc::control::ControllerKind>()));
  CLI::Option* rkf_on = rep->add_flag("--kf", ra.kf_on, "Run the Kalman filter (default)");
  CLI::Option* rkf_off = rep->add_flag("--no-kf", ra.kf_off, "No filter: raw features");
  rkf_on->excludes(rkf_off);
  rep->add_option("--set", ra.sets, "Override one config key (repeatable)");
  rep->add_option("--out", ra.out, "Output folder, created if missing")->capture_default_str();
  rep->add_option("--px4", ra.px4,
                  "Stream each frame's command to a PX4 at udp://HOST:PORT (SITL, or a bench "
                  "autopilot with the propellers off) to check the link: HEARTBEAT 1 Hz, "
                  "SET_POSITION_TARGET_LOCAL_NED (BODY_NED, velocity + yaw rate); implies "
                  "--pace realtime; never requests OFFBOARD or arms");
  rep->add_flag("--no-timing", ra.no_timing,
                "Write times as 0 so that repeated runs give byte-identical files");
  rep->add_flag("--quiet,-q", ra.quiet, "Print nothing on success");

  LiveArgs la;
  CLI::App* liv = app.add_subcommand(
      "live",
      "Fly: a live camera (V4L2, e.g. a RealSense D435i's colour stream, YUYV 640x480@30, "
      "without its SDK; or sim:// for the simulated vehicle) through the pipeline, every "
      "frame's body-velocity command to PX4 over MAVLink/UDP. Zero velocity on a camera "
      "stall (0.5 s), a lost target, a fault and Ctrl-C. Exit 4 when the autopilot goes "
      "silent (1 s) or refuses OFFBOARD, 3 when the camera is lost (3 s).");
  liv->add_option("--device", la.device,
                  "/dev/videoN, or sim:// (a simulated PX4 listens on the --px4 address and a "
                  "rendered camera follows its vehicle; sim://?silent_after=S&reject_offboard=1"
                  "&garbage=1&pilot_offboard=S&camera_stall=A,B inject faults)");
  liv->add_flag("--list-devices", la.list_devices,
                "Print the V4L2 devices with their pixel formats, sizes and rates, and exit");
  liv->add_option("--camera", la.camera,
                  "Calibration (required for /dev/video*): a ViSP camera XML or a YAML with a "
                  "camera: section");
  liv->add_option("--px4", la.px4,
                  "The autopilot, udp://HOST:PORT: PX4 SITL's offboard link listens on "
                  "udp://127.0.0.1:14580 and answers the sender (--set px4.local_port=14540 "
                  "sends from the port it talks to by default); on a companion computer, the "
                  "port mavlink-router or PX4's onboard MAVLink instance listens on");
  liv->add_flag("--dry-run", la.dry_run,
                "Run everything (camera, detection, control, the session) but send nothing");
  liv->add_flag("--arm", la.arm,
                "After 1 s of setpoints, request OFFBOARD (DO_SET_MODE) and arm (400); without "
                "it the pilot switches to OFFBOARD from the radio");
  liv->add_option("--pixel-format", la.pixel_format,
                  "V4L2 fourcc: YUYV, MJPG, GREY, UYVY, NV12, ... (default: the first the "
                  "device offers that we convert, preferring GREY, YUYV, MJPG)");
  liv->add_option("--size", la.size, "Frame size WIDTHxHEIGHT (default: the calibration's)");
  liv->add_option("--fps", la.fps,
                  "Frame rate to request, frames/s; also sets control.ts = 1/fps (default: "
                  "1/control.ts = 30)")
      ->check(CLI::Range(1.0, 500.0));
  liv->add_option("--duration", la.duration, "End after this long, s (default: until Ctrl-C)")
      ->check(CLI::PositiveNumber);
  liv->add_option("--config", la.config_file, "YAML config file layered over the defaults");
  liv->add_option("--controller", la.controller, "Control law (see simulate --help)")
      ->check(CLI::IsMember(tcmpc::common::enumNames<tcmpc::control::ControllerKind>()));
  CLI::Option* lkf_on = liv->add_flag("--kf", la.kf_on, "Run the Kalman filter (default)");
  CLI::Option* lkf_off = liv->add_flag("--no-kf", la.kf_off, "No filter: raw features");
  lkf_on->excludes(lkf_off);
  liv->add_option("--set", la.sets,
                  "Override one config key (repeatable), e.g. "
                  "--set px4.setpoint_rate_hz=50");
  liv->add_option("--out", la.out, "Output folder, created if missing")->capture_default_str();
  liv->add_flag("--save-images", la.save_images,
                "Record every camera image to DIR/run_Images with DIR/run.rawlog (timestamps, "
                "calibration, ATTITUDE roll and pitch): a dataset `replay` reads");
  liv->add_flag("--no-timing", la.no_timing, "Write latencies and solve times as 0");
  liv->add_flag("--quiet,-q", la.quiet, "Print nothing on success (and no px4: news)");

  CompareArgs ca;
  CLI::App* cmpc = app.add_subcommand(
      "compare",
      "Compare controller variants over scenarios and seeds (the paper's Table 1 and more): "
      "each run a simulate (or replay) child process in DIR/runs/, then DIR/table.md, "
      "table.csv (mean and standard deviation per variant and scenario), runs.csv and "
      "plots. Exit 5 when --baseline finds a regression.");
  cmpc->add_option("--config", ca.config_file,
                   "Compare config: variants (name, controller, kf, set), scenarios (name, "
                   "config, set; replay: DATASET; type: envelope with starts and ranges), "
                   "seeds or repeats, camera_mode (see config/compare_paper.yaml)")
      ->required();
  cmpc->add_option("--repeats", ca.repeats, "Seeds 1..N instead of the config's")
      ->check(CLI::Range(1, 100000));
  cmpc->add_option("--scenario", ca.scenarios, "Run only this scenario of the config (repeatable)");
  cmpc->add_option("--jobs", ca.jobs, "Runs at a time (default: the number of cores)")
      ->check(CLI::Range(1, 1024));
  cmpc->add_option("--shard", ca.shard,
                   "Run only the i-th of n deterministic slices (i/n); merge the folders with "
                   "compare-merge");
  CLI::Option* baseline =
      cmpc->add_option("--baseline", ca.baseline,
                       "A table.csv to compare with; exit 5 naming the variant and metric that "
                       "got worse beyond --tolerance");
  CLI::Option* tolerance =
      cmpc->add_option("--tolerance", ca.tolerance,
                       "YAML: metric: {abs: A, rel: R} for each table.csv column to check");
  baseline->needs(tolerance);
  tolerance->needs(baseline);
  cmpc->add_option("--out", ca.out, "Output folder")->capture_default_str();
  cmpc->add_flag("--timing", ca.timing,
                 "Record QP solve times (then tables of two sweeps differ in those columns)");
  cmpc->add_flag("--no-plots", ca.no_plots, "Skip scripts/plot.py");
  cmpc->add_flag("--quiet,-q", ca.quiet, "Print nothing on success");
  CLI::App* mrg =
      app.add_subcommand("compare-merge",
                         "Merge the folders of compare --shard runs into one table (the same "
                         "bytes as one unsharded run)");
  mrg->add_option("dirs", ca.merge_dirs, "Shard output folders")->required();
  mrg->add_option("--out", ca.out, "Output folder")->required();
  CLI::Option* mbaseline = mrg->add_option("--baseline", ca.baseline, "As for compare");
  CLI::Option* mtolerance = mrg->add_option("--tolerance", ca.tolerance, "As for compare");
  mbaseline->needs(mtolerance);
  mtolerance->needs(mbaseline);
  mrg->add_flag("--no-plots", ca.no_plots, "Skip scripts/plot.py");
  mrg->add_flag("--quiet,-q", ca.quiet, "Print nothing on success");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? kExitOk : kExitUsage;
  }
  try {
    if (sim->parsed())
      return runSimulate(sa, sim->count("--config") > 0, sim->count("--dump-qp") > 0);
    if (rep->parsed()) return runReplayCommand(ra);
    if (liv->parsed()) return runLiveCommand(la);
    if (cmpc->parsed()) return runCompareCommand(ca, argv[0]);
    if (mrg->parsed()) return runMergeCommand(ca);
  } catch (const tcmpc::compare::CompareConfigError& e) {
    std::cerr << "error: " << e.what() << "\n";
    return kExitUsage;
  } catch (const tcmpc::mavlink::LinkError& e) {
    std::cerr << "error: autopilot link: " << e.what() << "\n";
    return kExitLink;
  } catch (const tcmpc::replay::InputError& e) {
    std::cerr << "error: " << e.what() << "\n";
    return kExitInput;
  } catch (const tcmpc::config::ConfigError& e) {
    for (const auto& m : e.messages()) std::cerr << "config error: " << m << "\n";
    return kExitUsage;
  } catch (const tcmpc::config::InputFileError& e) {
    std::cerr << "error: " << e.what() << "\n";
    return kExitInput;
  } catch (const std::invalid_argument& e) {
    std::cerr << "error: " << e.what() << "\n";
    return kExitUsage;
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << "\n";
    return kExitInput;
  }
  return kExitUsage;
}
