// `tcmpc-ibvs replay` (docs/replay.md, docs/outputs.md): a recorded image sequence through
// the same pipeline as `simulate`, open loop (no vehicle): detection (with the region of
// interest), features, filter, controller and limiter on every frame, into the same run
// folder. Decoding runs on its own thread, a few frames ahead of the processing.
#pragma once

#include <limits>
#include <optional>
#include <string>

#include "tcmpc/config/config.h"
#include "tcmpc/replay/source.h"
#include "tcmpc/runner/runner.h"

namespace tcmpc::runner {

struct ReplayOptions {
  std::string input;               // folder, pattern, video, rawlog or bag (replay::openSource)
  replay::SourceOptions source{};  // --topic, --fps
  bool realtime{false};            // follow the timestamps (default: as fast as possible)
  double start_s{0.0};             // frames before this time (s, from the first) are skipped
  double end_s{std::numeric_limits<double>::infinity()};  // and after this one
  /// The camera: true when cfg.camera came from --camera (or the config); false: the
  /// container's intrinsics are used, and a container without them is an error.
  bool camera_given{false};
  /// udp://HOST:PORT: stream each frame's command to a PX4 (SITL, or a bench autopilot
  /// with its propellers off) to check the link; the replay then follows the timestamps.
  /// Never arms. Empty: no link.
  std::string px4_url{};
  bool quiet{false};  // no "px4: ..." news on stderr
  /// What the filter predicts with; unset: the recording's flown commands when it carries
  /// them (our rawlogs), else none (the features' own rate).
  std::optional<pipeline::KfInput> kf_input{};
};

/// @throws replay::InputError (exit 3) for input that cannot be replayed: no frames, no
/// calibration, a frame size that is not the calibration's; config::ConfigError for a bad
/// target id; mavlink::LinkError (exit 4) when the autopilot of px4_url is not heard.
/// A link that fails during the replay ends it: summary.link.fault says why (exit 4).
/// The identity fields runReplay's summary starts from (and a failed replay's).
RunSummary replayIdentity(const config::AppConfig& cfg);

RunSummary runReplay(const config::AppConfig& cfg, const ReplayOptions& replay,
                     const RunOptions& options);

}  // namespace tcmpc::runner
