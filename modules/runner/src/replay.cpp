#include "tcmpc/runner/replay.h"

#include <chrono>
#include <condition_variable>
#include <deque>
#include <exception>
#include <iostream>
#include <mutex>
#include <thread>

#include "tcmpc/common/enum_names.h"
#include "tcmpc/detection/detector.h"
#include "tcmpc/mavlink/client.h"
#include "tcmpc/runner/autopilot_link.h"
#include "tcmpc/runner/image_frontend.h"
#include "tcmpc/runner/simulate.h"

namespace tcmpc::runner {
namespace {

using Clock = std::chrono::steady_clock;

double microsSince(Clock::time_point t0) {
  return std::chrono::duration<double, std::micro>(Clock::now() - t0).count();
}

/// Decodes on its own thread, at most kDepth frames ahead: decoding (PNG, JPEG, video)
/// overlaps detection and control. An InputError of the source is re-thrown by pop().
class Prefetch {
 public:
  explicit Prefetch(replay::FrameSource& source) : source_(source) {
    worker_ = std::thread([this] { run(); });
  }
  ~Prefetch() {
    {
      std::lock_guard<std::mutex> lock(m_);
      quit_ = true;
    }
    cv_.notify_all();
    worker_.join();
  }
  Prefetch(const Prefetch&) = delete;
  Prefetch& operator=(const Prefetch&) = delete;

  /// The next frame, std::nullopt at the end.
  std::optional<replay::SourceFrame> pop() {
    std::unique_lock<std::mutex> lock(m_);
    cv_.wait(lock, [this] { return !queue_.empty() || done_; });
    if (queue_.empty()) {
      if (error_) std::rethrow_exception(error_);
      return std::nullopt;
    }
    auto f = std::move(queue_.front());
    queue_.pop_front();
    cv_.notify_all();
    return f;
  }

 private:
  static constexpr size_t kDepth = 4;

  void run() {
    try {
      for (;;) {
        {
          std::unique_lock<std::mutex> lock(m_);
          cv_.wait(lock, [this] { return queue_.size() < kDepth || quit_; });
          if (quit_) break;
        }
        std::optional<replay::SourceFrame> f = source_.next();
        std::lock_guard<std::mutex> lock(m_);
        if (!f) break;
        queue_.push_back(std::move(*f));
        cv_.notify_all();
      }
    } catch (...) {
      std::lock_guard<std::mutex> lock(m_);
      error_ = std::current_exception();
    }
    std::lock_guard<std::mutex> lock(m_);
    done_ = true;
    cv_.notify_all();
  }

  replay::FrameSource& source_;
  std::thread worker_;
  std::mutex m_;
  std::condition_variable cv_;
  std::deque<replay::SourceFrame> queue_;
  bool done_{false};
  bool quit_{false};
  std::exception_ptr error_;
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
  detection::TagDetector detector(cfg.detection, cfg.target.tag_id);
  RoiHint hint(k);

  const RunSummary identity = runIdentity(cfg, "replay", "measured");
  std::optional<AutopilotLink> link;
  if (!r.px4_url.empty()) {
    link.emplace(cfg.px4, r.px4_url, /*arm=*/false, /*dry_run=*/false, r.quiet);
    link->start();
  }
  const bool realtime = r.realtime || link.has_value();  // setpoints at the recorded rate
  Runner runner(cfg, options, identity, 0);

  std::vector<double> decode_us, pipeline_us;
  int read = 0, skipped = 0;
  const Clock::time_point wall0 = Clock::now();
  std::optional<double> t_first;  // of the first readable frame, s
  {
    Prefetch prefetch(*source);
    while (auto item = prefetch.pop()) {
      replay::SourceFrame& f = *item;
      if (f.t < r.start_s) continue;
      if (f.t > r.end_s) break;
      ++read;
      decode_us.push_back(f.decode_us);  // measured by the source, on whichever thread
      if (!f.ok) {
        ++skipped;
        std::cerr << "warning: " << f.name << ": skipped (" << f.error << ")\n";
        continue;
      }
      if (!t_first) {
        checkFrameSize(f.name, f.image, k, "give the camera that took it");
        t_first = f.t;
      }
      if (realtime) {
        const auto due = wall0 + std::chrono::duration_cast<Clock::duration>(
                                     std::chrono::duration<double>(f.t - *t_first));
        std::this_thread::sleep_until(due);
      }
      // The recorded frame "arrives" now: the link's latency counts from here.
      const double arrival = mavlink::OffboardClient::now();
      pipeline::Observation obs;
      obs.t = f.t - *t_first;
      obs.have_attitude = f.have_attitude;
      obs.roll = f.roll;
      obs.pitch = f.pitch;
      obs.u_flown = f.u_flown;
      DetectionRow det;
      const std::optional<features::Corners> found =
          detectInto(detector, f.image, hint, &obs, &det);
      const Clock::time_point t0 = Clock::now();
      pipeline::StepRecord rec = pipeline.step(obs);
      pipeline_us.push_back(microsSince(t0));
      hint.update(rec, found);
      const bool stop = runner.stopRequested();
      if (stop) pipeline.forceHover(rec, pipeline::Fault::kInterrupted);
      SourceFrame sf;
      sf.detected = obs.detected;
      sf.pixels = obs.pixels;
      sf.image = &f.image;
      const std::optional<Eigen::Vector4d> e =
          rec.servoing ? std::optional<Eigen::Vector4d>(rec.e) : std::nullopt;
      LinkRow row;
      if (link) row = link->send(rec.u, arrival, arrival, obs.have_attitude);
      runner.record(rec, pipeline.controller(), nullptr, e, det, sf, row);
      if (stop) break;
      if (link && link->failed()) {
        runner.abort(link->faultText());
        break;
      }
    }
  }
  if (link) link->stop();  // zero velocity for px4.stop_hold_s
  if (read == 0)
    throw replay::InputError(r.input + ": no frames between --start " + std::to_string(r.start_s) +
                             " s and --end " + std::to_string(r.end_s) + " s");
  RunSummary& s = runner.summary();
  s.frames_read = read;
  s.frames_skipped = skipped;
  s.kf_input = common::enumName(ps.kf_input);
  const bool timing = options.record_timing;
  s.decode_us_median = timing ? percentile(decode_us, 0.5) : 0.0;
  s.pipeline_us_median = timing ? percentile(pipeline_us, 0.5) : 0.0;
  s.replay_fps = timing ? read / std::max(1e-9, microsSince(wall0) * 1e-6) : 0.0;
  if (link) link->fill(&s.link, timing);
  return runner.finish();
}

}  // namespace tcmpc::runner
