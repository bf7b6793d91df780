// tcmpc-ibvs live: a live camera through the pipeline, every command to PX4 over MAVLink.
#include <unistd.h>

#include <cstdio>
#include <iostream>
#include <limits>
#include <memory>
#include <optional>
#include <sstream>

#include "../commands.h"
#include "../engine.h"
#include "../failure.h"
#include "../printers.h"
#include "../run_flags.h"
#include "tcmpc/replay/v4l2.h"
#include "tcmpc/runner/live.h"
#include "tcmpc/sitl/sitl.h"

namespace tcmpc::cli {

namespace {

using common::ErrorKind;
using common::Exit;

struct LiveArgs {
  RunFlags run;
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
  bool save_images{false};
};

/// The flag relations CLI11 cannot say: a device, and exactly one of --px4 and --dry-run.
void checkLiveFlags(const LiveArgs& a) {
  if (a.device.empty())
    throw common::Error(ErrorKind::kUsage,
                        "live: --device is required (/dev/videoN, or sim:// for the simulated "
                        "vehicle); --list-devices shows the cameras");
  if (a.px4.empty() == !a.dry_run)
    throw common::Error(ErrorKind::kUsage,
                        a.dry_run ? "live: --px4 and --dry-run exclude each other (a dry run "
                                    "sends nothing)"
                                  : "live: give --px4 udp://HOST:PORT to fly (e.g. "
                                    "udp://127.0.0.1:14540 for PX4 SITL), or --dry-run to run "
                                    "everything without sending");
  if (a.arm && a.dry_run)
    throw common::Error(ErrorKind::kUsage,
                        "live: --arm needs --px4 (a dry run has no autopilot to arm)");
  a.run.check();
}

struct FrameSize {
  int width{0};   // px
  int height{0};  // px
};

/// --size WIDTHxHEIGHT, read before the configuration so that a typo fails first.
std::optional<FrameSize> parseSize(const std::string& text) {
  if (text.empty()) return std::nullopt;
  FrameSize size;
  char x = 0;
  std::istringstream is(text);
  if (!(is >> size.width >> x >> size.height) || x != 'x' || size.width <= 0 ||
      size.height <= 0 || !is.eof())
    throw common::Error(ErrorKind::kUsage,
                        "--size " + text + ": expected WIDTHxHEIGHT, e.g. 640x480");
  return size;
}

/// What runLive needs from the flags; the frame size from --size, else the calibration's.
runner::LiveOptions liveOptions(const LiveArgs& a, const config::AppConfig& cfg,
                                const std::optional<FrameSize>& size) {
  runner::LiveOptions live;
  live.device = a.device;
  live.px4_url = a.px4;
  live.dry_run = a.dry_run;
  live.arm = a.arm;
  live.duration_s = a.duration;
  live.quiet = a.run.quiet;
  live.v4l2.pixel_format = a.pixel_format;
  live.v4l2.fps = 1.0 / cfg.control.ts;
  live.v4l2.width = size ? size->width : cfg.camera.intrinsics.width;
  live.v4l2.height = size ? size->height : cfg.camera.intrinsics.height;
  return live;
}

/// The configuration: the shared flags, --fps as the controller's step, --camera.
config::AppConfig liveConfig(const LiveArgs& a, bool simulated) {
  std::vector<std::string> sets = a.run.overrides();
  // The controller's model step is the camera's frame period.
  if (a.fps > 0.0) sets.push_back("control.ts=" + exact(1.0 / a.fps));
  config::AppConfig cfg = loadWithCamera(a.run.config_file, sets, a.camera);
  if (!simulated && a.camera.empty() && cfg.camera.calibration_file.empty())
    throw common::Error(ErrorKind::kUsage,
                        "live: --camera F is required for " + a.device +
                            " (a ViSP camera XML, e.g. from visp-calibrate-camera, or a YAML "
                            "with a camera: section); the default intrinsics are the "
                            "simulator's");
  return cfg;
}

/// The exit of a run that ended as `res` says, with its line on stderr.
int liveExit(const runner::LiveResult& res, const config::AppConfig& cfg, const LiveArgs& a) {
  using runner::LiveEnd;
  switch (res.end) {
    case LiveEnd::kDone:
      return common::exitCode(Exit::kOk);
    case LiveEnd::kInterrupted:
      std::cerr << "interrupted: commanded zero velocity for " << cfg.px4.stop_hold_s
                << " s, flushed " << a.run.out << "\n";
      return common::exitCode(Exit::kInterrupted);
    case LiveEnd::kLinkLost:
      std::cerr << "error: autopilot link: " << res.why << "\n";
      return common::exitCode(Exit::kLink);
    case LiveEnd::kCameraLost:
    case LiveEnd::kRecordingFailed:
      std::cerr << "error: " << res.why << " (commanded zero velocity)\n";
      return common::exitCode(Exit::kInput);
  }
  return common::exitCode(Exit::kOk);
}

int runLiveCommand(const LiveArgs& a) {
  if (a.list_devices) {
    std::cout << engine().describe_cameras();
    return common::exitCode(Exit::kOk);
  }
  checkLiveFlags(a);
  const bool simulated = sitl::isSimDevice(a.device);
  const std::optional<FrameSize> size = parseSize(a.size);
  const config::AppConfig cfg = liveConfig(a, simulated);
  const runner::LiveOptions live = liveOptions(a, cfg, size);
  runner::RunOptions opt = a.run.runOptions();
  opt.inputs.insert(opt.inputs.end(), {a.camera, cfg.camera.calibration_file});
  opt.save_images = a.save_images;
  if (!a.run.quiet && isatty(fileno(stderr))) {
    opt.progress = [](double t, double) { std::fprintf(stderr, "\r  live %.0f s", t); };
  }
  const runner::LiveResult res = recordingFailure(
      opt, engine().live_identity(cfg, live), [&] { return engine().run_live(cfg, live, opt); });
  if (opt.progress) std::fprintf(stderr, "\r\033[K");
  if (!a.run.quiet) {
    const std::string files = std::string("{config.yaml,steps.csv,summary.json,run.rawlog") +
                              (a.save_images ? ",run_Images/" : "") +
                              (simulated && !a.dry_run ? ",autopilot.csv" : "") + "}";
    printLiveSummary(res.summary, a.device, a.run.out, files);
  }
  return liveExit(res, cfg, a);
}

}  // namespace

Command addLive(CLI::App& app) {
  auto a = std::make_shared<LiveArgs>();
  CLI::App* liv = app.add_subcommand(
      "live",
      "Fly: a live camera (V4L2, e.g. a RealSense D435i's colour stream, YUYV 640x480@30, "
      "without its SDK; or sim:// for the simulated vehicle) through the pipeline, every "
      "frame's body-velocity command to PX4 over MAVLink/UDP. Zero velocity on a camera "
      "stall (0.5 s), a lost target, a fault and Ctrl-C. Exit 4 when the autopilot goes "
      "silent (1 s) or refuses OFFBOARD, 3 when the camera is lost (3 s).");
  liv->add_option("--device", a->device,
                  "/dev/videoN, or sim:// (a simulated PX4 listens on the --px4 address and a "
                  "rendered camera follows its vehicle; sim://?silent_after=S&reject_offboard=1"
                  "&garbage=1&pilot_offboard=S&camera_stall=A,B inject faults)");
  liv->add_flag("--list-devices", a->list_devices,
                "Print the V4L2 devices with their pixel formats, sizes and rates, and exit");
  liv->add_option("--camera", a->camera,
                  "Calibration (required for /dev/video*): a ViSP camera XML or a YAML with a "
                  "camera: section");
  liv->add_option("--px4", a->px4,
                  "The autopilot, udp://HOST:PORT: PX4 SITL's offboard link listens on "
                  "udp://127.0.0.1:14580 and answers the sender (--set px4.local_port=14540 "
                  "sends from the port it talks to by default); on a companion computer, the "
                  "port mavlink-router or PX4's onboard MAVLink instance listens on");
  liv->add_flag("--dry-run", a->dry_run,
                "Run everything (camera, detection, control, the session) but send nothing");
  liv->add_flag("--arm", a->arm,
                "After 1 s of setpoints, request OFFBOARD (DO_SET_MODE) and arm (400); without "
                "it the pilot switches to OFFBOARD from the radio");
  liv->add_option("--pixel-format", a->pixel_format,
                  "V4L2 fourcc: YUYV, MJPG, GREY, UYVY, NV12, ... (default: the first the "
                  "device offers that we convert, preferring GREY, YUYV, MJPG)");
  liv->add_option("--size", a->size, "Frame size WIDTHxHEIGHT (default: the calibration's)");
  liv->add_option("--fps", a->fps,
                  "Frame rate to request, frames/s; also sets control.ts = 1/fps (default: "
                  "1/control.ts = 30)")
      ->check(CLI::Range(1.0, 500.0));
  liv->add_option("--duration", a->duration, "End after this long, s (default: until Ctrl-C)")
      ->check(CLI::PositiveNumber);
  a->run.add(*liv, "runs/live");
  liv->add_flag("--save-images", a->save_images,
                "Record every camera image to DIR/run_Images with DIR/run.rawlog (timestamps, "
                "calibration, ATTITUDE roll and pitch): a dataset `replay` reads");
  return {liv, [a] { return runLiveCommand(*a); }};
}

}  // namespace tcmpc::cli
