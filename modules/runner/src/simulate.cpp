#include "tcmpc/runner/simulate.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>

#include "tcmpc/common/angles.h"
#include "tcmpc/common/enum_names.h"
#include "tcmpc/detection/target_detector.h"
#include "tcmpc/detection/tag_bitmap.h"
#include "tcmpc/pipeline/mission.h"
#include "tcmpc/runner/frame_loop.h"
#include "tcmpc/runner/image_frontend.h"
#include "tcmpc/runner/resources.h"

namespace tcmpc::runner {
namespace {

// No velocity-tracking quadrotor flies faster than this (m/s) when its commands are at
// most limiter.max_speed: above max(kMinRunawaySpeed, 10 max_speed) the physics has
// diverged (an integration step too long for its gains, say) and the run stops. The
// start may be anywhere: a far start is a valid, if hopeless, run.
constexpr double kMinRunawaySpeed = 100.0;

/// The metrics use the true feature error (noise-free features of the true pose, through
/// the same feature code and virtual camera), not the error the controller saw: with the
/// filter on, that one is partly the filter's own prediction, and without it the lost
/// frames would simply be missing. Both settings are scored on the same frames.
std::optional<Eigen::Vector4d> trueError(const sim::SimFrame& f,
                                         const features::FeatureModel& model, bool virtual_camera,
                                         const features::CameraMount& mount) {
  if (!f.truth.corners_valid) return std::nullopt;
  features::Corners c = f.truth.corners;
  if (virtual_camera) c = features::levelCorners(c, f.truth.roll, f.truth.pitch, mount);
  const std::optional<features::Measurement> m = model.measure(c);
  if (!m) return std::nullopt;
  return model.error(m->q);
}

/// The measurement's consistency against the truth of its own image (capture time): the
/// NEES of z under the covariance R the estimator was given, and the corner pixel error
/// of a clean detection.
void measurementTruth(const sim::SimFrame& f, const pipeline::Observation& obs,
                      const pipeline::StepRecord& r, const features::FeatureModel& model,
                      const features::CameraIntrinsics& k, bool virtual_camera,
                      const features::CameraMount& mount, TruthRow* truth) {
  truth->outlier = f.outlier && obs.detected;
  if (!f.capture_corners_valid || !obs.detected) return;
  if (!truth->outlier) {
    const features::Corners px = features::toPixels(f.capture_corners, k);
    for (int i = 0; i < 4; ++i)
      truth->corner_error.col(i) = obs.pixels[static_cast<size_t>(i)] - px[static_cast<size_t>(i)];
    truth->corner_error_valid = truth->corner_error.allFinite();
  }
  if (!r.detected || !(r.R.trace() > 0.0) || !r.R.allFinite()) return;
  features::Corners c = f.capture_corners;
  if (virtual_camera && obs.have_attitude) c = features::levelCorners(c, f.roll, f.pitch, mount);
  const std::optional<features::Measurement> m = model.measure(c);
  if (!m) return;
  Eigen::Vector4d d = r.z - m->q;
  d[3] = common::wrapAngle(d[3]);
  const Eigen::LLT<Eigen::Matrix4d> llt(r.R);
  if (llt.info() == Eigen::Success) truth->meas_nees = d.dot(llt.solve(d));
}

TruthRow truthRow(const sim::SimFrame& f, const std::optional<Eigen::Vector4d>& e_true) {
  TruthRow truth;
  truth.valid = true;
  truth.x = f.truth.p.x();
  truth.y = f.truth.p.y();
  truth.z = f.truth.p.z();
  truth.yaw = f.truth.yaw;
  truth.roll = f.truth.roll;
  truth.pitch = f.truth.pitch;
  truth.v_body = f.truth.v_body;
  truth.yaw_rate = f.truth.yaw_rate;
  truth.tag_in_fov = f.truth.tag_in_fov;
  truth.e_valid = e_true.has_value();
  if (e_true) truth.e = *e_true;
  return truth;
}

std::optional<std::string> divergence(const sim::SimFrame& f, double max_command_speed) {
  const double runaway = std::max(kMinRunawaySpeed, 10.0 * max_command_speed);
  if (!f.truth.p.allFinite() || !std::isfinite(f.truth.yaw) || !f.truth.v_body.allFinite() ||
      f.truth.v_body.norm() > runaway) {
    std::ostringstream os;
    os << "the simulation diverged at t = " << f.t << " s (speed " << f.truth.v_body.norm()
       << " m/s, above " << runaway << " m/s): check sim.quad.*, sim.dt and the controller "
       << "settings";
    return os.str();
  }
  return std::nullopt;
}

}  // namespace

int courseTagId(const config::AppConfig& cfg, int gate) {
  return std::max(0, cfg.target.tag_id) + gate;
}

render::Tag tagPattern(const config::AppConfig& cfg, int gate) {
  // tag_id -1 servos on whichever tag is largest: the scene shows id 0.
  const detection::TagBitmap b = detection::tagBitmap(cfg.detection.family, courseTagId(cfg, gate));
  render::Tag t;
  t.cells = b.size;
  t.border_cells = b.quadCells();
  t.pixels = b.pixels;
  t.size = cfg.target.tag_size;
  return t;
}

pipeline::PipelineSettings pipelineSettingsFor(const config::AppConfig& cfg) {
  pipeline::PipelineSettings ps;
  ps.features = cfg.features;
  ps.intrinsics = cfg.camera.intrinsics;
  ps.mount = features::makeMount(cfg.camera.mount, cfg.camera.mount_offset);
  ps.desired = features::desiredFor(cfg.target, ps.mount.kind);
  ps.control = cfg.control;
  ps.limiter = cfg.limiter;
  ps.use_kf = cfg.kf.enabled;
  ps.kf = cfg.kf.filter;
  return ps;
}

sim::Simulator makeSimulator(const config::AppConfig& cfg, const features::CameraMount& mount,
                             RunResources* resources) {
  if (cfg.sim.camera_mode != sim::CameraMode::kRender)
    return sim::Simulator(cfg.sim, cfg.target, cfg.camera.intrinsics, mount, cfg.control.ts);
  const render::Tag pattern = tagPattern(cfg);
  std::vector<render::Tag> more;
  for (size_t i = 1; i < sim::Simulator::gatePoses(cfg.sim).size(); ++i)
    more.push_back(tagPattern(cfg, static_cast<int>(i)));
  const features::CameraIntrinsics& k = cfg.camera.intrinsics;
  return sim::Simulator(cfg.sim, cfg.target, k, mount, cfg.control.ts, &pattern, more,
                        resources ? resources->renderContext(k.width, k.height) : nullptr);
}

pipeline::Observation observe(const sim::SimFrame& f) {
  pipeline::Observation obs;
  obs.t = f.t;
  obs.detected = f.detected;
  obs.pixels = f.pixels;
  obs.have_attitude = true;
  obs.roll = f.roll;
  obs.pitch = f.pitch;
  return obs;
}

namespace {

/// The simulator's camera: each frame captured by the simulator (rendered or projected).
/// The divergence check ends the feed with its reason.
class SimFeed final : public Feed {
 public:
  SimFeed(sim::Simulator& simulator, int frames, bool rendered, double max_speed)
      : sim_(simulator), frames_(frames), rendered_(rendered), max_speed_(max_speed) {}

  FeedFrame next() override {
    FeedFrame out;
    if (k_ >= frames_) return out;  // kEnd: sim.duration reached
    ++k_;
    frame_ = sim_.capture();
    if (const auto why = divergence(frame_, max_speed_)) {
      out.why = *why;
      return out;
    }
    out.status = ReadStatus::kOk;
    out.obs = observe(frame_);
    out.image = frame_.image.get();
    if (rendered_) {
      // The image goes through the real detector; the loss model hides the tag (dropout,
      // occlusion: the detector is not asked) or displaces a corner (adjust()).
      out.obs.detected = false;
      out.detect = !frame_.lost;
    }
    return out;
  }
  void adjust(pipeline::Observation& obs, bool found) override {
    if (rendered_ && found && frame_.outlier)
      obs.pixels[static_cast<size_t>(frame_.outlier_corner)] += frame_.outlier_shift;
  }
  /// The frame last captured (the scorer's truth).
  const sim::SimFrame& frame() const { return frame_; }

 private:
  sim::Simulator& sim_;
  int frames_;
  bool rendered_;
  double max_speed_;
  int k_{0};
  sim::SimFrame frame_{};
};

class SimPlant final : public Plant {
 public:
  SimPlant(sim::Simulator& simulator, double ts) : sim_(simulator), ts_(ts) {}
  LinkRow apply(const Eigen::Vector4d& u, const FeedFrame&, bool) override {
    sim_.apply(u, ts_);
    return {};
  }

 private:
  sim::Simulator& sim_;
  double ts_;
};

/// The true feature error of each frame and the truth columns.
class TruthScorer final : public Scorer {
 public:
  TruthScorer(const SimFeed& feed, const pipeline::Pipeline& pipeline,
              const pipeline::PipelineSettings& ps, bool virtual_camera)
      : feed_(feed), pipeline_(pipeline), ps_(ps), virtual_camera_(virtual_camera) {}

  std::optional<Eigen::Vector4d> score(const FeedFrame&, const pipeline::Observation& obs,
                                       const pipeline::StepRecord& r, TruthRow* truth) override {
    const sim::SimFrame& f = feed_.frame();
    const features::FeatureModel& model = pipeline_.featureModel();
    const std::optional<Eigen::Vector4d> e = trueError(f, model, virtual_camera_, ps_.mount);
    *truth = truthRow(f, e);
    measurementTruth(f, obs, r, model, ps_.intrinsics, virtual_camera_, ps_.mount, truth);
    return e;
  }

 private:
  const SimFeed& feed_;
  const pipeline::Pipeline& pipeline_;
  const pipeline::PipelineSettings& ps_;
  bool virtual_camera_;
};

/// The course's fields; gate_crossed says whether every gate was crossed, and
/// gate_lateral_m / gate_vertical_m are of the gate missed by the most laterally.
void fillCourseSummary(const sim::Simulator& simulator, RunSummary* s) {
  CourseSummary& c = s->course;
  const auto& crossings = simulator.gateCrossings();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  c.used = true;
  c.gates = static_cast<int>(crossings.size());
  for (const auto& x : crossings) {
    c.crossed.push_back(x && x->inside);
    c.time_s.push_back(x ? x->t : nan);
    c.lateral_m.push_back(x ? x->lateral : nan);
    c.vertical_m.push_back(x ? x->vertical : nan);
    c.gates_crossed += x && x->inside;
    if (x && (!c.worst_lateral_m || std::abs(x->lateral) > *c.worst_lateral_m)) {
      c.worst_lateral_m = std::abs(x->lateral);
      s->gate_lateral_m = x->lateral;
      s->gate_vertical_m = x->vertical;
    }
  }
  s->gate_crossed = c.gates_crossed == c.gates;
  if (*s->gate_crossed) c.lap_time_s = crossings.back()->t;
}

/// The bearing (rad, + right) of gate i seen from gate i - 1's centre, from the direction
/// flown through gate i - 1: where the mission's search turns first. The course is the map
/// the vehicle flies by; its position is not used.
double bearingOfGate(const sim::Simulator& simulator, int i) {
  const auto& gates = simulator.gates();
  const sim::GatePose& from = gates[static_cast<size_t>(i - 1)];
  const Eigen::Vector3d d = gates[static_cast<size_t>(i)].centre - from.centre;
  return std::atan2(d.dot(from.w_R.col(1)), d.dot(from.forward()));
}

/// The summary's simulation fields: the filter's noise, the mission's phases, the gate.
void fillSimulationSummary(const config::AppConfig& cfg, const pipeline::PipelineSettings& ps,
                           const pipeline::Mission& mission, const sim::Simulator& simulator,
                           RunSummary* s) {
  if (ps.use_kf && ps.kf.measurement_noise == estimation::MeasurementNoise::kPixels)
    s->kf_pixel_noise_std = ps.kf.pixel_noise_std;
  const auto& starts = mission.phaseStarts();
  s->phase_times.acquire = starts[0];
  s->phase_times.servo = starts[1];
  s->phase_times.traverse = starts[2];
  s->phase_times.done = starts[3];
  if (!cfg.sim.course.empty()) {
    fillCourseSummary(simulator, s);
  } else if (const auto& c = simulator.gateCrossing()) {
    s->gate_crossed = c->inside;
    s->gate_lateral_m = c->lateral;
    s->gate_vertical_m = c->vertical;
  } else if (cfg.sim.scenario == sim::Scenario::kGate) {
    s->gate_crossed = false;  // the vehicle never reached the gate plane
  }
}

}  // namespace

RunSummary simulationIdentity(const config::AppConfig& cfg) {
  RunSummary identity = runIdentity(cfg, common::enumName(cfg.sim.scenario), "truth");
  identity.camera_mode = common::enumName(cfg.sim.camera_mode);
  return identity;
}

RunSummary runSimulation(const config::AppConfig& cfg, const RunOptions& options) {
  const double ts = cfg.control.ts;
  const long planned = std::lround(cfg.sim.duration / ts);
  if (planned < 1) {
    throw std::invalid_argument(
        "sim.duration = " + std::to_string(cfg.sim.duration) +
        ": must be at least one control period (control.ts = " + std::to_string(ts) + " s)");
  }
  const int frames = static_cast<int>(planned);
  checkTargetId(cfg);
  pipeline::PipelineSettings ps = pipelineSettingsFor(cfg);
  // The geometric camera's corner noise is sim.pixel_noise, known exactly: the filter is
  // told it, as it would be told a calibrated camera's. (The rendered camera's is the
  // detector's, kf.pixel_noise_std, measured: corner_jitter_px.)
  // Its corners' errors are independent: no per-feature factor either.
  if (cfg.sim.camera_mode == sim::CameraMode::kGeometric) {
    ps.kf.pixel_noise_std = std::max(1e-3, cfg.sim.pixel_noise);
    ps.kf.pixel_noise_scale.setOnes();
    ps.kf.detector_error_std = 0.0;
  }
  sim::Simulator simulator = makeSimulator(cfg, ps.mount, options.resources);
  pipeline::Pipeline pipeline(ps);
  pipeline::Mission mission(pipeline::missionFor(cfg.mission, cfg.target.gate()), ps.mount.kind,
                            ts, static_cast<int>(simulator.gates().size()));
  const bool rendered = cfg.sim.camera_mode == sim::CameraMode::kRender;
  std::optional<detection::TargetDetector> own_detector;
  detection::TargetDetector* detector =
      rendered ? &detectorFor(cfg, options.resources, own_detector) : nullptr;
  // A course's gates carry tags tag_id, tag_id + 1, ...: each gate's own, or the camera
  // would turn back to the tag of the gate just flown through, still the largest in view.
  const bool course = !cfg.sim.course.empty();
  if (detector && course) detector->setTagId(courseTagId(cfg, 0));
  RoiHint hint(cfg.camera.intrinsics);

  Runner runner(cfg, options, simulationIdentity(cfg), frames);

  SimFeed feed(simulator, frames, rendered, cfg.limiter.max_speed);
  SimPlant plant(simulator, ts);
  TruthScorer scorer(feed, pipeline, ps, cfg.features.virtual_camera);
  LoopParts parts{feed, plant, scorer, pipeline, detector, &mission};
  parts.next_gate = [&](int gate) {
    simulator.setActiveGate(static_cast<size_t>(gate));
    if (detector) detector->setTagId(courseTagId(cfg, gate));
    mission.setSearchBearing(bearingOfGate(simulator, gate));
  };
  const LoopResult loop = runFrames(parts, hint, runner);
  fillSimulationSummary(cfg, ps, mission, simulator, &runner.summary());
  runner.summary().pipeline_us_median =
      options.record_timing ? percentile(loop.pipeline_us, 0.5) : 0.0;
  return runner.finish();
}

}  // namespace tcmpc::runner
