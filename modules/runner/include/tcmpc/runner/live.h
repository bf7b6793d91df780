// `tcmpc-ibvs live` (docs/live.md, docs/outputs.md): a camera (V4L2, or the simulated
// one of sim://) through the same pipeline as simulate and replay, every frame's command
// streamed to PX4 over MAVLink (or, with --dry-run, to nowhere), with the failsafes a
// pilot expects: zero velocity on a camera stall, a lost target, a fault or Ctrl-C.
#pragma once

#include <limits>
#include <string>

#include "tcmpc/config/config.h"
#include "tcmpc/replay/v4l2.h"
#include "tcmpc/runner/runner.h"

namespace tcmpc::runner {

struct LiveOptions {
  std::string device{"/dev/video0"};  // a V4L2 node, or sim://[?behaviour] (sitl.h)
  replay::V4l2Options v4l2{};         // format, size, rate (the device is `device`)
  std::string px4_url{};              // udp://HOST:PORT; empty only with dry_run
  bool dry_run{false};                // run everything, send nothing
  bool arm{false};                    // request OFFBOARD and arm after 1 s of setpoints
  double duration_s{std::numeric_limits<double>::infinity()};  // end after this long, s
  double camera_lost_s{3.0};  // no frame for this long ends the run (exit 3), s
  bool quiet{false};          // no "px4: ..." news on stderr
};

/// How a live run ended (the CLI maps it to the exit code).
enum class LiveEnd {
  kDone,         ///< --duration reached: 0
  kInterrupted,  ///< SIGINT/SIGTERM: 130
  kLinkLost,     ///< the autopilot went silent or refused: 4
  kCameraLost,   ///< no frame for camera_lost_s, or the source ended: 3
  kRecordingFailed,  ///< a record (steps.csv, run.rawlog, an image) could not be written: 3
};

struct LiveResult {
  RunSummary summary;
  LiveEnd end{LiveEnd::kDone};
  std::string why;  // one sentence for kLinkLost and kCameraLost
};

/// @throws replay::InputError (exit 3) for a device that cannot be opened or frames that
/// do not match the calibration; mavlink::LinkError (exit 4) when the autopilot is not
/// heard at the start; std::invalid_argument (exit 2) for a bad URL or a sim:// option.
/// The identity fields runLive's summary starts from (and a failed live run's).
RunSummary liveIdentity(const config::AppConfig& cfg, const LiveOptions& live);

LiveResult runLive(const config::AppConfig& cfg, const LiveOptions& live,
                   const RunOptions& options);

}  // namespace tcmpc::runner
