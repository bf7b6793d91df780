// tcmpc-ibvs replay: a recorded image sequence through the pipeline, open loop.
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <iostream>
#include <limits>
#include <memory>

#include "../commands.h"
#include "../engine.h"
#include "../printers.h"
#include "../run_flags.h"
#include "tcmpc/common/error.h"
#include "tcmpc/common/params.h"
#include "tcmpc/runner/replay.h"

namespace tcmpc::cli {

namespace {

using common::Exit;

struct ReplayArgs {
  RunFlags run;
  std::string input;
  std::string camera;
  std::string topic;
  std::string sensor_label;
  std::string stereo{"left"};
  double fps{0.0};
  std::string pace{"fast"};
  double start{0.0};
  double end{std::numeric_limits<double>::infinity()};
  bool fps_given{false};  // set after parsing, from the options' counts
  bool end_given{false};
  std::string px4;
};

// The frame rate a sequence without timestamps may claim: above 10 kHz is no camera,
// and the frame times i / fps would be too close to tell apart.
constexpr double kMaxReplayFps = 10000.0;

std::string usage(const std::string& flag, double v, const std::string& rule) {
  return flag + " " + common::formatValue(v) + ": " + rule;
}

/// The numeric flags' rules (CLI11 reads nan and inf as numbers and its range checks print
/// the limits of a double). @throws common::Error (usage) naming the flag and the rule.
void checkReplayFlags(const ReplayArgs& a) {
  using common::ErrorKind;
  if (a.fps_given && !(a.fps > 0.0 && a.fps <= kMaxReplayFps))
    throw common::Error(ErrorKind::kUsage,
                        usage("--fps", a.fps, "must be finite and positive, at most 10000 frames/s"));
  if (!(a.start >= 0.0 && std::isfinite(a.start)))
    throw common::Error(ErrorKind::kUsage,
                        usage("--start", a.start, "must be finite and >= 0 s"));
  if (a.end_given && !(std::isfinite(a.end) && a.end > a.start))
    throw common::Error(ErrorKind::kUsage,
                        usage("--end", a.end, "must be finite and > --start (" +
                                                  common::formatValue(a.start) + " s)"));
}

int runReplayCommand(const ReplayArgs& a) {
  checkReplayFlags(a);
  a.run.check();
  const config::AppConfig cfg = loadWithCamera(a.run.config_file, a.run.overrides(), a.camera);
  runner::ReplayOptions r;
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
  r.quiet = a.run.quiet;
  runner::RunOptions opt = a.run.runOptions();
  // Inputs are never outputs, also for the summary of a run that fails early.
  opt.inputs.insert(opt.inputs.end(), {a.camera, a.input, cfg.camera.calibration_file});
  // Progress on a terminal only (scripts and tests read a clean stderr).
  if (!a.run.quiet && isatty(fileno(stderr))) {
    opt.progress = [](double t, double) {
      std::fprintf(stderr, "\r  replayed %.0f s of the sequence", t);
    };
  }
  const runner::RunSummary s = recordingFailure(opt, engine().replay_identity(cfg),
                                                [&] { return engine().run_replay(cfg, r, opt); });
  if (opt.progress) std::fprintf(stderr, "\r\033[K");  // clear the progress line
  if (!a.run.quiet) printReplaySummary(s, a.input, a.run.out);
  if (s.interrupted) {
    std::cerr << "interrupted: commanded hover" << (s.link.used ? " (zero velocity streamed)" : "")
              << ", flushed " << a.run.out << " (summary.json marked interrupted)\n";
    return common::exitCode(Exit::kInterrupted);
  }
  if (!s.link.fault.empty()) {
    std::cerr << "error: autopilot link: " << s.link.fault << " (replay stopped)\n";
    return common::exitCode(Exit::kLink);
  }
  return common::exitCode(Exit::kOk);
}

}  // namespace

Command addReplay(CLI::App& app, EngineResources* resources) {
  auto a = std::make_shared<ReplayArgs>();
  a->run.resources = resources;
  CLI::App* rep = app.add_subcommand(
      "replay",
      "Run a recorded image sequence through the pipeline (open loop: detection, features, "
      "filter, controller, limiter on every frame) and write the run folder to --out.");
  rep->add_option("--input", a->input,
                  "A folder of images (png, jpg, pgm, ppm; natural order), a pattern "
                  "(img-%04d.png), a video, an MRPT .rawlog (ours or any program's), a ROS 1 .bag, "
                  "a ROS 2 bag (folder with metadata.yaml, .mcap or .db3) or an EuRoC/ASL "
                  "dataset (docs/replay.md)")
      ->required();
  rep->add_option("--camera", a->camera,
                  "Calibration: a ViSP camera XML (camera.calibration_name picks the camera) "
                  "or a YAML with a camera: section (a run's config.yaml). Default: the "
                  "container's (rawlog camera parameters, bag CameraInfo)");
  rep->add_option("--topic", a->topic, "ROS bag: the image topic (default: the only one)");
  rep->add_option("--sensor-label", a->sensor_label,
                  "MRPT rawlog: the image sensor's label (default: the only one)");
  rep->add_option("--stereo", a->stereo, "Stereo pairs: the left (default) or right image")
      ->check(CLI::IsMember({"left", "right"}));
  CLI::Option* fps = rep->add_option("--fps", a->fps,
                  "Frame rate for images without timestamps (no timestamps.txt beside them), "
                  "frames/s, in (0, 10000]");
  rep->add_option("--pace", a->pace,
                  "fast (default): as fast as the machine goes; realtime: follow the timestamps")
      ->check(CLI::IsMember({"fast", "realtime"}));
  rep->add_option("--start", a->start, "Skip the frames before this time, s from the first, >= 0");
  CLI::Option* end = rep->add_option("--end", a->end, "Stop after this time, s from the first, > --start");
  a->run.add(*rep, "runs/replay");
  rep->add_option("--px4", a->px4,
                  "Stream each frame's command to a PX4 at udp://HOST:PORT (SITL, or a bench "
                  "autopilot with the propellers off) to check the link: HEARTBEAT 1 Hz, "
                  "SET_POSITION_TARGET_LOCAL_NED (BODY_NED, velocity + yaw rate); implies "
                  "--pace realtime; never requests OFFBOARD or arms");
  return {rep, [a, fps, end] {
            a->fps_given = fps->count() > 0;
            a->end_given = end->count() > 0;
            return runReplayCommand(*a);
          }};
}

}  // namespace tcmpc::cli
