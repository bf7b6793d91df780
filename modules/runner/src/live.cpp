#include "tcmpc/runner/live.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>

#include "tcmpc/common/enum_names.h"
#include "tcmpc/detection/target_detector.h"
#include "tcmpc/mavlink/client.h"
#include "tcmpc/runner/autopilot_link.h"
#include "tcmpc/runner/frame_loop.h"
#include "tcmpc/runner/image_frontend.h"
#include "tcmpc/runner/simulate.h"
#include "tcmpc/sitl/sitl.h"

namespace tcmpc::runner {
namespace {

double now() { return mavlink::OffboardClient::now(); }

/// The camera: the newest frame, read on the reader's thread (inline for the simulated
/// camera, which renders with the OpenGL context of the thread that made it), its roll and
/// pitch from the link's ATTITUDE at the capture time. Ends at --duration, and with a
/// fault when the camera stops or delivers nothing for camera_lost_s.
class LiveFeed final : public Feed {
 public:
  LiveFeed(replay::FrameSource& source, bool threaded, const LiveOptions& live,
           const features::CameraIntrinsics& k, const AutopilotLink& link)
      : reader_(source, FrameReader::Policy::kNewest, threaded), live_(live), k_(k), link_(link) {}

  FeedFrame next() override {
    FeedFrame out;
    if (now() - t_start_ >= live_.duration_s) return out;  // kEnd: --duration reached
    ReadFrame rf;
    try {
      rf = reader_.next(kPoll);
    } catch (const std::exception& e) {
      out.why = live_.device + ": the camera stopped delivering frames (" + e.what() + ")";
      return out;
    }
    if (rf.status == ReadStatus::kEnd) {
      out.why = live_.device + ": the camera stopped delivering frames";
      return out;
    }
    replay::SourceFrame& f = rf.frame;
    out.name = f.name;
    if (rf.status != ReadStatus::kOk) return notOk(rf.status, f);
    out.arrival_s = now();
    last_frame_t_ = out.arrival_s;
    ++read;
    driver_dropped += f.dropped_before;  // the camera's own gaps (V4L2 sequence numbers)
    if (read == 1)
      checkFrameSize(live_.device + " " + f.name, f.image, k_,
                     "give --camera for this size, or --size to match it");
    out.capture_s = std::isfinite(f.capture_s) ? f.capture_s : out.arrival_s;
    out.status = ReadStatus::kOk;
    out.obs.t = out.capture_s - t_start_;
    if (const auto rp = link_.attitudeAt(out.capture_s)) {
      out.obs.have_attitude = true;
      out.obs.roll = (*rp)[0];
      out.obs.pitch = (*rp)[1];
      out.recorded_attitude = *rp;
    }
    image_ = std::move(f.image);
    out.image = &image_;
    out.detect = true;
    return out;
  }

  /// The frame is processed now, after detection: its command leaves at once (the link
  /// sends it straight away), so its age for the filter is from its capture to now. The
  /// pipeline's own step (filter and controller, median under 1 ms: docs/live.md) is the
  /// part of the age this leaves out.
  void adjust(pipeline::Observation& obs, bool /*found*/) override {
    obs.command_t = now() - t_start_;
  }

  int dropped() const { return reader_.dropped(); }
  int read{0};
  int driver_dropped{0};

 private:
  static constexpr double kPoll = 0.05;  // s: the loop checks the stop and the link this often

  /// A corrupt frame is skipped; no frame is a timeout until camera_lost_s, then a fault.
  FeedFrame notOk(ReadStatus status, const replay::SourceFrame& f) const {
    FeedFrame out;
    out.name = f.name;
    if (now() - last_frame_t_ > live_.camera_lost_s) {
      char buf[64];
      std::snprintf(buf, sizeof buf, "%.1f", live_.camera_lost_s);
      out.why = live_.device + ": no frame for " + buf + " s: the camera is lost";
      return out;  // kEnd
    }
    out.status = status;
    out.why = f.error;
    return out;
  }

  FrameReader reader_;
  const LiveOptions& live_;
  const features::CameraIntrinsics& k_;
  const AutopilotLink& link_;
  const double t_start_{now()};
  double last_frame_t_{t_start_};
  vpImage<unsigned char> image_;  // the frame in the loop's hands
};

/// What `--device sim://` adds: the simulated vehicle, its autopilot on the --px4 address
/// and its camera.
struct SimRig {
  std::string autopilot_log;  // sim://?autopilot_log=, "" for autopilot.csv in --out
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
  rig.autopilot_log = b.autopilot_log;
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
  rig.camera = std::make_unique<sitl::SimCamera>(*rig.world, cfg.control.ts, b,
                                                 cfg.camera.intrinsics.width,
                                                 cfg.camera.intrinsics.height,
                                                 static_cast<uint64_t>(cfg.sim.seed));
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

RunSummary liveIdentity(const config::AppConfig& cfg, const LiveOptions& live) {
  return runIdentity(cfg, sitl::isSimDevice(live.device) ? "live sim" : "live", "measured");
}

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
  detection::TargetDetector detector(cfg.detection, cfg.target, cfg.camera.intrinsics);
  RoiHint hint(k);
  Runner runner(cfg, options, liveIdentity(cfg, live), 0);

  LiveResult result;
  int read = 0;
  int driver_dropped = 0;
  {
    LiveFeed feed(*source, /*threaded=*/!simulated, live, k, link);
    LinkPlant plant(link);
    MeasuredScorer scorer;
    const LoopResult loop =
        runFrames({feed, plant, scorer, pipeline, &detector, nullptr}, hint, runner);
    result.end = loop.end == LoopEnd::kInterrupted   ? LiveEnd::kInterrupted
                 : loop.end == LoopEnd::kPlantFault  ? LiveEnd::kLinkLost
                 : loop.end == LoopEnd::kFeedFault   ? LiveEnd::kCameraLost
                 : loop.end == LoopEnd::kRecordFault ? LiveEnd::kRecordingFailed
                                                     : LiveEnd::kDone;
    result.why = loop.why;
    read = feed.read;
    driver_dropped = feed.driver_dropped;
    link.countDropped(feed.dropped() + driver_dropped);
  }
  // Zero velocity for px4.stop_hold_s on every way out (unless the link itself failed).
  link.stop();
  const bool recording_failed = result.end == LiveEnd::kRecordingFailed;
  if (rig.autopilot) {
    rig.autopilot->stop();
    std::string log = rig.autopilot_log;
    if (log.empty() && !options.out_dir.empty())
      log = (std::filesystem::path(options.out_dir) / "autopilot.csv").string();
    try {
      if (!log.empty()) writeAutopilotLog(log, *rig.autopilot, rig.world->t0());
    } catch (const std::exception& e) {
      if (!recording_failed) throw;  // else the first failure is the one to report
      std::cerr << "warning: " << e.what() << "\n";
    }
  }
  RunSummary& s = runner.summary();
  s.frames_read = read;
  s.kf_input = common::enumName(ps.kf_input);
  link.fill(&s.link, options.record_timing);
  s.link.frames_dropped_driver = driver_dropped;
  try {
    result.summary = runner.finish();
  } catch (const RecordingFailed&) {
    // Only after the loop ended on it (recording_failed): finish() wrote what it could,
    // and liveExit() reports the first error with the zero velocity commanded.
    result.summary = runner.summary();
  }
  return result;
}

}  // namespace tcmpc::runner
