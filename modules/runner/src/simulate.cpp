#include "tcmpc/runner/simulate.h"

#include <algorithm>
#include <cmath>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>

#include "tcmpc/common/enum_names.h"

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

TruthRow truthRow(const sim::SimFrame& f, const std::optional<Eigen::Vector4d>& e_true) {
  TruthRow truth;
  truth.valid = true;
  truth.x = f.truth.p.x();
  truth.y = f.truth.p.y();
  truth.z = f.truth.p.z();
  truth.yaw = f.truth.yaw;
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

sim::Simulator makeSimulator(const config::AppConfig& cfg, const features::CameraMount& mount) {
  return sim::Simulator(cfg.sim, cfg.target, cfg.camera.intrinsics, mount, cfg.control.ts);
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

RunSummary runSimulation(const config::AppConfig& cfg, const RunOptions& options) {
  const double ts = cfg.control.ts;
  const long planned = std::lround(cfg.sim.duration / ts);
  if (planned < 1) {
    throw std::invalid_argument(
        "sim.duration = " + std::to_string(cfg.sim.duration) +
        ": must be at least one control period (control.ts = " + std::to_string(ts) + " s)");
  }
  const int frames = static_cast<int>(planned);
  const pipeline::PipelineSettings ps = pipelineSettingsFor(cfg);
  sim::Simulator simulator = makeSimulator(cfg, ps.mount);
  pipeline::Pipeline pipeline(ps);

  RunSummary identity;
  identity.controller = common::enumName(cfg.control.controller);
  identity.kf = cfg.kf.enabled;
  identity.seed = cfg.sim.seed;
  identity.scenario = common::enumName(cfg.sim.scenario);
  identity.error_source = "truth";
  Runner runner(cfg, options, identity, frames);

  for (int k = 0; k < frames; ++k) {
    const sim::SimFrame f = simulator.capture();
    if (const auto why = divergence(f, cfg.limiter.max_speed)) {
      runner.abort(*why);
      break;
    }
    pipeline::StepRecord r = pipeline.step(observe(f));
    const bool stop = runner.stopRequested();
    if (stop) pipeline.forceHover(r, pipeline::Fault::kInterrupted);
    simulator.apply(r.u, ts);
    const std::optional<Eigen::Vector4d> e_true =
        trueError(f, pipeline.featureModel(), cfg.features.virtual_camera, ps.mount);
    const TruthRow truth = truthRow(f, e_true);
    runner.record(r, pipeline.controller(), &truth, e_true);
    if (stop) break;
  }
  return runner.finish();
}

}  // namespace tcmpc::runner
