#include "tcmpc/runner/live.h"

#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <iostream>
#include <mutex>
#include <thread>

#include "tcmpc/common/enum_names.h"
#include "tcmpc/detection/detector.h"
#include "tcmpc/mavlink/client.h"
#include "tcmpc/runner/autopilot_link.h"
#include "tcmpc/runner/image_frontend.h"
#include "tcmpc/runner/simulate.h"
#include "tcmpc/sitl/sitl.h"

namespace tcmpc::runner {
namespace {

double now() { return mavlink::OffboardClient::now(); }

/// Grabs on its own thread and keeps only the newest frame: a live loop processes the
/// latest image, never a queue of old ones (a frame overwritten unprocessed is dropped).
/// Inline (the simulated camera, which renders with the OpenGL context of the thread that
/// made it), pop() calls the source itself; it returns within a frame period.
class Grabber {
 public:
  Grabber(replay::FrameSource& source, bool threaded) : source_(source), threaded_(threaded) {
    if (threaded_) thread_ = std::thread([this] { run(); });
  }
  ~Grabber() {
    quit_ = true;
    if (threaded_) thread_.join();  // next() returns within a frame period or its timeout
  }
  Grabber(const Grabber&) = delete;
  Grabber& operator=(const Grabber&) = delete;

  /// The newest frame (ok or not) if one came within timeout_s.
  std::optional<replay::SourceFrame> pop(double timeout_s) {
    if (!threaded_) {
      std::optional<replay::SourceFrame> f = source_.next();
      if (!f) ended_ = true;
      return f;
    }
    std::unique_lock<std::mutex> lock(m_);
    cv_.wait_for(lock, std::chrono::duration<double>(timeout_s),
                 [this] { return slot_.has_value() || ended_; });
    std::optional<replay::SourceFrame> f;
    f.swap(slot_);
    return f;
  }
  /// The source ended (or threw): the error's text, "" for a plain end.
  std::optional<std::string> ended() const {
    std::lock_guard<std::mutex> lock(m_);
    if (!ended_) return std::nullopt;
    return error_;
  }
  int dropped() const {
    std::lock_guard<std::mutex> lock(m_);
    return dropped_;
  }

 private:
  void run() {
    try {
      while (!quit_) {
        std::optional<replay::SourceFrame> f = source_.next();
        std::lock_guard<std::mutex> lock(m_);
        if (!f) break;
        if (slot_ && slot_->ok) ++dropped_;
        if (slot_) f->dropped_before += slot_->dropped_before;  // the driver's gaps stay counted
        if (slot_ && !slot_->ok && !slot_->error.empty() &&
            slot_->error.find("no frame") == std::string::npos)  // said, though replaced
          std::cerr << "warning: " << slot_->name << ": skipped (" << slot_->error << ")\n";
        slot_ = std::move(f);
        cv_.notify_all();
      }
    } catch (const std::exception& e) {
      std::lock_guard<std::mutex> lock(m_);
      error_ = e.what();
    }
    std::lock_guard<std::mutex> lock(m_);
    ended_ = true;
    cv_.notify_all();
  }

  replay::FrameSource& source_;
  bool threaded_;
  std::thread thread_;
  std::atomic<bool> quit_{false};
  mutable std::mutex m_;
  std::condition_variable cv_;
  std::optional<replay::SourceFrame> slot_;
  bool ended_{false};
  std::string error_;
  int dropped_{0};
};

/// What `--device sim://` adds: the simulated vehicle, its autopilot on the --px4 address
/// and its camera.
struct SimRig {
  std::unique_ptr<sitl::SimWorld> world;
  std::unique_ptr<sitl::FakeAutopilot> autopilot;
  std::unique_ptr<sitl::SimCamera> camera;
};

SimRig makeSimRig(const config::AppConfig& cfg, const LiveOptions& live,
                  const features::CameraMount& mount) {
  const sitl::Behaviour b = sitl::parseSimDevice(live.device);
  if (cfg.sim.camera_mode != sim::CameraMode::kRender)
    throw std::invalid_argument(
        "--device sim:// renders camera images: sim.camera_mode must be "
        "render, not geometric");
  SimRig rig;
  rig.world = std::make_unique<sitl::SimWorld>(makeSimulator(cfg, mount), now());
  if (!live.dry_run) {
    const mavlink::UdpEndpoint at = mavlink::parseUdpUrl(live.px4_url);
    if (!at.loopback())
      throw std::invalid_argument("--px4 " + live.px4_url +
                                  ": with --device sim:// the simulated autopilot listens on "
                                  "this machine: give a loopback address (udp://127.0.0.1:PORT)");
    rig.autopilot = std::make_unique<sitl::FakeAutopilot>(rig.world.get(), at, b,
                                                          static_cast<uint64_t>(cfg.sim.seed));
    rig.autopilot->start();
  }
  rig.camera = std::make_unique<sitl::SimCamera>(
      *rig.world, cfg.control.ts, b, cfg.camera.intrinsics.width, cfg.camera.intrinsics.height);
  return rig;
}

/// The simulated autopilot's side of the wire, for the closed-loop test and the curious:
/// every setpoint it received (time from the world's start, s; float32 values).
void writeAutopilotLog(const std::string& path, const sitl::FakeAutopilot& ap, double t0) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (!f) throw std::runtime_error(path + ": cannot create");
  std::fputs("t,vx,vy,vz,yaw_rate,coordinate_frame,type_mask,followed,roll,pitch,yaw,vn,ve,vd\n",
             f);
  for (const sitl::ReceivedSetpoint& r : ap.setpoints()) {
    const Eigen::Vector4d v = r.flown.value_or(Eigen::Vector4d::Constant(NAN));
    std::fprintf(f, "%.6f,%.9g,%.9g,%.9g,%.9g,%d,%d,%d,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g\n", r.t - t0,
                 r.sp.vx, r.sp.vy, r.sp.vz, r.sp.yaw_rate, r.sp.coordinate_frame, r.sp.type_mask,
                 r.followed, r.attitude.roll, r.attitude.pitch, r.attitude.yaw, v[0], v[1], v[2]);
  }
  if (std::fclose(f) != 0) throw std::runtime_error(path + ": write failed");
}

}  // namespace

LiveResult runLive(const config::AppConfig& cfg_in, const LiveOptions& live,
                   const RunOptions& options) {
  checkTargetId(cfg_in);
  config::AppConfig cfg = cfg_in;
  pipeline::PipelineSettings ps = pipelineSettingsFor(cfg);
  ps.frame_times = true;  // a live camera's frames come when they come
  // A dry run flies nothing: the camera moves on its own (hand-held), not by our commands.
  if (live.dry_run) ps.kf_input = pipeline::KfInput::kNone;
  const bool simulated = sitl::isSimDevice(live.device);

  // The camera first: a missing device fails before the link waits for the autopilot.
  SimRig rig;
  std::unique_ptr<replay::FrameSource> v4l2;
  replay::FrameSource* source = nullptr;
  if (simulated) {
    rig = makeSimRig(cfg, live, ps.mount);
    source = rig.camera.get();
  } else {
    replay::V4l2Options o = live.v4l2;
    o.device = live.device;
    v4l2 = replay::openV4l2(o);
    source = v4l2.get();
  }
  const features::CameraIntrinsics& k = cfg.camera.intrinsics;

  // Declared after the rig: destroyed first, so its zero-velocity hold reaches the
  // simulated autopilot.
  AutopilotLink link(cfg.px4, live.px4_url, live.arm, live.dry_run, live.quiet);
  link.start();

  pipeline::Pipeline pipeline(ps);
  detection::TagDetector detector(cfg.detection, cfg.target.tag_id);
  RoiHint hint(k);
  Runner runner(cfg, options, runIdentity(cfg, simulated ? "live sim" : "live", "measured"), 0);

  LiveResult result;
  const double t_start = now();
  double last_frame_t = t_start;
  bool first = true;
  int read = 0;
  int driver_dropped = 0;
  {
    Grabber grab(*source, /*threaded=*/!simulated);
    for (;;) {
      if (runner.stopRequested()) {
        result.end = LiveEnd::kInterrupted;
        break;
      }
      if (link.failed()) {
        result.end = LiveEnd::kLinkLost;
        result.why = link.faultText();
        break;
      }
      if (now() - t_start >= live.duration_s) break;
      std::optional<replay::SourceFrame> f = grab.pop(0.05);
      if (!f || !f->ok) {
        if (f && !f->error.empty() && f->error.find("no frame") == std::string::npos)
          std::cerr << "warning: " << f->name << ": skipped (" << f->error << ")\n";
        if (const auto end = grab.ended(); end && !f) {
          result.end = LiveEnd::kCameraLost;
          result.why = live.device + ": the camera stopped delivering frames" +
                       (end->empty() ? "" : " (" + *end + ")");
          break;
        }
        if (now() - last_frame_t > live.camera_lost_s) {
          char buf[64];
          std::snprintf(buf, sizeof buf, "%.1f", live.camera_lost_s);
          result.end = LiveEnd::kCameraLost;
          result.why = live.device + ": no frame for " + buf + " s: the camera is lost";
          break;
        }
        continue;
      }
      driver_dropped += f->dropped_before;  // the camera's own gaps (V4L2 sequence numbers)
      const double processing = now();
      last_frame_t = processing;
      ++read;
      if (first) {
        checkFrameSize(live.device + " " + f->name, f->image, k,
                       "give --camera for this size, or --size to match it");
        first = false;
      }
      const double capture = std::isfinite(f->capture_s) ? f->capture_s : processing;
      pipeline::Observation obs;
      obs.t = capture - t_start;
      if (const auto rp = link.attitudeAt(capture)) {
        obs.have_attitude = true;
        obs.roll = (*rp)[0];
        obs.pitch = (*rp)[1];
      }
      DetectionRow det;
      const std::optional<features::Corners> found =
          detectInto(detector, f->image, hint, &obs, &det);
      pipeline::StepRecord rec = pipeline.step(obs);
      hint.update(rec, found);
      const LinkRow row = link.send(rec.u, capture, processing, obs.have_attitude);
      SourceFrame sf;
      sf.detected = obs.detected;
      sf.pixels = obs.pixels;
      sf.image = &f->image;
      if (obs.have_attitude) sf.attitude = std::array<double, 2>{obs.roll, obs.pitch};
      const std::optional<Eigen::Vector4d> e =
          rec.servoing ? std::optional<Eigen::Vector4d>(rec.e) : std::nullopt;
      runner.record(rec, pipeline.controller(), nullptr, e, det, sf, row);
    }
    link.countDropped(grab.dropped() + driver_dropped);
  }
  // Zero velocity for px4.stop_hold_s on every way out (unless the link itself failed).
  link.stop();
  if (rig.autopilot) {
    rig.autopilot->stop();
    if (!options.out_dir.empty())
      writeAutopilotLog((std::filesystem::path(options.out_dir) / "autopilot.csv").string(),
                        *rig.autopilot, rig.world->t0());
  }
  RunSummary& s = runner.summary();
  s.frames_read = read;
  s.kf_input = common::enumName(ps.kf_input);
  s.interrupted = result.end == LiveEnd::kInterrupted;
  if (result.end == LiveEnd::kLinkLost || result.end == LiveEnd::kCameraLost)
    s.abort_reason = result.why;
  link.fill(&s.link, options.record_timing);
  s.link.frames_dropped_driver = driver_dropped;
  result.summary = runner.finish();
  return result;
}

}  // namespace tcmpc::runner
