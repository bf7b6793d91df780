#include "tcmpc/pipeline/simulate.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <optional>
#include <stdexcept>
#include <vector>

#include "tcmpc/metrics/metrics.h"
#include "tcmpc/pipeline/pipeline.h"
#include "tcmpc/pipeline/qp_dump.h"
#include "tcmpc/pipeline/records.h"
#include "tcmpc/sim/simulator.h"

namespace tcmpc::pipeline {
namespace {

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const size_t i = std::min(v.size() - 1, static_cast<size_t>(std::ceil(p * v.size())) - 1);
  return v[i];
}

void writeText(const std::filesystem::path& path, const std::string& text) {
  std::ofstream out(path);
  out << text;
  if (!out) throw std::runtime_error(path.string() + ": write failed");
}

}  // namespace

PipelineSettings pipelineSettingsFor(const config::AppConfig& cfg) {
  PipelineSettings ps;
  ps.features = cfg.features;
  ps.intrinsics = cfg.camera.intrinsics;
  ps.mount = features::makeMount(cfg.camera.mount, cfg.camera.mount_offset);
  ps.desired = features::desiredFor(cfg.target, ps.mount.kind);
  ps.control = cfg.control;
  ps.limiter = cfg.limiter;
  ps.kf = cfg.kf;
  return ps;
}

sim::Simulator makeSimulator(const config::AppConfig& cfg, const features::CameraMount& mount) {
  return sim::Simulator(cfg.sim, cfg.target, cfg.camera.intrinsics, mount, cfg.control.ts);
}

Observation observe(const sim::SimFrame& f) {
  Observation obs;
  obs.t = f.t;
  obs.detected = f.detected;
  obs.pixels = f.pixels;
  obs.have_attitude = true;
  obs.roll = f.roll;
  obs.pitch = f.pitch;
  return obs;
}

nlohmann::json runSimulation(config::AppConfig& cfg, const RunOptions& options) {
  if (std::lround(cfg.sim.duration / cfg.control.ts) < 1) {
    throw std::invalid_argument("sim.duration = " + std::to_string(cfg.sim.duration) +
                                ": must be at least one control period (control.ts = " +
                                std::to_string(cfg.control.ts) + " s)");
  }
  const PipelineSettings ps = pipelineSettingsFor(cfg);
  sim::Simulator simulator = makeSimulator(cfg, ps.mount);
  Pipeline pipeline(ps);

  // Every output is opened before anything is written, so a bad path leaves no partial run.
  std::unique_ptr<QpDumpWriter> dump;
  if (!options.dump_qp.empty()) dump = std::make_unique<QpDumpWriter>(options.dump_qp);
  std::filesystem::path dir;
  std::unique_ptr<StepsCsvWriter> steps;
  if (!options.out_dir.empty()) {
    dir = options.out_dir;
    std::error_code ec;
    std::filesystem::create_directories(dir, ec);
    if (ec) throw std::runtime_error(dir.string() + ": cannot create (" + ec.message() + ")");
    writeText(dir / "config.yaml", config::toYaml(cfg));
    steps = std::make_unique<StepsCsvWriter>((dir / "steps.csv").string(), options.record_timing);
  }

  const double ts = cfg.control.ts;
  const int frames = static_cast<int>(std::lround(cfg.sim.duration / ts));
  const control::MpcSettings& bounds = cfg.control.mpc;
  std::vector<metrics::Sample> samples;
  samples.reserve(frames);
  std::vector<double> solve_us;
  int detected = 0, input_violations = 0, state_violations = 0, softened = 0, faults = 0;
  int coasted = 0, rejected = 0, coast_run = 0, max_coast_run = 0, servoing_frames = 0;
  bool target_lost = false;
  double next_progress = 1.0;
  control::QpRecord qp;
  bool servoing_phase = false;  // from the first frame the controller ran, to the end
  std::optional<double> final_error;

  // The metrics use the true feature error (noise-free features of the true pose, through
  // the same feature code and virtual camera), not the error the controller saw: with the
  // filter on, that one is partly the filter's own prediction, and without it the lost
  // frames would simply be missing. Both settings are scored on the same frames.
  const features::FeatureModel& model = pipeline.featureModel();
  const auto trueError = [&](const sim::SimFrame& f) -> std::optional<Eigen::Vector4d> {
    if (!f.truth.corners_valid) return std::nullopt;
    features::Corners c = f.truth.corners;
    if (cfg.features.virtual_camera)
      c = features::levelCorners(c, f.truth.roll, f.truth.pitch, ps.mount);
    const std::optional<features::Measurement> m = model.measure(c);
    if (!m) return std::nullopt;
    return model.error(m->q);
  };

  for (int k = 0; k < frames; ++k) {
    const sim::SimFrame f = simulator.capture();
    const StepRecord r = pipeline.step(observe(f));
    simulator.apply(r.u, ts);
    if (options.on_step) options.on_step(r);

    detected += r.detected;
    softened += r.control.softened;
    faults += !r.fault.empty();
    coasted += r.predicted;
    rejected += r.rejected;
    target_lost = target_lost || r.lost;
    coast_run = r.predicted ? coast_run + 1 : 0;
    max_coast_run = std::max(max_coast_run, coast_run);
    constexpr double kTol = 1e-9;    // bounds, on exact values
    constexpr double kQpTol = 1e-6;  // a QP solution's own bound excess, before clamping
    servoing_phase = servoing_phase || r.servoing;
    servoing_frames += r.servoing;
    const std::optional<Eigen::Vector4d> e_true = trueError(f);
    if (r.servoing) {
      // Controllers with bounds: how far the QP's solution left them (the clamp after it
      // would hide that). Others: their raw output against the same physical bounds.
      const bool out_of_bounds = r.control.has_qp
                                     ? r.control.bound_excess > kQpTol
                                     : (((r.u_raw - bounds.u_max).array() > kTol).any() ||
                                        ((bounds.u_min - r.u_raw).array() > kTol).any());
      input_violations += out_of_bounds;
    }
    if (servoing_phase && e_true) {
      if (((*e_true - bounds.e_max).array() > kTol).any() ||
          ((bounds.e_min - *e_true).array() > kTol).any())
        ++state_violations;
      final_error = e_true->norm();
    }
    if (r.control.has_qp) {
      solve_us.push_back(r.control.qp_solve_us);
      if (dump && pipeline.controller().lastQp(&qp)) dump->write(k, qp);
    }
    samples.push_back(
        {r.t, e_true.value_or(Eigen::Vector4d::Zero()), r.u, servoing_phase && e_true.has_value()});
    if (steps) {
      TruthRow truth;
      truth.valid = true;
      truth.x = f.truth.p.x();
      truth.y = f.truth.p.y();
      truth.z = f.truth.p.z();
      truth.yaw = f.truth.yaw;
      truth.tag_in_fov = f.truth.tag_in_fov;
      truth.e_valid = e_true.has_value();
      if (e_true) truth.e = *e_true;
      steps->write(r, truth);
    }
    if (options.progress && f.t + ts >= next_progress) {
      options.progress(f.t + ts, cfg.sim.duration);
      next_progress += 1.0;
    }
  }
  if (steps) steps->close();
  if (dump) dump->close();

  const metrics::RunMetrics m = metrics::computeRunMetrics(samples, cfg.metrics);
  nlohmann::json s;
  s["controller"] = cfg.control.controller;
  s["kf"] = cfg.kf.enabled;
  s["seed"] = cfg.sim.seed;
  s["scenario"] = cfg.sim.scenario;
  s["duration_s"] = frames * ts;
  s["frames"] = frames;
  s["detected_frames"] = detected;
  s["servoing_frames"] = servoing_frames;
  s["convergence_time_s"] =
      m.convergence_time_s ? nlohmann::json(*m.convergence_time_s) : nlohmann::json(nullptr);
  s["rmse_error"] = m.rmse_error;
  s["rmse_joint"] = m.rmse_joint;
  s["max_speed"] = m.max_speed;
  s["error_source"] = "truth";  // metrics on the true feature error (see above)
  s["final_error_norm"] = final_error ? nlohmann::json(*final_error) : nlohmann::json(nullptr);
  s["oscillation_hz"] = {m.oscillation_hz[0], m.oscillation_hz[1], m.oscillation_hz[2],
                         m.oscillation_hz[3]};
  s["input_violations"] = input_violations;
  s["state_violations"] = state_violations;
  s["softened_steps"] = softened;
  s["qp_solves"] = solve_us.size();
  s["qp_solve_us_median"] = options.record_timing ? percentile(solve_us, 0.5) : 0.0;
  s["qp_solve_us_p99"] = options.record_timing ? percentile(solve_us, 0.99) : 0.0;
  s["faults"] = faults;
  s["frames_coasted"] = coasted;
  s["max_coast_s"] = max_coast_run * ts;
  s["rejected_measurements"] = rejected;
  s["target_lost"] = target_lost;
  if (!dir.empty()) writeText(dir / "summary.json", s.dump(2) + "\n");
  return s;
}

}  // namespace tcmpc::pipeline
