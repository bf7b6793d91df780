// tcmpc-ibvs: the command-line front end. It parses, loads the configuration, wires the
// modules and maps failures to the documented exit codes; nothing else.
//
// Exit codes: 0 done, 2 bad usage or config (also a camera XML value that breaks a rule, or
//             a simulation the configuration made diverge),
//             3 bad input (file, camera; a camera XML file that is missing or unreadable)
//             or an output that cannot be written, 4 autopilot link, 130 interrupted
//             (SIGINT/SIGTERM, after commanding hover).
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <limits>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "tcmpc/common/enum_names.h"
#include "tcmpc/config/config.h"
#include "tcmpc/control/controller.h"
#include "tcmpc/runner/replay.h"
#include "tcmpc/runner/simulate.h"
#include "tcmpc/runner/stop.h"

namespace {

constexpr int kExitOk = 0;
constexpr int kExitUsage = 2;
constexpr int kExitInput = 3;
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
  bool no_timing{false};
  bool quiet{false};
};

int runReplayCommand(const ReplayArgs& a) {
  std::vector<std::string> sets = a.sets;
  if (!a.controller.empty()) sets.push_back("control.controller=" + a.controller);
  if (a.kf_on) sets.push_back("kf.enabled=true");
  if (a.kf_off) sets.push_back("kf.enabled=false");
  const std::string ext = std::filesystem::path(a.camera).extension().string();
  if (ext == ".xml") sets.push_back("camera.calibration_file=" + a.camera);
  tcmpc::config::AppConfig cfg = tcmpc::config::loadConfig(a.config_file, sets);
  if (!a.camera.empty() && ext != ".xml") {
    // Our YAML: the camera section of a config file (a run's config.yaml has one).
    cfg.camera = tcmpc::config::loadConfig(a.camera, {}).camera;
  }
  tcmpc::runner::ReplayOptions r;
  r.input = a.input;
  r.source.topic = a.topic;
  r.source.fps = a.fps;
  r.realtime = a.pace == "realtime";
  r.start_s = a.start;
  r.end_s = a.end;
  r.camera_given = !a.camera.empty() || !cfg.camera.calibration_file.empty();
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
  }
  return s.interrupted ? kExitInterrupted : kExitOk;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "tcmpc-ibvs: image-moment visual servoing of a quadrotor with terminal-constraint MPC "
      "and a Kalman filter for moment loss.\n"
      "Exit codes: 0 done; 2 bad usage or config (also a value in the camera XML file that "
      "breaks a rule, or a simulation the configuration made diverge); 3 bad input (file, "
      "camera: also a camera XML file that is missing or unreadable) or an output that cannot "
      "be written; 4 autopilot link; 130 interrupted (SIGINT or SIGTERM: the run ends after "
      "commanding hover, with every file flushed)."};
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
  rep->add_flag("--no-timing", ra.no_timing,
                "Write times as 0 so that repeated runs give byte-identical files");
  rep->add_flag("--quiet,-q", ra.quiet, "Print nothing on success");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? kExitOk : kExitUsage;
  }
  try {
    if (sim->parsed())
      return runSimulate(sa, sim->count("--config") > 0, sim->count("--dump-qp") > 0);
    if (rep->parsed()) return runReplayCommand(ra);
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
