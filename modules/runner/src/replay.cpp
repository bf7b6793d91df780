#include "tcmpc/runner/replay.h"

#include <chrono>
#include <cmath>
#include <thread>

#include "tcmpc/common/enum_names.h"
#include "tcmpc/detection/target_detector.h"
#include "tcmpc/mavlink/client.h"
#include "tcmpc/runner/autopilot_link.h"
#include "tcmpc/runner/frame_loop.h"
#include "tcmpc/runner/image_frontend.h"
#include "tcmpc/runner/resources.h"
#include "tcmpc/runner/simulate.h"

namespace tcmpc::runner {
namespace {

using Clock = std::chrono::steady_clock;

double microsSince(Clock::time_point t0) {
  return std::chrono::duration<double, std::micro>(Clock::now() - t0).count();
}

/// Recorded frames, read ahead by a FrameReader, between --start and --end, paced at
/// their own rate when realtime. Counts what it read and skipped.
class ReplayFeed final : public Feed {
 public:
  ReplayFeed(replay::FrameSource& source, const ReplayOptions& r,
             const features::CameraIntrinsics& k, bool realtime)
      : reader_(source, FrameReader::Policy::kQueue), r_(r), k_(k), realtime_(realtime) {}

  FeedFrame next() override {
    for (;;) {
      ReadFrame rf = reader_.next();
      if (rf.status == ReadStatus::kEnd) return {};
      replay::SourceFrame& f = rf.frame;
      if (f.t < r_.start_s) continue;
      if (f.t > r_.end_s) return {};
      ++read;
      decode_us.push_back(f.decode_us);  // measured by the source, on whichever thread
      FeedFrame out;
      out.name = f.name;
      if (rf.status != ReadStatus::kOk) {
        ++skipped;
        out.status = ReadStatus::kCorrupt;
        out.why = f.error;
        return out;
      }
      if (!t_first_) {
        checkFrameSize(f.name, f.image, k_, "give the camera that took it");
        t_first_ = f.t;
      }
      if (realtime_) {
        const auto due = wall0_ + std::chrono::duration_cast<Clock::duration>(
                                      std::chrono::duration<double>(f.t - *t_first_));
        std::this_thread::sleep_until(due);
      }
      // The recorded frame "arrives" now: the link's latency counts from here.
      out.arrival_s = mavlink::OffboardClient::now();
      out.status = ReadStatus::kOk;
      out.obs.t = f.t - *t_first_;
      out.obs.have_attitude = f.have_attitude;
      out.obs.roll = f.roll;
      out.obs.pitch = f.pitch;
      out.obs.u_flown = f.u_flown;
      image_ = std::move(f.image);
      out.image = &image_;
      out.detect = true;
      return out;
    }
  }

  int read{0}, skipped{0};
  std::vector<double> decode_us;

 private:
  FrameReader reader_;
  const ReplayOptions& r_;
  const features::CameraIntrinsics& k_;
  bool realtime_;
  const Clock::time_point wall0_{Clock::now()};
  std::optional<double> t_first_;  // of the first readable frame, s
  vpImage<unsigned char> image_;   // the frame in the loop's hands
};

features::CameraIntrinsics cameraFor(const config::AppConfig& cfg, const ReplayOptions& r,
                                     const replay::FrameSource& source) {
  if (r.camera_given) return cfg.camera.intrinsics;
  if (const auto k = source.intrinsics()) return *k;
  throw replay::InputError(r.input +
                           ": no calibration: give --camera F (a ViSP camera XML, or a YAML with a "
                           "camera: section such as a run's config.yaml); only rawlogs with camera "
                           "parameters and bags with a CameraInfo carry their own");
}

}  // namespace

RunSummary replayIdentity(const config::AppConfig& cfg) {
  return runIdentity(cfg, "replay", "measured");
}

RunSummary runReplay(const config::AppConfig& cfg_in, const ReplayOptions& r,
                     const RunOptions& options) {
  checkTargetId(cfg_in);
  std::unique_ptr<replay::FrameSource> source = replay::openSource(r.input, r.source);
  config::AppConfig cfg = cfg_in;
  cfg.camera.intrinsics = cameraFor(cfg_in, r, *source);
  const features::CameraIntrinsics& k = cfg.camera.intrinsics;

  pipeline::PipelineSettings ps = pipelineSettingsFor(cfg);
  ps.frame_times = true;  // the recording's own stamps, as live uses the camera's
  // What moved the camera: the recording's own commands, or (not ours) nothing we know.
  ps.kf_input = r.kf_input.value_or(source->flownCommands() ? pipeline::KfInput::kFlown
                                                             : pipeline::KfInput::kNone);
  pipeline::Pipeline pipeline(ps);
  std::optional<detection::TargetDetector> own_detector;
  detection::TargetDetector& detector = detectorFor(cfg, options.resources, own_detector);
  RoiHint hint(k);

  const RunSummary identity = replayIdentity(cfg);
  std::optional<AutopilotLink> link;
  if (!r.px4_url.empty()) {
    link.emplace(cfg.px4, r.px4_url, /*arm=*/false, /*dry_run=*/false, r.quiet);
    link->start();
  }
  const bool realtime = r.realtime || link.has_value();  // setpoints at the recorded rate
  RunOptions with_input = options;
  with_input.inputs.push_back(r.input);
  Runner runner(cfg, with_input, identity, 0);

  const Clock::time_point wall0 = Clock::now();
  LoopResult loop;
  int read = 0, skipped = 0;
  std::vector<double> decode_us;
  {
    ReplayFeed feed(*source, r, k, realtime);
    NoPlant none;
    std::optional<LinkPlant> to_link;
    if (link) to_link.emplace(*link);
    MeasuredScorer scorer;
    Plant& plant = to_link ? static_cast<Plant&>(*to_link) : none;
    loop = runFrames({feed, plant, scorer, pipeline, &detector, nullptr}, hint, runner);
    read = feed.read;
    skipped = feed.skipped;
    decode_us = std::move(feed.decode_us);
  }
  if (link) link->stop();  // zero velocity for px4.stop_hold_s
  if (read == 0)
    throw replay::InputError(r.input + ": no frames between --start " + std::to_string(r.start_s) +
                             " s and --end " + std::to_string(r.end_s) + " s");
  RunSummary& s = runner.summary();
  s.frames_read = read;
  s.frames_skipped = skipped;
  s.truncated = source->truncated();
  s.kf_input = common::enumName(ps.kf_input);
  const bool timing = options.record_timing;
  s.decode_us_median = timing ? percentile(decode_us, 0.5) : 0.0;
  s.pipeline_us_median = timing ? percentile(loop.pipeline_us, 0.5) : 0.0;
  s.replay_fps = timing ? read / std::max(1e-9, microsSince(wall0) * 1e-6) : 0.0;
  if (link) link->fill(&s.link, timing);
  const bool none_decoded = read == skipped && loop.end == LoopEnd::kDone;
  const std::string none_why = r.input + ": none of its " + std::to_string(read) +
                               " frames could be decoded (see the warnings above)";
  if (none_decoded) s.abort_reason = none_why;
  RunSummary done = runner.finish();
  if (none_decoded) throw replay::InputError(none_why);  // after summary.json says so
  return done;
}

}  // namespace tcmpc::runner
